"""Issue 10, CLI half: hostile recipes, import files and arguments give one-line errors; CLI conventions.

Each finding of the issue has a test named after it; the conventions (``--quiet`` everywhere, ``--json``
outputs that parse, progress bars only on a TTY, one robot list) are checked over every command.
"""

from __future__ import annotations

import io
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from grnfactory.cli import COMMANDS, main
from grnfactory.errors import DatasetError, RecipeError
from grnfactory.recipes import load_recipe
from grnfactory.resources import recipes_dir

ROOT = Path(__file__).resolve().parents[1]
DEMO = (ROOT / "recipes" / "demo.toml").read_text()


def cli(*args: str):
    return CliRunner().invoke(main, list(args))


def assert_one_line_error(r, code: int = 1, contains: str = "") -> str:
    """Exit ``code``, no exception escaped, and the last stderr line is the only ``Error:`` line."""
    assert r.exit_code == code, (r.exit_code, r.output, r.exception)
    assert r.exception is None or isinstance(r.exception, SystemExit), repr(r.exception)
    err = r.stderr.strip().splitlines()
    assert err and err[-1].startswith("Error: "), r.stderr
    assert "Traceback" not in r.output
    assert contains in err[-1], err[-1]
    return err[-1]


def recipe_file(tmp_path: Path, old: str, new: str) -> Path:
    assert old in DEMO, old
    p = tmp_path / "r.toml"
    p.write_text(DEMO.replace(old, new, 1))
    return p


# --- recipes ---------------------------------------------------------------------------------------
def test_recipe_integer_of_more_than_4300_digits_is_a_one_line_error(tmp_path):
    p = recipe_file(tmp_path, "max_tries = 300", "max_tries = " + "9" * 5000)
    with pytest.raises(RecipeError, match="not a usable recipe"):
        load_recipe(p)
    assert_one_line_error(cli("generate", "--recipe", str(p), "--out", str(tmp_path / "o")), contains=str(p))


def test_recipe_obstacles_max_10_to_the_30_is_a_one_line_error(tmp_path):
    p = recipe_file(tmp_path, "min = 0\nmax = 1", "min = 0\nmax = 1000000000000000000000000000000")
    with pytest.raises(RecipeError, match=r"obstacles.max: must be <= 100, got 1000"):
        load_recipe(p)
    assert_one_line_error(cli("generate", "--recipe", str(p), "--out", str(tmp_path / "o")), contains="obstacles.max")


def test_recipe_3000_deep_nested_arrays_are_a_one_line_error(tmp_path):
    p = recipe_file(tmp_path, "length = [0.03, 0.09]", "length = " + "[" * 3000 + "]" * 3000)
    with pytest.raises(RecipeError) as info:
        load_recipe(p)
    assert len(str(info.value)) < 300
    assert_one_line_error(cli("generate", "--recipe", str(p), "--out", str(tmp_path / "o")))


def test_recipe_deep_but_parseable_array_gives_a_short_message(tmp_path):
    p = recipe_file(tmp_path, "length = [0.03, 0.09]", "length = " + "[" * 400 + "]" * 400)
    with pytest.raises(RecipeError, match=r"movable.length: expected a range \[min, max\], got \[\[\[") as info:
        load_recipe(p)
    assert len(str(info.value)) < 300


def test_recipe_rack_shelves_of_a_million_is_refused(tmp_path):
    p = recipe_file(tmp_path, "shelves = [2, 3]", "shelves = [2, 1000000]")
    with pytest.raises(RecipeError, match=r"structures.rack.shelves: must be <= 20, got 1000000"):
        load_recipe(p)


@pytest.mark.parametrize(
    "old,new,message",
    [
        ("count = 2", "count = 0", "movable.count: must be > 0, got 0"),
        ("count = 2", "count = 101", "movable.count: must be <= 100, got 101"),
        ("half_extent_xy = 1.0", "half_extent_xy = 1e300", "workspace.half_extent_xy: must be <= 100, got 1e+300"),
        ("z_max = 1.25", "z_max = 1e400", "workspace.z_max: expected a finite number, got inf"),
        ("max_scene_tries = 20", "max_scene_tries = 1000000000", "max_scene_tries: must be <= 100000"),
        ("shard_size = 4", "shard_size = 10000000000", "shard_size: must be <= 1e+06"),
        ("yaw_jitter = 0.35", "yaw_jitter = 7.0", "structures.yaw_jitter: must be <= 3.14159"),
        ("random = 0.5", "random = 1e9", "placement.random: must be <= 1e+06"),
        ("train = { scenes = 8, seed = 101 }", "train = { scenes = 8, seed = -1 }", "splits.train.seed: must be >= 0"),
        ("max = 2\ntypes", "max = 21\ntypes", "structures.max: must be <= 20, got 21"),
    ],
)
def test_recipe_counts_and_sizes_are_bounded(tmp_path, old, new, message):
    p = recipe_file(tmp_path, old, new)
    with pytest.raises(RecipeError) as info:
        load_recipe(p)
    assert message in str(info.value)


