"""Malformed Parquet shards: one line naming the file and the column, exit code 1."""

import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner
from toolkit_fixtures import make_dataset, reseal

from grnfactory.cli import main
from grnfactory.dataset import layout


def _rewrite(path, fn):
    """Replace the shard at ``path`` with ``fn`` of it, the manifests resealed around it (so the
    checksum passes and the column check is what must catch it)."""
    t = pq.read_table(path)
    meta = t.schema.metadata
    t = fn(t)
    pq.write_table(t.replace_schema_metadata(meta), path)
    reseal(next(d for d in path.parents if (d / layout.SCENES_DIR).is_dir()))


def _set(t, name, arr):
    return t.set_column(t.schema.get_field_index(name), pa.field(name, arr.type), arr)


def _null_first(t, name):
    col = t.column(name).combine_chunks()
    mask = pa.array([i == 0 for i in range(len(col))])
    return _set(t, name, pc.if_else(mask, pa.scalar(None, col.type), col))


@pytest.fixture()
def ds(tmp_path):
    make_dataset(tmp_path / "d", seed=13, n_scenes={"train": 4}, shard_size=2, error_rate=0.0)
    return tmp_path / "d"


LABEL_CASES = [
    (lambda t: t.drop_columns(["Left_no_ik_count"]), "column 'Left_no_ik_count' is missing"),
    (lambda t: _null_first(t, "planning_time_s"), "column 'planning_time_s' has 1 null value(s) (first at row 0)"),
    (
        lambda t: _set(t, "Top_grasps_tried", pc.cast(t.column("Top_grasps_tried"), pa.string())),
        "column 'Top_grasps_tried' has type string, expected int32",
    ),
    (
        lambda t: _set(t, "action_feasible", pc.cast(t.column("action_feasible"), pa.int64())),
        "column 'action_feasible' has type int64, expected bool",
    ),
]


@pytest.mark.parametrize("mutate, message", LABEL_CASES)
def test_malformed_label_shard(ds, mutate, message):
    p = layout.label_shard_path(ds, "panda", "train", 1)
    _rewrite(p, mutate)
    for cmd in (["stats", str(ds)], ["export", str(ds), "--out", str(ds.parent / "o")]):
        r = CliRunner().invoke(main, cmd)
        assert r.exit_code == 1
        assert r.output.splitlines()[-1] == f"Error: {p}: {message}"
    assert not (ds.parent / "o").exists()


def test_null_inside_obstructors(ds):
    p = layout.label_shard_path(ds, "panda", "train", 0)

    def blank_ids(t):
        for g in ("Top", "Front", "Rear", "Right", "Left"):
            col = t.column(f"{g}_obstructors").combine_chunks()
            if len(col.flatten()):
                st = col.flatten()
                ids = pa.array([None] * len(st), pa.string())
                new_st = pa.StructArray.from_arrays([ids, st.field("count")], fields=list(st.type))
                lst = pa.ListArray.from_arrays(col.offsets, new_st, type=col.type)
                return _set(t, f"{g}_obstructors", lst), g
        raise AssertionError("fixture has no obstructors")

    box = {}

    def mutate(t):
        t, box["g"] = blank_ids(t)
        return t

    _rewrite(p, mutate)
    r = CliRunner().invoke(main, ["stats", str(ds)])
    assert r.exit_code == 1
    assert r.output.splitlines()[-1].startswith(f"Error: {p}: column '{box['g']}_obstructors' has ")
    assert r.output.splitlines()[-1].endswith(" null value(s) inside its items")


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda t: t.drop_columns(["objects"]), "column 'objects' is missing"),
        (
            lambda t: _set(t, "index", pc.cast(t.column("index"), pa.string())),
            "column 'index' has type string, expected int64",
        ),
        (lambda t: _null_first(t, "recipe"), "column 'recipe' has 1 null value(s) (first at row 0)"),
    ],
)
def test_malformed_scene_shard(ds, mutate, message):
    p = layout.scene_shard_path(ds, "train", 1)
    _rewrite(p, mutate)
    r = CliRunner().invoke(main, ["stats", str(ds)])
    assert r.exit_code == 1 and r.output.splitlines()[-1] == f"Error: {p}: {message}"


def test_truncated_shard(ds):
    p = layout.label_shard_path(ds, "panda", "train", 0)
    p.write_bytes(p.read_bytes()[:50])
    r = CliRunner().invoke(main, ["stats", str(ds)])
    assert r.exit_code == 1
    assert (
        r.output.splitlines()[-1]
        == f"Error: {p}: label shard does not match its manifest checksum (modified, replaced or corrupt)"
    )
    reseal(ds)  # consistent metadata around a truncated file: the Parquet read itself must say so
    r = CliRunner().invoke(main, ["stats", str(ds)])
    assert r.exit_code == 1 and r.output.splitlines()[-1].startswith(f"Error: {p}: corrupt or truncated shard (")
