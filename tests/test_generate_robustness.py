"""One-line errors on bad files, resume safety (version/code/recipe), scoped clean-up, show colours, --help."""

import importlib.util
import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from grnfactory.cli import COMMANDS, main

ROOT = Path(__file__).resolve().parent.parent


def _gen(out: Path, *extra: str):
    return CliRunner().invoke(
        main, ["generate", "--recipe", "demo", "--out", str(out), "--quiet", "--scenes", "2", "--split", "val", *extra]
    )


def test_corrupt_run_specification_on_rerun_is_a_one_line_error(tmp_path):
    out = tmp_path / "d"
    assert _gen(out).exit_code == 0
    shards = sorted(p.read_bytes() for p in (out / "scenes").rglob("*.parquet"))
    (out / "_generate.json").write_text('{"recipe": ')
    res = _gen(out)
    assert res.exit_code == 1
    assert res.output == (
        f"Error: {out / '_generate.json'}: run specification is not valid JSON (truncated or corrupt: "
        "Expecting value at 11); refusing to resume: use another --out directory\n"
    )
    (out / "_generate.json").write_bytes(b"\xff\xfe[]")
    assert _gen(out).output.startswith(
        f"Error: {out / '_generate.json'}: run specification is not valid JSON (not UTF-8"
    )
    (out / "_generate.json").write_text("[1, 2]")
    assert _gen(out).output == (
        f"Error: {out / '_generate.json'}: run specification is not a JSON object; "
        "refusing to resume: use another --out directory\n"
    )
    assert sorted(p.read_bytes() for p in (out / "scenes").rglob("*.parquet")) == shards  # nothing lost


@pytest.mark.parametrize("key,value", [("grnfactory_version", "0.0.9"), ("code_sha256", "0" * 64)])
def test_resume_refuses_shards_of_another_version_or_code(tmp_path, key, value):
    from grnfactory import __version__

    out = tmp_path / "d"
    assert _gen(out).exit_code == 0
    spec = json.loads((out / "_generate.json").read_text())
    assert spec["grnfactory_version"] == __version__ and len(spec["code_sha256"]) == 64
    assert len(spec["recipe_sha256"]) == 64
    spec[key] = value
    (out / "_generate.json").write_text(json.dumps(spec))
    res = _gen(out)
    assert res.exit_code == 1
    old = value if key == "grnfactory_version" else __version__
    assert res.output == (
        f"Error: {out}: already holds a dataset generated with a different {key} (written by "
        f"grnfactory {old}, this is {__version__}) (see _generate.json); refusing to mix or "
        "overwrite it: use another --out directory\n"
    )


def test_recipe_hash_is_part_of_the_specification(tmp_path):
    from grnfactory.generate.dataset import recipe_sha256
    from grnfactory.recipes import load_recipe

    a, b = load_recipe("demo"), load_recipe("panda-3d-4")
    assert recipe_sha256(a) == recipe_sha256(load_recipe("demo")) != recipe_sha256(b)
    out = tmp_path / "d"
    assert _gen(out).exit_code == 0
    assert json.loads((out / "_generate.json").read_text())["recipe_sha256"] == recipe_sha256(a)


def test_rerun_cleans_only_its_own_temporaries(tmp_path):
    out = tmp_path / "d"
    assert _gen(out).exit_code == 0
    mine = [out / "scenes/val/.scenes-val-00000.parquet.tmp-4242", out / "._manifest.json.tmp-4242"]
    theirs = [
        out / "labels/panda/.labels-val-00000.parquet.tmp-4242",
        out / "labels/panda/._manifest.json.tmp-4242",
        out / "other/notes.tmp-1",
    ]
    for p in mine + theirs:
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(b"half")
    res = _gen(out)
    assert res.exit_code == 0, res.output
    assert not any(p.exists() for p in mine)
    assert all(p.read_bytes() == b"half" for p in theirs)


