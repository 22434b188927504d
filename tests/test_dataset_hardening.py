"""Issue 10, dataset half: hostile or damaged datasets give one-line errors, never a silent wrong result
or a write outside --out. Each test names the finding it covers."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner
from toolkit_fixtures import make_dataset, reseal

from grnfactory.cli import main
from grnfactory.dataset import layout
from grnfactory.dataset.reader import Dataset
from grnfactory.dataset.shards import SCHEMA_VERSION_KEY, write_atomic_json, write_shard
from grnfactory.errors import DatasetError


@pytest.fixture(scope="module")
def pristine(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("pristine") / "d"
    make_dataset(root, seed=7, n_scenes={"train": 4, "val": 2}, shard_size=2, error_rate=0.0)
    return root


@pytest.fixture()
def ds(pristine, tmp_path) -> Path:
    d = tmp_path / "d"
    shutil.copytree(pristine, d)
    return d


def _cli(*args) -> tuple[int, str]:
    r = CliRunner().invoke(main, [str(a) for a in args])
    return r.exit_code, r.output


def _one_line_error(code_output: tuple[int, str], *needles: str) -> str:
    code, out = code_output
    assert code == 1, out
    last = out.strip().splitlines()[-1]
    assert last.startswith("Error: ") and "Traceback" not in out, out
    for n in needles:
        assert n in last, last
    return last


def _stats_and_export_refuse(d: Path, tmp_path: Path, *needles: str) -> None:
    _one_line_error(_cli("stats", d), *needles)
    _one_line_error(_cli("export", d, "--out", tmp_path / "o"), *needles)
    assert not (tmp_path / "o").exists()


def _rewrite_rows(path: Path, fn) -> None:
    """Rewrite a shard's rows with ``fn(rows) -> rows`` (its schema and metadata kept)."""
    t = pq.read_table(path)
    write_shard(path, pa.Table.from_pylist(fn(t.to_pylist()), schema=t.schema))


# --- export writes outside --out ---------------------------------------------------------------------
@pytest.mark.parametrize("bad_id", ["../../../../x", "/tmp/grnfactory-escape-x", "scene_0/../../x"])
def test_export_refuses_a_scene_id_that_escapes_out(ds, tmp_path, bad_id):
    p = layout.scene_shard_path(ds, "train", 0)

    def evil(rows):
        rows[0]["scene_id"] = bad_id
        return rows

    _rewrite_rows(p, evil)
    reseal(ds)
    before = set(Path("/tmp").glob("grnfactory-escape-*")) | set(tmp_path.parent.rglob("x.json"))
    for cmd in (
        ["export", ds, "--out", tmp_path / "o"],
        ["stats", ds],
        ["annotate", ds, "--robot", "panda", "-q", "--scenes-per-shard", "2"],
    ):
        _one_line_error(_cli(*cmd), "is not a safe name")
    assert set(Path("/tmp").glob("grnfactory-escape-*")) | set(tmp_path.parent.rglob("x.json")) == before
    assert not (tmp_path / "o").exists()
    assert not any(ds.parents[1].rglob("x.json"))


def test_every_write_is_proven_inside_out(tmp_path):
    assert layout.inside(tmp_path, "train_set", "scenes") == (tmp_path / "train_set" / "scenes").resolve()
    for parts in (("..", "x.json"), ("/etc/x.json",), ("a", "..", "..", "x")):
        with pytest.raises(DatasetError, match="resolves outside"):
            layout.inside(tmp_path, *parts)
    for bad in ("../x", "/abs", "", ".hidden", "a/b", "x" * 200, 5):
        with pytest.raises(DatasetError, match="not a safe name"):
            layout.check_component(bad, "scene id")


def test_object_id_and_robot_are_checked_where_shards_are_read(ds, tmp_path):
    p = layout.scene_shard_path(ds, "val", 0)

    def evil(rows):
        rows[0]["objects"][-1]["id"] = "../object1"
        return rows

    _rewrite_rows(p, evil)
    reseal(ds)
    _stats_and_export_refuse(ds, tmp_path, "object id '../object1' is not a safe name")
    with pytest.raises(DatasetError, match="robot '../r' is not a safe name"):
        Dataset(ds).labels_manifest("../r")


