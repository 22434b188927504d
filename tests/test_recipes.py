"""Recipes: built-ins load, exact error messages naming file and key, schema, CLI listing."""

import json
import tomllib
from pathlib import Path

import pytest
from click.testing import CliRunner

from grnfactory.cli import main
from grnfactory.errors import RecipeError
from grnfactory.generate.validate import schema_problems
from grnfactory.recipes import Recipe, list_recipes, load_recipe
from grnfactory.resources import recipes_dir

RECIPES_DIR = recipes_dir()

BUILTIN = ["demo", "panda-3d-10", "panda-3d-15", "panda-3d-20", "panda-3d-4", "panda-tabletop-4", "pr2-3d-4"]


def test_builtins_load_with_paper_split_sizes():
    names = [r.name for r in list_recipes()]
    assert names == BUILTIN
    assert load_recipe("panda-3d-4").split_sizes() == {"train": 70000, "val": 10000, "test": 20000}
    for name in ("panda-tabletop-4", "pr2-3d-4"):
        assert load_recipe(name).split_sizes() == {"train": 25000, "val": 5000, "test": 10000}
    for n in (10, 15, 20):
        r = load_recipe(f"panda-3d-{n}")
        assert r.split_sizes() == {"test": 1000} and r.movable.count == n
        assert (r.structures.min, r.structures.max, r.obstacles.min, r.obstacles.max) == (4, 8, 2, 4)
    tt = load_recipe("panda-tabletop-4")
    assert tt.structures.max == 0 and tt.placement.underneath == 0
    assert load_recipe("pr2-3d-4").robot == "pr2_right"
    n, seed = load_recipe("demo").splits["train"]
    assert (n, seed) == (8, 101)
    seeds = [s.seed for r in list_recipes() for s in r.splits.values()]
    assert len(seeds) == len(set(seeds)), "every split has its own seed"


def test_every_recipe_file_opens_with_a_comment_and_matches_the_schema():
    for p in sorted(RECIPES_DIR.glob("*.toml")):
        assert p.read_text().startswith("# "), p
        assert schema_problems("recipe", tomllib.loads(p.read_text()), p.name) == []


def test_to_dict_round_trip_and_schema():
    r = load_recipe("panda-3d-4")
    d = r.to_dict()
    assert Recipe.from_dict(json.loads(json.dumps(d))) == r
    assert schema_problems("recipe", d, "x") == []


def test_load_by_path(tmp_path):
    p = tmp_path / "mine.toml"
    p.write_text((RECIPES_DIR / "demo.toml").read_text().replace('name = "demo"', 'name = "mine"'))
    assert load_recipe(str(p)).name == "mine"


def _write(tmp_path: Path, old: str, new: str) -> str:
    text = (RECIPES_DIR / "demo.toml").read_text()
    assert old in text
    p = tmp_path / "bad.toml"
    p.write_text(text.replace(old, new, 1))
    return str(p)


@pytest.mark.parametrize(
    "old,new,message",
    [
        ("count = 2", "count = 2\ncolour = 3", "movable.colour: unknown key"),
        ('robot = "panda"', 'robot = "panda"\nrobots = 1', "robots: unknown key"),
        ("count = 2", 'count = "two"', "movable.count: expected an integer, got a string ('two')"),
        ("count = 2", "count = 2.5", "movable.count: expected an integer, got a number (2.5)"),
        ("gap = [0.25, 0.4]", "gap = [0.4, 0.25]", "structures.rack.gap: impossible range [0.4, 0.25] (min > max)"),
        ("gap = [0.25, 0.4]", "gap = 0.3", "structures.rack.gap: expected a range [min, max], got 0.3"),
        ("height = [0.05, 0.22]", "height = [-0.05, 0.22]", "movable.height: must be > 0, got -0.05"),
        ("min = 1\nmax = 2", "min = 3\nmax = 2", "structures: impossible range min=3 > max=2"),
        (
            'holders = ["sides", "corners"]',
            'holders = ["legs"]',
            "structures.rack.holders: unknown value 'legs'; known: sides, corners",
        ),
        ("max_tries = 300 ", "", "max_tries: missing key"),
        (
            "train = { scenes = 8, seed = 101 }",
            "training = { scenes = 8, seed = 101 }",
            "splits.training: unknown split; known: train, val, test",
        ),
        (
            'types = ["rack", "bar", "basket", "counter"]',
            'types = ["rack", "bar", "basket"]',
            "structures.counter: section given but 'counter' is not in structures.types",
        ),
        ("angle = [-2.6, 2.6]", "angle = [-4.0, 2.6]", "workspace.angle: must lie within [-pi, pi], got [-4.0, 2.6]"),
    ],
)
def test_bad_recipes_name_file_and_key(tmp_path, old, new, message):
    path = _write(tmp_path, old, new)
    with pytest.raises(RecipeError) as info:
        load_recipe(path)
    assert str(info.value) == f"{path}: {message}"