def test_out_under_a_file_and_unreadable_manifest_are_one_line_errors(tmp_path):
    f = tmp_path / "plain"
    f.write_text("x")
    res = _gen(f / "d")
    assert res.exit_code == 1 and res.output == f"Error: {f / 'd'}: cannot write (Not a directory)\n"
    out = tmp_path / "d"
    assert _gen(out).exit_code == 0
    (out / "_manifest.json").write_bytes(b'{"schema": "\xff"}')
    res = CliRunner().invoke(main, ["validate", "--quiet", str(out)])
    assert res.exit_code == 1
    assert res.output == (
        f"{out / '_manifest.json'}: scene manifest is not valid JSON (not UTF-8 text at byte 12)\n"
        f"Error: {out}: 1 problem(s)\n"
    )


def test_show_unwritable_output_is_a_one_line_error(tmp_path):
    out = tmp_path / "d"
    assert _gen(out).exit_code == 0
    f = tmp_path / "plain"
    f.write_text("x")
    res = CliRunner().invoke(main, ["show", str(out), "--scene", "scene_0", "--out", str(f / "s.png")])
    assert res.exit_code == 1
    assert res.output.startswith(f"Error: {f / 's.png'}: cannot write the picture (")
    assert res.output.count("\n") == 1


def _rgb(h: str) -> tuple[float, float, float]:
    return tuple(int(h[i : i + 2], 16) / 255 for i in (1, 3, 5))


def test_movable_palette_has_no_grey_or_brown():
    from grnfactory.generate.render import MOVABLE_PALETTE, fixed_colours, movable_colour

    assert len(set(MOVABLE_PALETTE)) == len(MOVABLE_PALETTE) >= 16
    fixed = [_rgb(c) for c in fixed_colours()]
    browns_and_greys = fixed + [_rgb(c) for c in ("#8c564b", "#c49c94", "#7f7f7f", "#c7c7c7")]  # tab10/tab20's
    for k in range(40):
        r, g, b = _rgb(movable_colour(k))
        assert max(r, g, b) - min(r, g, b) >= 0.3, movable_colour(k)  # not a grey
        for c in browns_and_greys:
            assert sum((x - y) ** 2 for x, y in zip((r, g, b), c)) ** 0.5 >= 0.25, (movable_colour(k), c)


def test_show_draws_movable_boxes_in_palette_colours(tmp_path, monkeypatch):
    """The colours actually handed to matplotlib for movable boxes are palette colours."""
    import matplotlib.colors as mcolors
    from mpl_toolkits.mplot3d import art3d

    from grnfactory.generate.render import MOVABLE_PALETTE, fixed_colours

    seen: list[str] = []
    orig = art3d.Poly3DCollection.__init__

    def spy(self, *a, **kw):  # noqa: ANN001
        if "facecolor" in kw:
            seen.append(mcolors.to_hex(kw["facecolor"]))
        orig(self, *a, **kw)

    monkeypatch.setattr(art3d.Poly3DCollection, "__init__", spy)
    out = tmp_path / "d"
    res = CliRunner().invoke(
        main, ["generate", "--recipe", "panda-3d-4", "--out", str(out), "--quiet", "--scenes", "1", "--split", "test"]
    )
    assert res.exit_code == 0
    res = CliRunner().invoke(main, ["show", str(out), "--scene", "scene_0", "--out", str(tmp_path / "s.png")])
    assert res.exit_code == 0, res.output
    movable = [c for c in seen if c in MOVABLE_PALETTE]
    assert len(movable) == 4 and not set(movable) & set(fixed_colours())
    assert set(seen) - set(MOVABLE_PALETTE) <= set(fixed_colours()) | {"#111111"}  # fixed parts and robot marker


def _existing_commands() -> list[str]:
    return sorted(n for n, (mod, _) in COMMANDS.items() if importlib.util.find_spec(f"grnfactory.cli.{mod}"))


def test_every_registered_command_has_a_module():
    assert _existing_commands() == sorted(COMMANDS)


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_help_of_every_command(name):
    """Every command `grnfactory --help` lists answers its own --help (no missing module, no traceback)."""
    res = CliRunner().invoke(main, [name, "--help"])
    assert res.exit_code == 0, res.output
    assert res.output.startswith("Usage: ")


def test_shared_options_are_declared_once():
    for mod in ("generate", "show"):
        src = (ROOT / "grnfactory/cli" / f"{mod}.py").read_text()
        assert '"--out"' not in src and '"--workers"' not in src and '"--seed"' not in src, mod
    assert {"generate", "recipes", "show", "validate"} <= set(_existing_commands())