# --- damaged label sets -------------------------------------------------------------------------------
def test_deleted_label_shard_is_an_error(ds, tmp_path):
    p = layout.label_shard_path(ds, "panda", "train", 1)
    p.unlink()
    _stats_and_export_refuse(ds, tmp_path, str(p), "label shard listed in the manifest is missing")


def test_label_shard_swapped_in_from_another_dataset(ds, tmp_path):
    other = tmp_path / "other"
    make_dataset(other, seed=99, n_scenes={"train": 4, "val": 2}, shard_size=2, error_rate=0.0)
    p = layout.label_shard_path(ds, "panda", "train", 0)
    shutil.copy(layout.label_shard_path(other, "panda", "train", 0), p)
    _stats_and_export_refuse(ds, tmp_path, str(p), "does not match its manifest checksum")


@pytest.mark.parametrize(
    "name",
    [
        "labels/panda/labels-train-00000-copy.parquet",
        "scenes/train/scenes-train-00000-copy.parquet",
        "scenes/x.parquet",
    ],
)
def test_stray_copied_shard_is_refused_not_read(ds, tmp_path, name):
    src = ds / name.replace("-copy", "") if "copy" in name else layout.scene_shard_path(ds, "train", 0)
    shutil.copy(src, ds / name)
    _stats_and_export_refuse(ds, tmp_path, str(ds / name), "not listed in _manifest.json")
    # annotate must not count them either (it wrote duplicated rows from a copied scene shard)
    _one_line_error(_cli("annotate", ds, "--robot", "panda", "-q", "--scenes-per-shard", "2"), str(ds / name))


def test_interrupted_annotate_shard_is_named_as_such(ds, tmp_path):
    p = layout.label_shard_path(ds, "panda", "val", 7)
    shutil.copy(layout.label_shard_path(ds, "panda", "val", 0), p)
    _one_line_error(_cli("stats", ds), str(p), "an interrupted annotate: rerun it")


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda rows: rows + [dict(rows[0])], "duplicated label row scene_0/object"),
        (lambda rows: [dict(rows[0], object_id="object77")] + rows[1:], "names no movable object of its scenes"),
        (lambda rows: rows[:-1], "no label row for movable object"),
        (lambda rows: list(reversed(rows)), "not in scene then object order"),
    ],
)
def test_label_rows_must_be_exactly_the_movable_objects(ds, tmp_path, mutate, message):
    p = layout.label_shard_path(ds, "panda", "train", 0)
    _rewrite_rows(p, mutate)
    reseal(ds)  # consistent metadata: only the row check can catch it
    _stats_and_export_refuse(ds, tmp_path, str(p), message)


# --- stale labels after the scenes change ---------------------------------------------------------------
def test_scene_shard_replaced_by_another_datasets(ds, tmp_path):
    """Same ids, other scenes: the labels were made from other scene shards."""
    other = tmp_path / "other"
    make_dataset(other, seed=99, n_scenes={"train": 4, "val": 2}, shard_size=2, error_rate=0.0)
    p = layout.scene_shard_path(ds, "train", 1)
    shutil.copy(layout.scene_shard_path(other, "train", 1), p)
    # the scene manifest alone catches the swap ...
    _stats_and_export_refuse(ds, tmp_path, str(p), "scene shard does not match its manifest checksum")
    _one_line_error(
        _cli("annotate", ds, "--robot", "panda", "-q", "--scenes-per-shard", "2"),
        "scene shard does not match its manifest checksum",
    )
    # ... and with the scene manifest rewritten to bless it, the labels manifest still does
    from dataclasses import replace

    from grnfactory.dataset.manifest import SceneManifest
    from grnfactory.dataset.shards import sha256_of

    m = SceneManifest.read(ds)
    fix = {
        e.file: replace(e, sha256=sha256_of(ds / e.file), bytes=(ds / e.file).stat().st_size) for e in m.shard_entries()
    }
    replace(m, splits={s: replace(v, shards=tuple(fix[e.file] for e in v.shards)) for s, v in m.splits.items()}).write(
        ds
    )
    stale = layout.label_shard_path(ds, "panda", "train", 1)
    for cmd in (
        ["stats", ds],
        ["export", ds, "--out", tmp_path / "o"],
        ["annotate", ds, "--robot", "panda", "-q", "--scenes-per-shard", "2"],
    ):
        _one_line_error(_cli(*cmd), f"{stale}: stale labels", "scenes/train/scenes-train-00001.parquet", "--fresh")
    assert not (tmp_path / "o").exists()


