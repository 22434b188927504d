"""grnfactory export --format grn: the published layout, checked by an independent derivation."""

import importlib.util
import json
import math

import numpy as np
import pytest
from click.testing import CliRunner
from toolkit_fixtures import make_dataset

from grnfactory.cli import main
from grnfactory.labels import GRASP_TYPES, AnnotationStatus
from grnfactory.toolkit.grn_export import export_grn, planning_frame_transform
from grnfactory.toolkit.io import iter_label_shards, iter_scene_shards

COLUMNS = [
    "scene_id",
    "object_id",
    "generation_type",
    "frame_id",
    "abs_x",
    "abs_y",
    "abs_z",
    "abs_yaw",
    "feasibility",
    "failing_stage",
    "Top_F",
    "Front_F",
    "Rear_F",
    "Right_F",
    "Left_F",
    "Top_IC",
    "Front_IC",
    "Rear_IC",
    "Right_IC",
    "Left_IC",
    "Nb_Top_grasps",
    "Nb_Front_grasps",
    "Nb_Rear_grasps",
    "Nb_Right_grasps",
    "Nb_Left_grasps",
    "planning_time",
]


def published_derivation(ic, nb, f, stage):
    """formats.md §2.1, written from the text (not from grnfactory): (IK, {obstructor: ratio}, cause)."""
    if len(ic) == 0:
        return 1, {}, "None"
    ik, cause, go = 1, 0, {}
    for name, count in ic:
        if name == "no_ik" and count == nb:
            ik, cause = 0, "IK"
            break
        if name == "no_ik" or name == "robot" or "link" in name:
            continue
        go[name] = count / nb
        if count / nb == 1 and cause != "IK":
            cause = "Collision"
    if f == 0 and cause not in ("IK", "Collision"):
        cause = "Motion Planning" if stage in ("motion_planning", "approach", "lift") else "Collision"
    return ik, go, cause


def load_rows(path):
    data = json.loads(path.read_text())
    assert list(data) == COLUMNS
    keys = list(data["scene_id"])
    assert keys == [str(i) for i in range(len(keys))]
    rows = []
    for k in keys:
        row = {c: data[c][k] for c in COLUMNS}
        assert all(v is not None for v in row.values())
        rows.append(row)
    return rows


def _labels(root):
    return {(a.split, a.scene_id, a.object_id): a for _, sh in iter_label_shards(root, "panda") for a in sh}


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    root = tmp_path_factory.mktemp("ds")
    make_dataset(root, seed=7, n_scenes={"train": 16, "val": 4, "test": 6}, shard_size=4, error_rate=0.08)
    out = tmp_path_factory.mktemp("grn") / "out"
    res = CliRunner().invoke(main, ["export", str(root), "--format", "grn", "--out", str(out)])
    assert res.exit_code == 0, res.output
    return root, out, res.stdout


def test_rows_match_labels_under_published_derivation(exported):
    root, out, _ = exported
    labels = _labels(root)
    n_checked = 0
    for split in ("train", "val", "test"):
        for r in load_rows(out / f"{split}_set" / "data" / "data_annotated.json"):
            a = labels[(split, r["scene_id"], r["object_id"])]
            assert a.status is AnnotationStatus.OK
            assert r["feasibility"] == int(a.action_feasible)
            assert r["planning_time"] == a.planning_time_s
            assert (r["failing_stage"] == "none") == bool(a.action_feasible)
            assert isinstance(r["failing_stage"], str) and r["failing_stage"]
            for g in GRASP_TYPES:
                t = a.type_labels(g)
                assert r[f"Nb_{g}_grasps"] == t.grasps_tried and r[f"{g}_F"] == int(t.feasible)
                ik, go, cause = published_derivation(r[f"{g}_IC"], r[f"Nb_{g}_grasps"], r[f"{g}_F"], r["failing_stage"])
                assert ik == int(t.ik_feasible)
                if t.ik_feasible:
                    assert go == {oid: n / t.grasps_tried for oid, n in t.obstructors}
                else:  # the published derivation stops at the all-no_ik entry
                    assert go == {} and cause == "IK"
                if t.feasible:
                    assert cause in ("None", 0)
                n_checked += 1
    assert n_checked > 50


def test_every_movable_object_has_a_row_and_scene_layout(exported):
    root, out, _ = exported
    scenes = {(s.split, s.scene_id): s for _, sh in iter_scene_shards(root) for s in sh}
    for split in ("train", "val", "test"):
        rows = load_rows(out / f"{split}_set" / "data" / "data_annotated.json")
        by_scene = {}
        for r in rows:
            by_scene.setdefault(r["scene_id"], []).append(r["object_id"])
        files = sorted((out / f"{split}_set" / "scenes").glob("*.json"))
        assert sorted(p.stem for p in files) == sorted(by_scene)
        for p in files:
            objs = json.loads(p.read_text())["objects"]
            ids = list(objs)
            assert ids[0] == "base" and objs["base"]["frame_id"] == "world"
            movable = [i for i in ids if not objs[i]["fixed"]]
            assert movable == [f"object{k}" for k in range(len(movable))] == ids[len(ids) - len(movable) :]
            assert by_scene[p.stem] == movable
            s = scenes[(split, p.stem)]
            for o in s.objects:
                j = objs[o.id]
                assert j["abs_pose"] == [o.abs_pose.x, o.abs_pose.y, o.abs_pose.z, 0.0, 0.0, o.abs_pose.yaw]
                assert set(j) == {"frame_id", "pose", "abs_pose", "dimensions", "fixed", "support"}
            for r in rows:
                if r["scene_id"] == p.stem:
                    o = s.get(r["object_id"])
                    assert (r["abs_x"], r["abs_y"], r["abs_z"], r["abs_yaw"]) == o.abs_pose.as_tuple()
                    assert r["frame_id"] == o.frame_id and r["generation_type"] == o.placement.value


