import json

from click.testing import CliRunner

from grnfactory.cli import main


def test_robots_lists_all() -> None:
    res = CliRunner().invoke(main, ["robots"])
    assert res.exit_code == 0, res.output
    assert "panda:" in res.output and "pr2_right:" in res.output and "pr2_left:" in res.output
    assert "torso_lift_joint" in res.output and "base_footprint" in res.output


def test_robots_json_roundtrip() -> None:
    res = CliRunner().invoke(main, ["robots", "--json", "panda"])
    assert res.exit_code == 0
    d = json.loads(res.output)
    assert [j["name"] for j in d["panda"]["joints"]] == [f"panda_joint{i}" for i in range(1, 8)]
    assert d["panda"]["base_frame"] == "panda_link0"


def test_robots_unknown() -> None:
    res = CliRunner().invoke(main, ["robots", "ur5"])
    assert res.exit_code == 1
    assert res.output.strip() == "Error: unknown robot 'ur5'; known: panda, pr2_left, pr2_right"