def test_deleted_scene_shard(ds, tmp_path):
    p = layout.scene_shard_path(ds, "train", 1)
    p.unlink()
    for cmd in (
        ["stats", ds],
        ["export", ds, "--out", tmp_path / "o"],
        ["annotate", ds, "--robot", "panda", "-q", "--scenes-per-shard", "2"],
    ):
        _one_line_error(_cli(*cmd), str(p), "scene shard listed in the manifest is missing")
    _one_line_error(_cli("verify", ds, "--robot", "panda", "-q"), "scene shard listed in the manifest is missing")


# --- NaN, inf, huge numbers -------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "field, value, message",
    [
        ("pose", math.nan, "pose x, y, z (m): 1 value(s) are NaN or infinite"),
        ("abs_pose", 1e308, "abs_pose x, y, z (m): value 1e+308 is outside"),
        ("abs_pose", -math.inf, "NaN or infinite"),
        ("dimensions", -0.1, "dimensions (m): value -0.1 is outside"),
    ],
)
def test_non_finite_or_huge_scene_numbers(ds, tmp_path, field, value, message):
    p = layout.scene_shard_path(ds, "val", 0)

    def evil(rows):
        rows[0]["objects"][-1][field][0] = value
        return rows

    _rewrite_rows(p, evil)
    reseal(ds)
    _stats_and_export_refuse(ds, tmp_path, str(p), message)


@pytest.mark.parametrize(
    "column, value, message",
    [
        ("planning_time_s", math.nan, "planning_time_s: 1 value(s) are NaN or infinite"),
        ("planning_time_s", -1.0, "planning_time_s: value -1 is outside"),
        ("planner_budget_s", math.inf, "planner_budget_s: 1 value(s) are NaN or infinite"),
    ],
)
def test_non_finite_label_numbers(ds, tmp_path, column, value, message):
    p = layout.label_shard_path(ds, "panda", "val", 0)

    def evil(rows):
        rows[0][column] = value
        return rows

    _rewrite_rows(p, evil)
    reseal(ds)
    _stats_and_export_refuse(ds, tmp_path, str(p), message)


def test_json_writers_refuse_nan(tmp_path):
    with pytest.raises(ValueError):
        write_atomic_json(tmp_path / "x.json", {"a": math.nan})
    assert not (tmp_path / "x.json").exists()


@pytest.fixture(scope="module")
def grn(pristine, tmp_path_factory) -> Path:
    from grnfactory.toolkit.grn_export import export_grn

    out = tmp_path_factory.mktemp("grn") / "g"
    export_grn(pristine, out, undecided="infeasible")
    return out


@pytest.mark.parametrize(
    "column, value, message",
    [
        ("planning_time", -1, "column 'planning_time' must be a number of seconds in [0, 1e+09], got -1"),
        ("Nb_Top_grasps", 2147483648, "column 'Nb_Top_grasps' must be an integer in [1, 1000000], got 2147483648"),
        ("Nb_Top_grasps", 1e300, "column 'Nb_Top_grasps' must be an integer in [1, 1000000], got 1e+300"),
        ("abs_x", 1e300, "column 'abs_x' must be a number in [-10000, 10000], got 1e+300"),
    ],
)
def test_import_refuses_impossible_values(grn, tmp_path, column, value, message):
    g = tmp_path / "g"
    shutil.copytree(grn, g)
    table = g / "train_set" / "data" / "data_annotated.json"
    d = json.loads(table.read_text())
    d[column]["0"] = value
    table.write_text(json.dumps(d))
    _one_line_error(_cli("import", g, "--out", tmp_path / "o", "--robot", "panda"), message)
    assert not (tmp_path / "o").exists()


def test_import_refuses_negative_dimensions(grn, tmp_path):
    g = tmp_path / "g"
    shutil.copytree(grn, g)
    f = sorted((g / "train_set" / "scenes").glob("scene_*.json"))[0]
    d = json.loads(f.read_text())
    oid = next(k for k in d["objects"] if k.startswith("object"))
    d["objects"][oid]["dimensions"][1] = -0.2
    f.write_text(json.dumps(d))
    _one_line_error(
        _cli("import", g, "--out", tmp_path / "o", "--robot", "panda"),
        f"object {oid!r}: field 'dimensions' must be a list of 3 numbers of metres in [1e-06, 1000]",
    )


