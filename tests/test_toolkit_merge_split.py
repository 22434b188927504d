"""grnfactory merge / split: renumbering, labels following scenes, compatibility refusals."""

import json
from collections import Counter
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner
from toolkit_fixtures import make_dataset, reseal

from grnfactory.cli import main
from grnfactory.dataset import layout
from grnfactory.dataset.shards import SCHEMA_VERSION_KEY
from grnfactory.generate.validate import validate_dataset
from grnfactory.recipes import load_recipe
from grnfactory.toolkit.io import iter_label_shards, iter_scene_shards
from grnfactory.toolkit.merge_split import split_assignment


def labels_schema_problems(root, robot="panda"):
    """Violations of schemas/labels.schema.json by the labels manifest and every label row."""
    import jsonschema

    schema = json.loads((Path(__file__).resolve().parent.parent / "schemas" / "labels.schema.json").read_text())
    row_schema = dict(schema["$defs"]["row"], **{"$defs": schema["$defs"]})
    v_row, v_man = (
        jsonschema.Draft202012Validator(row_schema),
        jsonschema.Draft202012Validator(schema["$defs"]["manifest"]),
    )
    out = [e.message for e in v_man.iter_errors(json.loads(layout.labels_manifest_path(root, robot).read_text()))]
    for p in layout.labels_dir(root, robot).glob("labels-*.parquet"):
        for row in pq.read_table(p).to_pylist():
            out += [f"{p.name}: {e.message}" for e in v_row.iter_errors(json.loads(json.dumps(row)))]
    return out


def _scenes(root):
    return [s for _, sh in iter_scene_shards(root) for s in sh]


def _labels(root, robot="panda"):
    return [a for _, sh in iter_label_shards(root, robot) for a in sh]


def _key(s):  # what identifies a scene whatever its new id
    return (s.recipe, s.seed)