def test_underneath_without_covering_structures_is_refused(tmp_path):
    text = (RECIPES_DIR / "panda-tabletop-4.toml").read_text().replace("underneath = 0.0", "underneath = 0.1")
    p = tmp_path / "tt.toml"
    p.write_text(text)
    with pytest.raises(RecipeError) as info:
        load_recipe(str(p))
    assert (
        str(info.value)
        == f"{p}: placement.underneath: needs structures of type 'rack' or 'bar' (nothing to be underneath)"
    )


def test_unknown_name_and_bad_toml(tmp_path):
    with pytest.raises(RecipeError, match=r"^unknown recipe 'nope'; known: demo, panda-3d-10, "):
        load_recipe("nope")
    p = tmp_path / "x.toml"
    p.write_text("name = ")
    with pytest.raises(RecipeError, match=rf"^{p}: not valid TOML"):
        load_recipe(str(p))


def test_cli_recipes_lists_one_line_each_and_generate_reports_recipe_errors(tmp_path):
    res = CliRunner().invoke(main, ["recipes"])
    assert res.exit_code == 0
    lines = res.output.strip().splitlines()
    assert [ln.split()[0] for ln in lines] == BUILTIN
    assert "robot=pr2_right" in lines[-1] and "train 25000/val 5000/test 10000" in lines[-1]
    path = _write(tmp_path, "count = 2", "count = 2\ncolour = 3")
    res = CliRunner().invoke(main, ["generate", "--recipe", path, "--out", str(tmp_path / "d")])
    assert res.exit_code == 1
    assert res.output == f"Error: {path}: movable.colour: unknown key\n"
    assert not (tmp_path / "d").exists()


# --- the paper's datasets (§5.1, App. B) ------------------------------------------------------------
def _counts(r: Recipe) -> tuple:
    return (r.movable.count, r.structures.min, r.structures.max, r.obstacles.min, r.obstacles.max)


def _dimension_ranges(r: Recipe) -> dict[str, list]:
    """Every [lo, hi] dimension range of the movable boxes, obstacles and structure types, by dotted key."""
    d = r.to_dict()
    out = {}
    for sec in ("movable", "obstacles"):
        out.update({f"{sec}.{k}": v for k, v in d[sec].items() if isinstance(v, list)})
    for t in d["structures"]["types"]:
        out.update(
            {
                f"structures.{t}.{k}": v
                for k, v in d["structures"][t].items()
                if isinstance(v, list) and all(isinstance(x, (int, float)) for x in v)
            }
        )
    return out


def test_recipe_counts_match_the_paper():
    # §5.1: "4 movable objects, 1 to 4 structures and 0 to 4 obstacles"
    assert _counts(load_recipe("panda-3d-4")) == (4, 1, 4, 0, 4)
    # "0 structures, 4 movable objects and up to 4 obstacles, all placed on the same support surface"
    tt = load_recipe("panda-tabletop-4")
    assert _counts(tt) == (4, 0, 0, 0, 4) and tt.structures.types == ()
    # "the same parameters as the Panda-3D dataset"
    p4, pr2 = load_recipe("panda-3d-4"), load_recipe("pr2-3d-4")
    assert _counts(pr2) == _counts(p4) and pr2.structures.types == p4.structures.types
    assert "basket" in pr2.structures.types
    # 10/15/20 movable objects, "a number of structures ranging from 4 to 8, as well as 2 to 4 obstacles"
    for n in (10, 15, 20):
        assert _counts(load_recipe(f"panda-3d-{n}")) == (n, 4, 8, 2, 4)


def test_pr2_dimension_ranges_are_panda_3d_4s_except_the_working_heights():
    p4, pr2 = _dimension_ranges(load_recipe("panda-3d-4")), _dimension_ranges(load_recipe("pr2-3d-4"))
    assert set(p4) == set(pr2)
    differ = {k for k in p4 if p4[k] != pr2[k]}
    # the heights of covering/support surfaces are raised to the PR2's reach (said in the file's comment)
    assert differ == {"structures.rack.bottom", "structures.bar.height", "structures.counter.height"}
    assert "working height" in (RECIPES_DIR / "pr2-3d-4.toml").read_text()