def test_recipe_with_every_split_at_zero_scenes_is_refused(tmp_path):
    text = DEMO
    for s, seed in (("train", 101), ("val", 102), ("test", 103)):
        n = 8 if s == "train" else 2
        text = text.replace(f"{s} = {{ scenes = {n}, seed = {seed} }}", f"{s} = {{ scenes = 0, seed = {seed} }}")
    p = tmp_path / "z.toml"
    p.write_text(text)
    with pytest.raises(RecipeError, match="splits: every split has scenes = 0"):
        load_recipe(p)
    assert_one_line_error(cli("generate", "--recipe", str(p), "--out", str(tmp_path / "o")))


def test_recipe_schema_is_the_one_generated_from_the_loader():
    from grnfactory.recipe_schema import schema_text

    committed = (recipes_dir().parent / "schemas" / "recipe.schema.json").read_text()
    assert committed == schema_text(), "schemas/recipe.schema.json is stale: run `make schemas`"


@pytest.mark.parametrize(
    "old,new",
    [
        ("count = 2", "count = 2.0"),  # the example: integral floats are integers for both
        ("count = 2", "count = 2.5"),
        ("count = 2", "count = 0"),
        ("count = 2", "count = true"),
        ("count = 2", "count = 100"),
        ("count = 2", "count = 101"),
        ("shelves = [2, 3]", "shelves = [2, 1000000]"),
        ("shelves = [2, 3]", "shelves = [2.0, 3.0]"),
        ("shelves = [2, 3]", "shelves = [0, 3]"),
        ("half_extent_xy = 1.0", "half_extent_xy = 1e300"),
        ("half_extent_xy = 1.0", "half_extent_xy = 0.0"),
        ("min = 0\nmax = 1", "min = 0\nmax = 1000000000000000000000000000000"),
        ('fallback = "renormalise"', 'fallback = "x"'),
        ('holders = ["sides", "corners"]', "holders = []"),
        ('holders = ["sides", "corners"]', 'holders = ["sides", "sides"]'),
        ("train = { scenes = 8, seed = 101 }", "train = { scenes = 8, seed = 9223372036854775807 }"),
        ("yaw_jitter = 0.35", "yaw_jitter = 3.2"),
        ("base_weight = 1.0", "base_weight = -1.0"),
        ("min = [-0.22, -0.18, 0.0]", "min = [-0.22, -0.18]"),
        ("min = [-0.22, -0.18, 0.0]", "min = [-0.22, -0.18, -101.0]"),
    ],
)
def test_schema_and_loader_agree_on_single_field_values(tmp_path, old, new):
    import tomllib

    from grnfactory.generate.validate import schema_problems

    p = recipe_file(tmp_path, old, new)
    try:
        load_recipe(p)
        loader_ok = True
    except RecipeError:
        loader_ok = False
    schema_ok = schema_problems("recipe", tomllib.loads(p.read_text()), "r") == []
    assert loader_ok == schema_ok, (new, loader_ok, schema_ok)


def test_recipe_schema_regeneration_command(tmp_path):
    out = subprocess.run(
        [sys.executable, "-m", "grnfactory.recipe_schema"], capture_output=True, text=True, check=True, cwd=ROOT
    )
    assert json.loads(out.stdout)["properties"]["movable"]["properties"]["count"] == {
        "type": "integer",
        "exclusiveMinimum": 0.0,
        "maximum": 100,
    }


