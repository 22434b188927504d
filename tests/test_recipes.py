"""Recipes: built-ins load, exact error messages naming file and key, schema, CLI listing."""

import json
import tomllib
from pathlib import Path

import pytest
from click.testing import CliRunner

from grnfactory.cli import main
from grnfactory.errors import RecipeError
from grnfactory.generate.validate import schema_problems
from grnfactory.recipes import RECIPES_DIR, Recipe, list_recipes, load_recipe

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
        ('holders = ["sides", "corners"]', 'holders = ["legs"]', "structures.rack.holders: unknown value 'legs'; known: sides, corners"),
        ("max_tries = 300 ", "", "max_tries: missing key"),
        ("train = { scenes = 8, seed = 101 }", "training = { scenes = 8, seed = 101 }",
         "splits.training: unknown split; known: train, val, test"),
        ('types = ["rack", "bar", "basket", "counter"]', 'types = ["rack", "bar", "basket"]',
         "structures.counter: section given but 'counter' is not in structures.types"),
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
    assert str(info.value) == f"{p}: placement.underneath: needs structures of type 'rack' or 'bar' (nothing to be underneath)"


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