def _run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def test_merge_renumbers_and_keeps_labels(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    make_dataset(a, seed=1, n_scenes={"train": 4, "test": 2})
    make_dataset(b, seed=2, n_scenes={"train": 3, "val": 2})
    r = _run("merge", a, b, "--out", tmp_path / "m")
    assert r.exit_code == 0, r.output
    assert r.stdout == f"merged 2 datasets into {tmp_path / 'm'}: train 7, val 2, test 2 scenes\n"
    m = _scenes(tmp_path / "m")
    assert [(s.split, s.scene_id, s.index) for s in m if s.split == "train"] == [
        ("train", f"scene_{i}", i) for i in range(7)
    ]
    src = {(_key(s), s.split): s for s in _scenes(a) + _scenes(b)}
    for s in m:
        o = src[(_key(s), s.split)]
        assert s.objects == o.objects
    # every label row follows its scene: same labels under the scene's new id
    old = {(_key(s), s.split, s.scene_id) for s in _scenes(a) + _scenes(b)}
    new_id = {}
    for s in m:
        new_id[(_key(s), s.split)] = s.scene_id
    lab_src = {}
    for root in (a, b):
        ids = {(s.split, s.scene_id): _key(s) for s in _scenes(root)}
        for x in _labels(root):
            lab_src[(ids[(x.split, x.scene_id)], x.split, x.object_id)] = x
    lab_m = _labels(tmp_path / "m")
    assert len(lab_m) == len(lab_src) and old
    by_id = {(s.split, s.scene_id): _key(s) for s in m}
    for x in lab_m:
        o = lab_src[(by_id[(x.split, x.scene_id)], x.split, x.object_id)]
        assert (x.types, x.failing_stage, x.status, x.planning_time_s) == (
            o.types,
            o.failing_stage,
            o.status,
            o.planning_time_s,
        )
    man = json.loads((tmp_path / "m" / "_manifest.json").read_text())
    assert man["splits"]["train"]["scenes"] == 7 and man["recipe_name"] == "demo"
    assert man["splits"]["train"]["first_scene_seed"] == m[0].seed
    assert validate_dataset(tmp_path / "m") == []  # the generate-schema manifest, checksums, invariants
    assert labels_schema_problems(tmp_path / "m") == []
    rec = json.loads((tmp_path / "m" / "_toolkit.json").read_text())
    assert rec["created_by"] == "grnfactory merge" and [i["source"] for i in rec["inputs"]] == [str(a), str(b)]
    assert rec["inputs"][1]["scene_offsets"] == {"train": 4, "val": 0, "test": 2}
    lman = json.loads((tmp_path / "m" / "labels" / "panda" / "_manifest.json").read_text())
    assert lman["objects"] == len(lab_m) and lman["complete"] is True and lman["params"]["plan_budget_s"] == 5.0
    assert lman["scenes_per_shard"] == 3 and sorted(lman["shards"]) == [
        "test-00000",
        "train-00000",
        "train-00001",
        "train-00002",
        "val-00000",
    ]


def test_merge_refusals(tmp_path):
    a = tmp_path / "a"
    make_dataset(a, seed=1, n_scenes={"train": 2})
    cases = {
        "robot": dict(robot="pr2_left"),
        "recipe": dict(recipe="demo-b"),
        "content": dict(
            recipe_changes={
                "placement": {
                    **load_recipe("demo").to_dict()["placement"],
                    "random": 1.0,
                    "proximity": 0.0,
                    "underneath": 0.0,
                }
            }
        ),
        "params": dict(params={"plan_budget_s": 9.0}),
    }
    for name, kw in cases.items():
        make_dataset(tmp_path / name, seed=2, n_scenes={"train": 2}, **kw)
    r = _run("merge", a, tmp_path / "robot", "--out", tmp_path / "o")
    assert r.exit_code == 1
    assert r.output.endswith(
        f"Error: incompatible datasets: scene robot 'panda' in {a} vs 'pr2_left' in {tmp_path / 'robot'}\n"
    )
    r = _run("merge", a, tmp_path / "recipe", "--out", tmp_path / "o")
    assert r.output.endswith(
        f"Error: incompatible datasets: recipe family 'demo' in {a} vs 'demo-b' in {tmp_path / 'recipe'}\n"
    )
    r = _run("merge", a, tmp_path / "content", "--out", tmp_path / "o")
    assert r.output.endswith(
        f"Error: incompatible datasets: recipe 'demo' differs between {a} and "
        f"{tmp_path / 'content'} (section 'placement')\n"
    )
    r = _run("merge", a, tmp_path / "params", "--out", tmp_path / "o")
    assert r.output.endswith(
        f"Error: incompatible datasets: annotation params for 'panda' differ between {a} and "
        f"{tmp_path / 'params'} ('plan_budget_s')\n"
    )
    # labelled robots differ: drop b's labels
    make_dataset(tmp_path / "nolab", seed=3, n_scenes={"train": 2})
    for p in (tmp_path / "nolab" / "labels" / "panda").iterdir():
        p.unlink()
    r = _run("merge", a, tmp_path / "nolab", "--out", tmp_path / "o")
    assert r.output.endswith(
        f"Error: incompatible datasets: labelled robots [panda] in {a} vs [] in {tmp_path / 'nolab'}\n"
    )
    # a scene schema version from the future
    make_dataset(tmp_path / "v2", seed=4, n_scenes={"train": 2})
    p = layout.scene_shard_path(tmp_path / "v2", "train", 0)
    t = pq.read_table(p)
    pq.write_table(t.replace_schema_metadata({**t.schema.metadata, SCHEMA_VERSION_KEY: b"2"}), p)
    r = _run("merge", a, tmp_path / "v2", "--out", tmp_path / "o")
    assert r.output.endswith(
        f"Error: {p}: scene shard does not match its manifest checksum (modified, replaced or corrupt)\n"
    )
    reseal(tmp_path / "v2")
    r = _run("merge", a, tmp_path / "v2", "--out", tmp_path / "o")
    assert r.output.endswith(f"Error: {p}: schema version 2 is not supported (this grnfactory reads <= 1)\n")
    # the same dataset twice: the same scenes twice
    r = _run("merge", a, a, "--out", tmp_path / "o")
    assert r.output.endswith(
        f"Error: incompatible datasets: {a}/train/scene_0 repeats {a}/train/scene_0 "
        f"(recipe 'demo', seed {_scenes(a)[0].seed})\n"
    )
    assert not (tmp_path / "o").exists()  # nothing half-written is left behind
    r = _run("merge", a, "--out", tmp_path / "o")
    assert r.output.endswith("Error: merge needs at least two datasets\n")


def test_split_fractions_determinism_and_labels(tmp_path):
    make_dataset(tmp_path / "d", seed=5, n_scenes={"train": 12, "val": 3, "test": 5}, shard_size=4)
    r = _run(
        "split",
        tmp_path / "d",
        "--out",
        tmp_path / "s1",
        "--fractions",
        "0.5,0.25,0.25",
        "--seed",
        9,
        "--shard-size",
        3,
    )
    assert r.exit_code == 0, r.output
    assert r.stdout == f"split {tmp_path / 'd'} into {tmp_path / 's1'}: train 10, val 5, test 5 scenes\n"
    assert (
        _run(
            "split",
            tmp_path / "d",
            "--out",
            tmp_path / "s2",
            "--fractions",
            "0.5,0.25,0.25",
            "--seed",
            9,
            "--shard-size",
            3,
        ).exit_code
        == 0
    )
    files1 = {p.relative_to(tmp_path / "s1"): p.read_bytes() for p in (tmp_path / "s1").rglob("*.parquet")}
    files2 = {p.relative_to(tmp_path / "s2"): p.read_bytes() for p in (tmp_path / "s2").rglob("*.parquet")}
    assert files1 == files2 and len(list((tmp_path / "s1" / "scenes" / "train").iterdir())) == 4
    orig, new = _scenes(tmp_path / "d"), _scenes(tmp_path / "s1")
    assert Counter(_key(s) for s in orig) == Counter(_key(s) for s in new)
    assert Counter(s.split for s in new) == {"train": 10, "val": 5, "test": 5}
    for split in ("train", "val", "test"):
        assert [s.index for s in new if s.split == split] == list(range(sum(s.split == split for s in new)))
    assert split_assignment(20, (0.5, 0.25, 0.25), 9) == [{_key(s): s.split for s in new}[_key(o)] for o in orig]
    assert split_assignment(20, (0.5, 0.25, 0.25), 10) != split_assignment(20, (0.5, 0.25, 0.25), 9)
    # labels follow their scenes, and label shard k holds the rows of scene shard k
    old_ids = {(s.split, s.scene_id): _key(s) for s in orig}
    src = {(old_ids[(x.split, x.scene_id)], x.object_id): x for x in _labels(tmp_path / "d")}
    new_ids = {(s.split, s.scene_id): _key(s) for s in new}
    lab = _labels(tmp_path / "s1")
    assert len(lab) == len(src)
    for x in lab:
        o = src[(new_ids[(x.split, x.scene_id)], x.object_id)]
        assert (x.types, x.status, x.error) == (o.types, o.status, o.error)
    # label shard k of a split holds the scenes [k*C, (k+1)*C), C from the input's labels manifest (4)
    for p, anns in iter_label_shards(tmp_path / "s1", "panda"):
        k = int(p.stem.split("-")[-1])
        assert {int(a.scene_id.split("_")[1]) // 4 for a in anns} == {k}
    lman = json.loads((tmp_path / "s1" / "labels" / "panda" / "_manifest.json").read_text())
    assert lman["complete"] is True and lman["scenes_per_shard"] == 4 and lman["objects"] == len(lab)
    assert validate_dataset(tmp_path / "s1") == []
    assert labels_schema_problems(tmp_path / "s1") == []
    man = json.loads((tmp_path / "s1" / "_manifest.json").read_text())
    assert man["shard_size"] == 3 and man["counts"]["per_split"] == {"train": 10, "val": 5, "test": 5}


@pytest.mark.parametrize(
    "fractions, message",
    [
        ("0.7,0.2", "need three non-negative fractions summing to 1"),
        ("0.7,0.2,0.2", "need three non-negative fractions summing to 1"),
        ("a,b,c", "expected three numbers like 0.7,0.1,0.2"),
    ],
)
def test_split_bad_fractions(tmp_path, fractions, message):
    make_dataset(tmp_path / "d", seed=5, n_scenes={"train": 2})
    r = _run("split", tmp_path / "d", "--out", tmp_path / "o", "--fractions", fractions, "--seed", 1)
    assert r.exit_code == 1 and r.output.endswith(f"Error: --fractions {fractions!r}: {message}\n")