# --- import ----------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def grn_dir(tmp_path_factory):
    from toolkit_fixtures import make_dataset

    from grnfactory.toolkit.grn_export import export_grn

    root = tmp_path_factory.mktemp("ds")
    make_dataset(root, seed=5, n_scenes={"train": 3, "val": 1}, shard_size=2)
    out = tmp_path_factory.mktemp("grn") / "g"
    export_grn(root, out, undecided="infeasible")
    return out


@pytest.fixture()
def grn_copy(grn_dir, tmp_path):
    dst = tmp_path / "g"
    shutil.copytree(grn_dir, dst)
    return dst


def import_cli(g: Path, tmp_path: Path):
    return cli("import", str(g), "--out", str(tmp_path / "o"), "--robot", "panda", "-q")


@pytest.mark.parametrize("name", ["scene_x.json", "scene_1.bak.json", "scene_.json", "scene_01.json", "scene_-1.json"])
def test_import_stray_scene_file_is_a_one_line_error(grn_copy, tmp_path, name):
    shutil.copy(grn_copy / "train_set" / "scenes" / "scene_0.json", grn_copy / "train_set" / "scenes" / name)
    line = assert_one_line_error(import_cli(grn_copy, tmp_path), contains=name)
    assert "not a scene file name (expected scene_<int>.json)" in line
    assert not (tmp_path / "o").exists()


def test_import_other_files_beside_the_scenes_are_ignored(grn_copy, tmp_path):
    (grn_copy / "train_set" / "scenes" / "README.txt").write_text("notes")
    r = import_cli(grn_copy, tmp_path)
    assert r.exit_code == 0, r.output


def test_import_data_annotated_json_that_is_a_folder_is_a_one_line_error(grn_copy, tmp_path):
    table = grn_copy / "train_set" / "data" / "data_annotated.json"
    table.unlink()
    table.mkdir()
    assert_one_line_error(import_cli(grn_copy, tmp_path), contains="is a directory")


def test_import_100000_deep_json_list_is_a_one_line_error(grn_copy, tmp_path):
    (grn_copy / "train_set" / "scenes" / "scene_0.json").write_text("[" * 100_000 + "]" * 100_000)
    assert_one_line_error(import_cli(grn_copy, tmp_path), contains="nested too deeply")
    table = grn_copy / "train_set" / "data" / "data_annotated.json"
    table.write_text("[" * 100_000 + "]" * 100_000)
    assert_one_line_error(import_cli(grn_copy, tmp_path), contains="nested too deeply")


# --- CLI arguments ---------------------------------------------------------------------------------
def test_generate_seed_minus_one_is_a_usage_error(tmp_path):
    r = cli("generate", "--recipe", "demo", "--out", str(tmp_path / "o"), "--seed", "-1")
    assert_one_line_error(r, code=2, contains="--seed")
    r = cli("generate", "--recipe", "demo", "--out", str(tmp_path / "o"), "--seed", str(2**63))
    assert_one_line_error(r, code=2, contains="--seed")
    assert not (tmp_path / "o").exists()


def test_split_seed_minus_one_is_a_usage_error(tmp_path):
    r = cli("split", str(tmp_path), "--out", str(tmp_path / "o"), "--seed", "-1")
    assert_one_line_error(r, code=2, contains="--seed")


@pytest.mark.parametrize("fractions", ["nan,nan,nan", "inf,0,0", "0.5,nan,0.5", "1,0", "a,b,c"])
def test_split_fractions_nan_is_a_one_line_error(tmp_path, fractions):
    from grnfactory.toolkit.merge_split import parse_fractions

    with pytest.raises(DatasetError, match="--fractions"):
        parse_fractions(fractions)
    r = cli("split", str(tmp_path), "--out", str(tmp_path / "o"), "--seed", "0", "--fractions", fractions)
    assert_one_line_error(r, contains="--fractions")


@pytest.mark.parametrize("lr", ["nan", "inf", "-inf", "0", "-1e-3"])
def test_train_lr_nan_is_a_usage_error(tmp_path, lr):
    r = cli("train", str(tmp_path), "--robot", "panda", "--out", str(tmp_path / "o"), "--lr", lr)
    assert_one_line_error(r, code=2, contains="--lr")


