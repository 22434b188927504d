"""grnfactory stats: exact values on a hand-made set, exact merging, table/JSON/PNG output."""

import json
import math
from fractions import Fraction

import numpy as np
import pytest
from click.testing import CliRunner
from toolkit_fixtures import index_dataset, make_dataset, make_scene

from grnfactory.cli import main
from grnfactory.dataset import layout
from grnfactory.dataset.labels_io import write_label_shard
from grnfactory.dataset.scenes_io import write_scene_shard
from grnfactory.labels import AnnotationStatus, GraspTypeLabels, ObjectAnnotation, failing_stage_of
from grnfactory.toolkit.io import iter_label_shards, iter_scene_shards
from grnfactory.toolkit.stats import TIME_EDGES, LabelStats, dataset_stats, object_infos, stats_of


def _ann(scene, oid, types, t=1.0):
    feas = any(x.feasible for x in types)
    return ObjectAnnotation(
        scene.scene_id,
        oid,
        scene.split,
        "panda",
        AnnotationStatus.OK,
        types,
        failing_stage_of(types),
        t,
        "bitrrt",
        1.0,
        np.zeros((2, 7)) if feas else None,
    )


def _hand_set(root):
    """One scene, objects 0..2: feasible (Top), infeasible (IK / blocked / MP / empty IC), error."""
    rng = np.random.default_rng(5)
    s = make_scene(rng, "train", 0, n_movable=3)
    G = GraspTypeLabels
    a0 = _ann(
        s,
        "object0",
        (
            G("Top", 4, {"feasible": 1, "not_planned": 1, "no_ik": 2}, 2),
            G("Front", 2, {"no_ik": 2}, 2),
            G("Rear", 5, {"eef_obstructed": 5}, 1, (("rack0_board0", 5), ("obstacle0", 2))),
            G("Right", 3, {"motion_planning": 2, "no_ik": 1}, 1),
            G("Left", 2, {"approach": 2}, 0),
        ),
        t=0.5,
    )
    a1 = _ann(
        s,
        "object1",
        (
            G("Top", 4, {"no_ik": 4}, 4),
            G("Front", 4, {"arm_collision": 1, "lift": 3}, 0, (("object0", 1),)),
            G("Rear", 2, {"self_collision": 2}, 0),
            G("Right", 1, {"motion_planning": 1}, 0),
            G("Left", 10, {"eef_obstructed": 10}, 10, (("base", 10),)),
        ),
        t=2.0,
    )
    a2 = ObjectAnnotation(s.scene_id, "object2", "train", "panda", AnnotationStatus.ERROR, error="boom")
    write_scene_shard(layout.scene_shard_path(root, "train", 0), [s])
    write_label_shard(layout.label_shard_path(root, "panda", "train", 0), [a0, a1, a2])
    index_dataset(root)
    return s


def test_hand_made_values(tmp_path):
    _hand_set(tmp_path)
    robot, st = dataset_stats(tmp_path)
    d = st.to_dict()
    assert robot == "panda" and (d["rows"], d["ok"], d["error"]) == (3, 2, 1)
    # object1: no feasible type; Front reached lift, the furthest stage
    assert d["action"] == {"feasible": 1, "infeasible": 1, "undecided": 0}
    assert d["failing_stage"] == {"lift": 1}
    assert d["types"]["Right"] == {
        "feasible": 0,
        "infeasible": 2,
        "undecided": 0,
        "ik_feasible": 2,
        "ik_infeasible": 0,
        "grasps_tried": 4,
    }
    # causes per the published derivation of the exported rows:
    #  Front: o0 all no_ik -> IK;  o1 [object0 1/4], F=0, stage lift -> Motion Planning
    #  Rear: o0 rack0_board0 5/5 -> Collision; o1 [robot 2] -> F=0, stage lift -> Motion Planning
    #  Right: o0 [no_ik 1/3], stage none (the action is feasible) -> Collision; o1 IC [] -> "None"
    #  Left: o0 IC [] -> "None" (published: empty IC stops before the F check); o1 no_ik 10/10 -> IK
    #  Top: o0 feasible -> not counted; o1 no_ik 4/4 -> IK
    assert d["causes"] == {
        "Top": {"IK": 1},
        "Front": {"IK": 1, "Motion Planning": 1},
        "Rear": {"Collision": 1, "Motion Planning": 1},
        "Right": {"Collision": 1, "None": 1},
        "Left": {"IK": 1, "None": 1},
    }
    # by grnfactory's own outcomes: Right o1 failed planning; Left o0 approach -> Motion Planning;
    # Rear o1 self-collision only -> Collision; Front o1 reached lift -> Motion Planning
    assert d["stage_causes"] == {
        "Top": {"IK": 1},
        "Front": {"IK": 1, "Motion Planning": 1},
        "Rear": {"Collision": 2},
        "Right": {"Motion Planning": 2},
        "Left": {"IK": 1, "Motion Planning": 1},
    }
    # GO ratios kept by the derivation: Rear 5/5 -> bin 19, 2/5 -> bin 7; Front 1/4 -> bin 4;
    # Left's base obstructor follows an all-no_ik entry, so the published derivation drops it
    go = d["go_ratio_hist"]
    assert [i for i, n in enumerate(go["Rear"]) for _ in range(n)] == [7, 19]
    assert [i for i, n in enumerate(go["Front"]) for _ in range(n)] == [4]
    assert sum(go["Left"]) == 0
    assert d["outcomes"]["Left"] == {"approach": 2, "eef_obstructed": 10}
    pt = d["planning_time"]
    assert pt["feasible"]["count"] == 1 and pt["feasible"]["sum_exact"] == "1/2"
    assert pt["infeasible"]["max_s"] == 2.0 and pt["undecided"]["count"] == 0


