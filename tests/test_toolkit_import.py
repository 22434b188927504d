"""grnfactory import: the published layout back into shards; round trip; malformed input."""

import json
import math

import numpy as np
import pytest
from click.testing import CliRunner
from test_toolkit_merge_split import labels_schema_problems
from toolkit_fixtures import make_dataset

from grnfactory.cli import main
from grnfactory.labels import IMPORTED_PLANNER, Outcome
from grnfactory.toolkit.grn_export import export_grn
from grnfactory.toolkit.grn_import import import_grn
from grnfactory.toolkit.io import iter_label_shards, iter_scene_shards
from grnfactory.toolkit.stats import dataset_stats


def _files(d):
    return {str(p.relative_to(d)): p.read_bytes() for p in sorted(d.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def grn_dir(tmp_path_factory):
    root = tmp_path_factory.mktemp("ds")
    make_dataset(root, seed=21, n_scenes={"train": 9, "val": 3, "test": 4}, shard_size=4)
    out = tmp_path_factory.mktemp("grn") / "g"
    export_grn(root, out, undecided="infeasible")
    return root, out


def test_round_trip_is_byte_identical(grn_dir, tmp_path):
    _, g = grn_dir
    r = CliRunner().invoke(
        main, ["import", str(g), "--out", str(tmp_path / "imp"), "--robot", "panda", "--shard-size", "2"]
    )
    assert r.exit_code == 0, r.output
    assert r.stdout.startswith(f"imported {g} into {tmp_path / 'imp'}: train: ")
    r = CliRunner().invoke(main, ["export", str(tmp_path / "imp"), "--out", str(tmp_path / "g2")])
    assert r.exit_code == 0, r.output
    assert r.stdout.endswith("Dropped scenes: none\n")
    assert _files(g) == _files(tmp_path / "g2")


def test_imported_records(grn_dir, tmp_path):
    root, g = grn_dir
    import_grn(g, tmp_path / "imp", "panda")
    orig = {(a.split, a.scene_id, a.object_id): a for _, sh in iter_label_shards(root, "panda") for a in sh}
    back = [a for _, sh in iter_label_shards(tmp_path / "imp", "panda") for a in sh]
    assert back and all(a.planner == IMPORTED_PLANNER and a.trajectory is None for a in back)
    n_unknown = 0
    for a in back:
        o = orig[(a.split, a.scene_id, a.object_id)]
        assert a.action_feasible == o.action_feasible and a.feasible_vector().tolist() == o.feasible_vector().tolist()
        for t, ot in zip(a.types, o.types):
            assert (t.grasps_tried, t.no_ik_count, t.obstructors) == (ot.grasps_tried, ot.no_ik_count, ot.obstructors)
            assert t.ik_feasible == ot.ik_feasible and t.self_collision_count == ot.self_collision_count
            assert sum(t.outcomes.values()) == t.grasps_tried
            n_unknown += t.count(Outcome.UNKNOWN)
    assert n_unknown > 0
    scenes = {(s.split, s.scene_id): s for _, sh in iter_scene_shards(root) for s in sh}
    for _, sh in iter_scene_shards(tmp_path / "imp"):
        for s in sh:
            o = scenes[(s.split, s.scene_id)]
            assert [x.id for x in s.objects] == [x.id for x in o.objects]
            assert [x.abs_pose for x in s.objects] == [x.abs_pose for x in o.objects]
            assert [x.placement for x in s.movable] == [x.placement for x in o.movable]
            assert [x.kind for x in s.objects] == [x.kind for x in o.objects] and s.seed == -1
    assert labels_schema_problems(tmp_path / "imp") == []  # "unknown" outcomes, params all None
    man = json.loads((tmp_path / "imp" / "labels" / "panda" / "_manifest.json").read_text())
    assert man["params"]["planner"] == "imported" and man["params"]["plan_budget_s"] is None and man["complete"]
    _, st = dataset_stats(tmp_path / "imp")  # the toolkit runs on imported data
    assert st.ok == len(back) and st.error == 0


def test_transformed_round_trip(tmp_path):
    root = tmp_path / "d"
    make_dataset(root, seed=8, n_scenes={"test": 3}, error_rate=0.0)
    T = np.eye(4)
    T[:2, :2] = [[math.cos(0.7), -math.sin(0.7)], [math.sin(0.7), math.cos(0.7)]]
    T[:3, 3] = [0.1, 0.2, -0.3]
    export_grn(root, tmp_path / "g", undecided="infeasible", transform=T)
    import_grn(tmp_path / "g", tmp_path / "imp", "panda", transform=T)
    a = [s for _, sh in iter_scene_shards(root) for s in sh]
    b = [s for _, sh in iter_scene_shards(tmp_path / "imp") for s in sh]
    for s, t in zip(a, b, strict=True):
        for o, p in zip(s.objects, t.objects, strict=True):
            assert p.abs_pose.as_tuple() == pytest.approx(o.abs_pose.as_tuple(), abs=1e-12)
            assert p.pose.as_tuple() == pytest.approx(o.pose.as_tuple(), abs=1e-12)


# --- malformed input: one line naming the file and the field -----------------------------------
def _mutate_table(g, fn):
    p = g / "train_set" / "data" / "data_annotated.json"
    d = json.loads(p.read_text())
    fn(d)
    p.write_text(json.dumps(d))
    return p


@pytest.fixture()
def grn_copy(grn_dir, tmp_path):
    import shutil

    dst = tmp_path / "g"
    shutil.copytree(grn_dir[1], dst)
    return dst


def _import_error(g, tmp_path):
    r = CliRunner().invoke(main, ["import", str(g), "--out", str(tmp_path / "o"), "--robot", "panda"])
    assert r.exit_code == 1
    err = r.output[r.output.rindex("Error: ") :]  # after any progress bar
    assert err.count("\n") == 1 and err.endswith("\n")
    return err


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda d: d.pop("Rear_IC"), "column 'Rear_IC' is missing"),
        (
            lambda d: d["abs_y"].__setitem__("1", None),
            "row 1: column 'abs_y' must be a number in [-10000, 10000], got null",
        ),
        (
            lambda d: d["Nb_Top_grasps"].__setitem__("0", "5"),
            "row 0: column 'Nb_Top_grasps' must be an integer in [1, 1000000], got \"5\"",
        ),
        (lambda d: d["Left_F"].__setitem__("2", 2), "row 2: column 'Left_F' must be 0 or 1, got 2"),
        (
            lambda d: d["Front_IC"].__setitem__("0", [["no_ik"]]),
            "row 0: column 'Front_IC' must be a list of [cause, count] with 0 < count <= Nb_Front_grasps, got [[\"no_ik\"]]",
        ),
        (
            lambda d: d["scene_id"].__setitem__("0", "room_1"),
            "row 0: column 'scene_id' must be of the form scene_<int>, got \"room_1\"",
        ),
        (lambda d: d["feasibility"].__setitem__("0", 1 - d["feasibility"]["0"]), "row 0: column 'feasibility' is"),
        (
            lambda d: (
                d["object_id"].__setitem__("1", d["object_id"]["0"])
                or d["scene_id"].__setitem__("1", d["scene_id"]["0"])
            ),
            "row 1: a second row for ",
        ),
        (lambda d: d["scene_id"].pop("5"), "column 'object_id' and column 'scene_id' disagree on row 5"),
        (
            lambda d: (
                d["Top_F"].__setitem__("0", 1)
                or d["feasibility"].__setitem__("0", 1)
                or d["Top_IC"].__setitem__("0", [["no_ik", d["Nb_Top_grasps"]["0"]]])
            ),
            "row 0: Top: 1 candidates passed IK but no_ik_count is",
        ),
    ],
)
def test_malformed_table(grn_copy, tmp_path, mutate, message):
    p = _mutate_table(grn_copy, mutate)
    assert _import_error(grn_copy, tmp_path).startswith(f"Error: {p}: {message}")