def test_verify_on_a_truncated_labels_manifest_is_a_one_line_error(tmp_path):
    # A labels manifest without its dataset: one line naming what is missing (the checked reader
    # opens the scene manifest first). The truncated manifest inside a real dataset is
    # tests/test_dataset_hardening.py::test_truncated_labels_manifest_is_one_line.
    from grnfactory.dataset import layout

    m = layout.labels_manifest_path(tmp_path, "panda")
    m.parent.mkdir(parents=True)
    m.write_text('{"schema": "grnfactory.labels", "params": {"plan_budget_s": 1.')
    assert_one_line_error(cli("verify", str(tmp_path), "--robot", "panda", "-q"), contains="_manifest.json")
    m.write_text('{"params": 3}')
    assert_one_line_error(cli("verify", str(tmp_path), "--robot", "panda", "-q"), contains="_manifest.json")


def test_show_view_angles_must_be_finite(tmp_path):
    r = cli("show", str(tmp_path), "--scene", "scene_0", "--out", str(tmp_path / "x.png"), "--elev", "nan")
    assert_one_line_error(r, code=2, contains="--elev")


# --- conventions -----------------------------------------------------------------------------------
@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_every_command_help_lists_quiet(name):
    r = cli(name, "--help")
    assert r.exit_code == 0, r.output
    assert "-q, --quiet" in r.stdout


SUMMARY_COMMANDS = ("generate", "annotate", "validate", "verify", "export", "import", "merge", "split", "train")


@pytest.mark.parametrize("name", SUMMARY_COMMANDS)
def test_every_summary_command_help_lists_json(name):
    assert "--json" in cli(name, "--help").stdout


def test_eval_json_takes_a_dash_for_stdout():
    assert "'-': stdout" in cli("eval", "--help").stdout


def test_every_robot_option_lists_the_registry_robots():
    import click

    from grnfactory.recipes import KNOWN_ROBOTS
    from grnfactory.robot_names import ROBOT_NAMES
    from grnfactory.robots import robot_names

    assert list(ROBOT_NAMES) == robot_names() and KNOWN_ROBOTS is ROBOT_NAMES
    ctx = click.Context(main)
    with_robot = []
    for name in COMMANDS:
        cmd = main.get_command(ctx, name)
        for p in cmd.params:
            if p.name == "robot":
                with_robot.append(name)
                assert isinstance(p.type, click.Choice) and tuple(p.type.choices) == ROBOT_NAMES, name
    assert set(with_robot) == {"annotate", "verify", "stats", "export", "import", "train", "eval", "view"}


def test_robot_names_are_written_in_one_place():
    """No module but grnfactory/robot_names.py spells out the robot list."""
    offenders = []
    for p in (ROOT / "grnfactory").rglob("*.py"):
        text = "\n".join(ln for ln in p.read_text().splitlines() if "#" not in ln)  # code, not comments
        if '"pr2_left", "pr2_right"' in text or '"pr2_right", "pr2_left"' in text:
            offenders.append(str(p.relative_to(ROOT)))
    assert offenders == ["grnfactory/robot_names.py"]


class _Stream(io.StringIO):
    def __init__(self, tty: bool) -> None:
        super().__init__()
        self._tty = tty

    def isatty(self) -> bool:
        return self._tty


def test_progress_bars_only_on_a_tty_and_never_with_tqdm_disable(monkeypatch):
    from grnfactory.progress import bars_allowed, tqdm

    monkeypatch.delenv("TQDM_DISABLE", raising=False)
    tty, pipe = _Stream(True), _Stream(False)
    assert bars_allowed(tty) and not bars_allowed(pipe)
    for stream, drawn in ((tty, True), (pipe, False)):
        for _ in tqdm(range(3), file=stream, desc="x"):
            pass
        assert ("x:" in stream.getvalue()) is drawn
    quiet = _Stream(True)
    list(tqdm(range(3), file=quiet, desc="x", disable=True))
    assert quiet.getvalue() == ""
    monkeypatch.setenv("TQDM_DISABLE", "1")
    off = _Stream(True)
    assert not bars_allowed(off)
    list(tqdm(range(3), file=off, desc="x"))
    assert off.getvalue() == ""


def test_every_progress_bar_goes_through_the_helper():
    users = []
    for p in (ROOT / "grnfactory").rglob("*.py"):
        text = p.read_text()
        if p.name != "progress.py":
            assert not re.search(r"^\s*(from tqdm\b|import tqdm\b)", text, re.M), p
        if "from grnfactory.progress import tqdm" in text:
            users.append(p.name)
    assert len(users) >= 8, users