# --- label schema version ---------------------------------------------------------------------------------
def test_older_label_set_is_refused_with_the_reannotate_command(ds, tmp_path):
    """A v1 label set (manifest.json beside the shards) is refused by every reader and by annotate."""
    ldir = layout.labels_dir(ds, "panda")
    m = json.loads((ldir / "_manifest.json").read_text())
    (ldir / "_manifest.json").unlink()
    (ldir / "manifest.json").write_text(json.dumps(dict(m, schema_version=1)))
    want = ("label schema v1; this grnfactory reads v2", "grnfactory annotate DIR --robot panda --fresh")
    for cmd in (
        ["stats", ds],
        ["export", ds, "--out", tmp_path / "o"],
        ["verify", ds, "--robot", "panda", "-q"],
        ["annotate", ds, "--robot", "panda", "-q", "--scenes-per-shard", "2"],
        ["merge", ds, ds, "--out", tmp_path / "m"],
    ):
        _one_line_error(_cli(*cmd), *want)
    # a current manifest around a v1 shard: the shard is refused the same way
    (ldir / "manifest.json").unlink()
    write_atomic_json(ldir / "_manifest.json", m)
    p = layout.label_shard_path(ds, "panda", "train", 0)
    t = pq.read_table(p)
    pq.write_table(t.replace_schema_metadata({**t.schema.metadata, SCHEMA_VERSION_KEY: b"1"}), p)
    reseal(ds)
    _stats_and_export_refuse(ds, tmp_path, f"{p} was written with grnfactory.labels schema v1", "--fresh")


def test_labels_manifest_of_another_version_is_refused(ds, tmp_path):
    mp = layout.labels_manifest_path(ds, "panda")
    mp.write_text(json.dumps(dict(json.loads(mp.read_text()), schema_version=1)))
    _stats_and_export_refuse(ds, tmp_path, "label schema v1; this grnfactory reads v2", "--fresh")


def test_older_scene_set_is_refused_with_the_regenerate_command(ds, tmp_path):
    (ds / "_manifest.json").rename(ds / "manifest.json")
    for cmd in (["stats", ds], ["validate", ds], ["annotate", ds, "--robot", "panda", "-q", "--scenes-per-shard", "2"]):
        code, out = _cli(*cmd)
        assert code == 1 and "dataset manifest v1; this grnfactory reads v2" in out and "grnfactory generate" in out


def test_truncated_labels_manifest_is_one_line(ds, tmp_path):
    mp = layout.labels_manifest_path(ds, "panda")
    mp.write_text(mp.read_text()[:100])
    _one_line_error(_cli("verify", ds, "--robot", "panda", "-q"), f"{mp}: labels manifest is not valid JSON")
    _stats_and_export_refuse(ds, tmp_path, "labels manifest is not valid JSON")


def test_annotate_fresh_replaces_an_older_label_set(ds):
    """`annotate` in place never mixes versions: it refuses (above), and --fresh starts over."""
    ldir = layout.labels_dir(ds, "panda")
    m = json.loads((ldir / "_manifest.json").read_text())
    (ldir / "_manifest.json").unlink()
    (ldir / "manifest.json").write_text(json.dumps(dict(m, schema_version=1)))
    args = ["annotate", ds, "--robot", "panda", "-q", "--workers", "0", "--limit", "1", "--scenes-per-shard", "2"]
    code, out = _cli(*args, "--fresh")
    assert code == 0, out
    assert sorted(p.name for p in ldir.iterdir()) == ["_manifest.json", "labels-train-00000.parquet"]
    lm = Dataset(ds).labels_manifest("panda")
    assert list(lm.shards) == ["train-00000"] and lm.shards["train-00000"].n_scenes == 1
    rows = list(Dataset(ds).iter_annotations("panda"))
    assert {a.scene_id for a in rows} == {"scene_0"} and all(a.planner == "bitrrt" for a in rows)
    assert _cli("stats", ds)[0] == 0