def test_merge_is_exact(tmp_path):
    make_dataset(tmp_path, seed=11, n_scenes={"train": 14, "val": 3, "test": 4}, shard_size=4)
    infos = {}
    for _, scenes in iter_scene_shards(tmp_path):
        infos.update(object_infos(scenes))
    anns = [a for _, shard in iter_label_shards(tmp_path, "panda") for a in shard]
    whole = stats_of(anns, infos)
    rng = np.random.default_rng(3)
    for _ in range(5):
        cut = sorted(rng.choice(len(anns), size=2, replace=False))
        parts = [anns[: cut[0]], anns[cut[0] : cut[1]], anns[cut[1] :]]
        merged = stats_of(parts[2], infos).merge(stats_of(parts[0], infos)).merge(stats_of(parts[1], infos))
        assert merged == whole
        assert json.dumps(merged.to_dict()) == json.dumps(whole.to_dict())
    assert whole.rows == len(anns) and whole.merge(LabelStats()) == whole
    # the planning-time sum is exact: equal to the rational sum of every value
    exact = sum((Fraction(a.planning_time_s) for a in anns if a.status is AnnotationStatus.OK), Fraction(0))
    assert sum(whole.time_sum.values(), Fraction(0)) == exact


def test_quantile_bin_holds_true_quantile(tmp_path):
    make_dataset(tmp_path, seed=2, n_scenes={"train": 20}, shard_size=5)
    _, st = dataset_stats(tmp_path)
    times = sorted(
        a.planning_time_s
        for _, sh in iter_label_shards(tmp_path, "panda")
        for a in sh
        if a.status is AnnotationStatus.OK
    )
    for q in (0.1, 0.5, 0.9):
        true = times[max(1, math.ceil(q * len(times))) - 1]
        got = st.time_quantile(q)
        k = int(np.searchsorted(TIME_EDGES, got, side="left"))
        assert true <= got and (k == 0 or TIME_EDGES[k - 1] < true)


def test_stats_of_merged_dataset_equals_merged_stats(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    make_dataset(a, seed=1, n_scenes={"train": 4, "test": 2})
    make_dataset(b, seed=2, n_scenes={"train": 3, "val": 2})
    res = CliRunner().invoke(main, ["merge", str(a), str(b), "--out", str(tmp_path / "m")])
    assert res.exit_code == 0, res.output
    assert dataset_stats(tmp_path / "m")[1] == dataset_stats(a)[1].merge(dataset_stats(b)[1])


def test_cli_table_json_plots(tmp_path):
    _hand_set(tmp_path / "d")
    r = CliRunner().invoke(main, ["stats", str(tmp_path / "d"), "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert d["robot"] == "panda" and d["action"]["infeasible"] == 1
    r = CliRunner().invoke(main, ["stats", str(tmp_path / "d"), "--split", "train", "--plots", str(tmp_path / "png")])
    assert r.exit_code == 0, r.output
    assert "\n  action                  1 ( 50.0%)        1 ( 50.0%)        0 (  0.0%)        2\n" in r.output
    pngs = sorted(p.name for p in (tmp_path / "png").iterdir())
    assert pngs == [
        "breakdown.png",
        "causes.png",
        "feasibility.png",
        "go_ratios.png",
        "pick_maps.png",
        "planning_time.png",
    ]
    assert all((tmp_path / "png" / n).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for n in pngs)


def test_cli_errors(tmp_path):
    _hand_set(tmp_path / "d")
    r = CliRunner().invoke(main, ["stats", str(tmp_path / "d"), "--robot", "pr2_left"])
    assert r.exit_code == 1
    assert r.output.endswith(f"Error: {tmp_path / 'd'}: no labels for robot 'pr2_left' (labelled: panda)\n")
    (tmp_path / "e").mkdir()
    r = CliRunner().invoke(main, ["stats", str(tmp_path / "e")])
    assert r.output.endswith(
        f"Error: {tmp_path / 'e' / '_manifest.json'}: no scene manifest (generation unfinished, or not a grnfactory dataset)\n"
    )
    r = CliRunner().invoke(main, ["stats", str(tmp_path / "d"), "--split", "val"])
    assert r.exit_code == 1 and r.output.endswith(f"Error: {tmp_path / 'd'}: no scene shards for split 'val'\n")


def test_workers_give_identical_stats(tmp_path):
    make_dataset(tmp_path, seed=4, n_scenes={"train": 9, "test": 4}, shard_size=2)
    one = CliRunner().invoke(main, ["stats", str(tmp_path), "--json", "-j", "0"])
    two = CliRunner().invoke(main, ["stats", str(tmp_path), "--json", "-j", "2"])
    assert one.exit_code == two.exit_code == 0
    assert one.stdout == two.stdout and json.loads(one.stdout)["rows"] == 26


def test_json_round_trip_merges(tmp_path):
    from grnfactory.toolkit.stats import stats_from_dict

    a, b = tmp_path / "a", tmp_path / "b"
    make_dataset(a, seed=1, n_scenes={"train": 4, "test": 2})
    make_dataset(b, seed=2, n_scenes={"train": 3})
    sa, sb = dataset_stats(a)[1], dataset_stats(b)[1]
    back = stats_from_dict(json.loads(json.dumps(sa.to_dict())))
    assert back == sa and back.merge(stats_from_dict(sb.to_dict())) == sa.merge(sb)
    d = sa.to_dict()
    d["go_ratio_hist"]["bins"] = 10
    with pytest.raises(Exception, match="binned differently"):
        stats_from_dict(d)