# --- --json outputs (one small real dataset through every summary command) -------------------------
def _json(r) -> dict:
    assert r.exit_code == 0, (r.output, r.exception)
    return json.loads(r.stdout)


@pytest.mark.slow
def test_json_outputs_parse(tmp_path):
    from toolkit_fixtures import make_dataset

    d = tmp_path / "gen"
    g = _json(
        cli("generate", "--recipe", "demo", "--out", str(d), "--split", "val", "--scenes", "1", "-j", "0", "--json")
    )
    assert g["scenes"] == 1 and g["per_split"] == {"val": 1} and g["out"] == str(d)
    v = _json(cli("validate", str(d), "--json", "-q"))
    assert v == {"root": str(d), "valid": True, "problems": []}
    a = _json(cli("annotate", str(d), "--robot", "panda", "-j", "0", "--json", "-q"))
    assert a["objects"] == 2 and a["robot"] == "panda" and a["errors"] >= 0
    ver = _json(cli("verify", str(d), "--robot", "panda", "--json", "-q"))
    assert ver["robot"] == "panda" and isinstance(ver["disagreements"], list)

    ds = tmp_path / "ds"
    make_dataset(ds, seed=3, n_scenes={"train": 3, "val": 1, "test": 1}, shard_size=2)
    e = _json(cli("export", str(ds), "--out", str(tmp_path / "grn"), "--undecided", "infeasible", "--json", "-q"))
    assert e["robot"] == "panda" and set(e["splits"]) == {"train", "val", "test"}
    i = _json(cli("import", str(tmp_path / "grn"), "--out", str(tmp_path / "imp"), "--robot", "panda", "--json", "-q"))
    assert i["splits"]["train"]["scenes"] == e["splits"]["train"]["scenes"]
    s = _json(cli("split", str(ds), "--out", str(tmp_path / "sp"), "--seed", "1", "--json", "-q"))
    assert sum(s["per_split"].values()) == 5
    ds2 = tmp_path / "ds2"
    make_dataset(ds2, seed=4, n_scenes={"train": 2, "val": 1, "test": 1}, shard_size=2)
    m = _json(cli("merge", str(ds), str(ds2), "--out", str(tmp_path / "mg"), "--json", "-q"))
    assert sum(m["per_split"].values()) == 9


@pytest.mark.slow
def test_train_and_eval_json_and_epoch_lines_on_stderr(tmp_path):
    from learn_fixtures import write_dataset

    root = write_dataset(tmp_path / "ds", {"train": 6, "val": 2, "test": 2}, seed=2)
    out = tmp_path / "ck"
    small = ["--epochs", "1", "--batch-size", "4", "--threads", "1", "--model", "mlp"]
    r = cli("train", str(root), "--robot", "panda", "--out", str(out), *small)
    assert r.exit_code == 0, r.output
    assert r.stdout.strip() == f"wrote {out / 'mlp.pt'}"  # per-epoch lines are on stderr only
    assert "epoch" in r.stderr
    t = _json(cli("train", str(root), "--robot", "panda", "--out", str(out), *small, "--json", "-q"))
    assert t == {"checkpoint": str(out / "mlp.pt"), "out": str(out), "model": "mlp", "robot": "panda"}
    ev = cli("eval", str(out / "mlp.pt"), str(root), "--json", "-", "-q")
    doc = _json(ev)
    assert doc["split"] == "test" and list(doc["results"]) == ["MLP"]
    assert "Action" in ev.stderr or "F1" in ev.stderr  # the table moved to stderr
    scene = tmp_path / "scene.json"
    import numpy as np
    from learn_fixtures import make_scene

    scene.write_text(json.dumps(make_scene(np.random.default_rng(0), 0, 4, 3, "test").to_dict()))
    pr = cli("predict", str(out / "mlp.pt"), str(scene), "--out", "-")
    pdoc = _json(pr)
    assert pdoc["scene_id"] == "scene_0" and "objects" in pdoc and "wrote -" in pr.stderr


def test_help_of_every_command_does_not_import_heavy_backends():
    code = (
        "import sys; from click.testing import CliRunner; from grnfactory.cli import COMMANDS, main\n"
        "for n in COMMANDS: assert CliRunner().invoke(main, [n, '--help']).exit_code == 0, n\n"
        "print(sorted(m for m in ('torch', 'pybullet', 'fcl', 'ompl') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, env=os.environ)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"