@pytest.mark.parametrize("n", [10, 15, 20])
def test_ood_dimension_ranges_contain_and_extend_panda_3d_4s(n):
    base, big = _dimension_ranges(load_recipe("panda-3d-4")), _dimension_ranges(load_recipe(f"panda-3d-{n}"))
    assert set(base) == set(big)
    for k in base:
        assert big[k][0] <= base[k][0] and big[k][1] >= base[k][1], (k, base[k], big[k])
    larger = [k for k in base if big[k][1] > base[k][1]]
    assert len(larger) >= 10, larger  # "larger objects": many upper bounds strictly larger


def test_header_comments_cite_section_5_1():
    for p in sorted(RECIPES_DIR.glob("*.toml")):
        head = p.read_text().split("\nname = ")[0]
        assert "§5.3" not in head, p
        if p.stem != "demo":
            assert "§5.1" in head, p


# --- robot names, new fields, impossible geometry, unreadable files --------------------------------
def test_known_robots_constant_matches_the_registry_and_the_schema():
    from grnfactory.recipes import KNOWN_ROBOTS
    from grnfactory.robots import robot_names

    assert list(KNOWN_ROBOTS) == robot_names()
    schema = json.loads((recipes_dir().parent / "schemas" / "recipe.schema.json").read_text())
    assert schema["properties"]["robot"]["enum"] == list(KNOWN_ROBOTS)


def test_recipe_loading_does_not_import_robot_backends():
    import subprocess
    import sys

    code = (
        "import sys; from grnfactory.recipes import list_recipes; list_recipes(); "
        "print(sorted(m for m in ('pybullet', 'fcl', 'grnfactory.robots') if m in sys.modules))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=str(recipes_dir().parent)
    )
    assert out.stdout.strip() == "[]"


@pytest.mark.parametrize(
    "old,new,message",
    [
        ('robot = "panda"', 'robot = "kuka"', "robot: unknown value 'kuka'; known: panda, pr2_left, pr2_right"),
        (
            'fallback = "renormalise"',
            'fallback = "random"',
            "placement.fallback: unknown value 'random'; known: renormalise, restart",
        ),
        ("yaw_jitter = 0.35", "", "structures.yaw_jitter: missing key"),
        (
            "underneath_headroom = 0.01",
            "underneath_headroom = -0.01",
            "placement.underneath_headroom: must be >= 0, got -0.01",
        ),
        (
            "movable_radius = [0.25, 1.0]",
            "movable_radius = [1.5, 1.6]",
            "workspace.movable_radius: no movable box fits: radius 1.5 m is beyond the workspace corner (1.393 m for the smallest box)",
        ),
        (
            "structure_radius = [0.45, 0.8]",
            "structure_radius = [1.3, 1.4]",
            "workspace.structure_radius: no rack fits: radius 1.3 m is beyond the workspace corner (1.237 m for the smallest rack)",
        ),
        ("z_max = 1.25", "z_max = 0.27", "structures.rack: the smallest rack (0.280 m) is taller than workspace.z_max"),
        (
            "height = [0.05, 0.22]",
            "height = [0.6, 0.7]",
            "placement.underneath: no structure can cover a box: the largest clear height is 0.53 m, the smallest box "
            "needs 0.61 m (movable.height min + placement.underneath_headroom)",
        ),
    ],
)
def test_more_bad_recipes(tmp_path, old, new, message):
    path = _write(tmp_path, old, new)
    with pytest.raises(RecipeError) as info:
        load_recipe(path)
    assert str(info.value) == f"{path}: {message}"


def test_non_utf8_recipe_is_a_one_line_error(tmp_path):
    p = tmp_path / "latin1.toml"
    p.write_bytes((RECIPES_DIR / "demo.toml").read_bytes().replace(b"tiny demo", b"tiny d\xe9mo"))
    with pytest.raises(RecipeError) as info:
        load_recipe(str(p))
    off = (RECIPES_DIR / "demo.toml").read_bytes().index(b"tiny demo") + 6
    assert str(info.value) == f"{p}: not UTF-8 text (byte {off}); save the recipe as UTF-8"
    res = CliRunner().invoke(main, ["generate", "--recipe", str(p), "--out", str(tmp_path / "d")])
    assert res.exit_code == 1 and res.output == f"Error: {info.value}\n"


def test_recipes_command_with_no_builtin_recipes_is_an_error(tmp_path, monkeypatch):
    import grnfactory.resources as res_mod

    empty = tmp_path / "recipes"
    empty.mkdir()
    monkeypatch.setattr(res_mod, "_candidates", lambda name: [empty])
    res = CliRunner().invoke(main, ["recipes"])
    assert res.exit_code == 1
    assert res.output == (
        f"Error: no built-in recipes found (looked for *.toml in: {empty}); "
        "the installation is incomplete: reinstall grnfactory\n"
    )