def test_dropped_scenes_are_counted(exported):
    root, out, output = exported
    labels = _labels(root)
    expect = {"error": 0, "undecided": 0}
    exported_n = 0
    for _, sh in iter_scene_shards(root):
        for s in sh:
            anns = [labels[(s.split, s.scene_id, o.id)] for o in s.movable]
            if any(a.status is AnnotationStatus.ERROR for a in anns):
                expect["error"] += 1
            elif any(a.action_undecided or any(t.undecided for t in a.types) for a in anns):
                expect["undecided"] += 1
            else:
                exported_n += 1
    assert expect["error"] > 0 and expect["undecided"] > 0  # the fixture exercises both
    assert output.endswith(f"Dropped scenes: {expect['error']} error, {expect['undecided']} undecided\n")
    assert exported_n == sum(len(list((out / f"{s}_set" / "scenes").glob("*.json"))) for s in ("train", "val", "test"))


def test_undecided_as_infeasible(exported, tmp_path):
    root, _, _ = exported
    rep = export_grn(root, tmp_path / "o", undecided="infeasible")
    assert rep.total("dropped_undecided") == 0 and rep.total("dropped_error") > 0
    labels = _labels(root)
    n_und = 0
    for split in ("train", "val", "test"):
        for r in load_rows(tmp_path / "o" / f"{split}_set" / "data" / "data_annotated.json"):
            a = labels[(split, r["scene_id"], r["object_id"])]
            for t in a.types:
                if t.undecided:
                    n_und += 1
                    assert r[f"{t.grasp_type}_F"] == 0
            if a.action_undecided:
                assert r["feasibility"] == 0 and r["failing_stage"] != "undecided"
                assert r["failing_stage"] == ("motion_planning" if a.failing_stage == "undecided" else a.failing_stage)
    assert n_und > 0


def test_planning_frame_transform_rotates_and_shifts(tmp_path):
    root = tmp_path / "d"
    make_dataset(root, seed=3, n_scenes={"test": 3}, error_rate=0.0)
    yaw, t = 0.4, np.array([0.05, -0.1, 0.3])
    T = np.eye(4)
    T[:2, :2] = [[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]]
    T[:3, 3] = t
    export_grn(root, tmp_path / "o", undecided="infeasible", transform=T)
    for _, sh in iter_scene_shards(root):
        for s in sh:
            objs = json.loads((tmp_path / "o" / "test_set" / "scenes" / f"{s.scene_id}.json").read_text())["objects"]
            for o in s.objects:
                p = T @ np.array([o.abs_pose.x, o.abs_pose.y, o.abs_pose.z, 1.0])
                j = objs[o.id]
                assert j["abs_pose"][:3] == pytest.approx(p[:3].tolist(), abs=1e-12)
                assert j["abs_pose"][5] == pytest.approx(o.abs_pose.yaw + yaw, abs=1e-12)
                if o.id != "base":  # the published composition from the parent's abs_pose still holds
                    par = objs[j["frame_id"]]["abs_pose"]
                    c, sn = math.cos(par[5]), math.sin(par[5])
                    x = par[0] + c * j["pose"][0] - sn * j["pose"][1]
                    y = par[1] + sn * j["pose"][0] + c * j["pose"][1]
                    assert [x, y] == pytest.approx(j["abs_pose"][:2], abs=1e-12)
    rows = load_rows(tmp_path / "o" / "test_set" / "data" / "data_annotated.json")
    for r in rows:
        j = json.loads((tmp_path / "o" / "test_set" / "scenes" / f"{r['scene_id']}.json").read_text())["objects"][
            r["object_id"]
        ]
        assert [r["abs_x"], r["abs_y"], r["abs_z"], r["abs_yaw"]] == [j["abs_pose"][i] for i in (0, 1, 2, 5)]


def test_robot_frame_hook(tmp_path):
    assert np.array_equal(planning_frame_transform("panda"), np.eye(4))
    root = tmp_path / "d"
    make_dataset(root, seed=4, n_scenes={"test": 2}, robot="pr2_right", error_rate=0.0)
    res = CliRunner().invoke(main, ["export", str(root), "--out", str(tmp_path / "o"), "--undecided", "infeasible"])
    if importlib.util.find_spec("grnfactory.robots") is None:
        assert res.exit_code == 1
        assert res.output.endswith(
            "Error: cannot export for robot 'pr2_right': its planning frame needs "
            "grnfactory.robots, which is not installed in this checkout\n"
        )
    else:
        from grnfactory.robots import get_robot

        T = get_robot("pr2_right").scene_to_planning_frame
        assert np.array_equal(planning_frame_transform("pr2_right"), T) and not np.array_equal(T, np.eye(4))
        assert res.exit_code == 0, res.output
        for _, sh in iter_scene_shards(root):
            for s in sh:
                objs = json.loads((tmp_path / "o" / "test_set" / "scenes" / f"{s.scene_id}.json").read_text())[
                    "objects"
                ]
                for o in s.objects:
                    p = T @ np.array([o.abs_pose.x, o.abs_pose.y, o.abs_pose.z, 1.0])
                    assert objs[o.id]["abs_pose"][:3] == pytest.approx(p[:3].tolist(), abs=1e-12)


def test_refuses_non_empty_out(exported):
    root, out, _ = exported
    res = CliRunner().invoke(main, ["export", str(root), "--out", str(out)])
    assert res.exit_code == 1 and res.output == f"Error: {out}: output directory is not empty\n"