def test_malformed_records_layout(grn_copy, tmp_path):
    p = grn_copy / "train_set" / "data" / "data_annotated.json"
    cols = json.loads(p.read_text())
    rows = [{c: cols[c][k] for c in cols} for k in cols["scene_id"]]
    rows[3]["planning_time"] = "fast"
    p.write_text(json.dumps(rows))
    assert (
        _import_error(grn_copy, tmp_path)
        == f"Error: {p}: row 3: column 'planning_time' must be a number of seconds in [0, 1e+09], got \"fast\"\n"
    )
    del rows[1]["frame_id"]
    p.write_text(json.dumps(rows))
    assert _import_error(grn_copy, tmp_path) == f"Error: {p}: column 'frame_id' is missing (row 1)\n"


def test_malformed_scene_files(grn_copy, tmp_path):
    p = sorted((grn_copy / "val_set" / "scenes").glob("*.json"))[0]
    d = json.loads(p.read_text())
    del d["objects"]["object0"]["abs_pose"]
    p.write_text(json.dumps(d))
    assert _import_error(grn_copy, tmp_path) == f"Error: {p}: object 'object0': field 'abs_pose' is missing\n"
    d["objects"]["object0"]["abs_pose"] = [0, 0, "x", 0, 0, 0]
    p.write_text(json.dumps(d))
    assert _import_error(grn_copy, tmp_path) == (
        f"Error: {p}: object 'object0': field 'abs_pose' must be a list of 6 numbers in [-10000, 10000], got [0, 0, \"x\", 0, 0, 0]\n"
    )
    p.write_text("{not json")
    assert _import_error(grn_copy, tmp_path).startswith(f"Error: {p}: not valid JSON (")


def test_movable_object_without_a_row(grn_copy, tmp_path):
    t = _mutate_table(grn_copy, lambda d: [d[c].pop("0") for c in d])
    out = _import_error(grn_copy, tmp_path)
    assert out.startswith(f"Error: {t}: no row for scene_") and "every movable object needs one" in out


def test_row_without_scene_file(grn_copy, tmp_path):
    p = sorted((grn_copy / "test_set" / "scenes").glob("*.json"))[0]
    p.unlink()
    t = grn_copy / "test_set" / "data" / "data_annotated.json"
    out = _import_error(grn_copy, tmp_path)
    assert out.startswith(f"Error: {t}: row ") and out.endswith(
        f": scene file {p.stem}.json is missing in {p.parent}\n"
    )
