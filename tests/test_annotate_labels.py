"""The pick pipeline on hand-built Panda scenes, one per label case, with independent checks."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("grnfactory.robots", reason="needs the robots package (helper geo, issue 3)")

import _annot_scenes as S  # noqa: E402

from grnfactory.annotate import ObjectAnnotator, default_params, task_rng  # noqa: E402
from grnfactory.annotate.motion import pose_error  # noqa: E402
from grnfactory.labels import GRASP_TYPES, Outcome  # noqa: E402
from grnfactory.planning import densify  # noqa: E402


@pytest.fixture(scope="module")
def panda():
    from grnfactory.robots import get_robot

    return get_robot("panda")


def annotate(robot, scene, params=None):
    params = params or default_params(robot.name)
    a = ObjectAnnotator(robot, scene, params).annotate("object0", task_rng(robot.name, scene.split, scene.scene_id, "object0"))
    a.validate()
    return a


def test_free_object_is_feasible_with_a_valid_trajectory(panda):
    from grnfactory.robots.collision import CollisionWorld
    from grnfactory.robots.grasps import sample_grasps

    scene = S.free_object()
    a = annotate(panda, scene)
    assert a.action_feasible and a.failing_stage == "none"
    assert a.type_labels("Top").feasible  # nothing above it
    for t in a.types:  # a type stops planning at its first feasible grasp
        assert t.count(Outcome.FEASIBLE) <= 1
        assert sum(t.outcomes.values()) == t.grasps_tried
    # independent checks of the stored trajectory: home start, joint limits, the grasp pose by FK,
    # collision-free when re-checked at 5 mm-rad steps (fingers may touch the target only near it)
    traj = a.trajectory
    np.testing.assert_allclose(traj[0], panda.home)
    assert np.all(traj >= panda.lower - 1e-9) and np.all(traj <= panda.upper + 1e-9)
    grasp = sample_grasps(scene.get("object0"), panda)[a.trajectory_grasp_type].poses[a.trajectory_grasp_index]
    err = pose_error(grasp[None], panda.tcp_pose(traj))
    at = np.flatnonzero((np.linalg.norm(err[:, :3], axis=1) <= 1e-3) & (np.linalg.norm(err[:, 3:], axis=1) <= np.radians(0.5)))
    assert len(at) >= 1
    world = CollisionWorld(panda, scene)
    transit = densify(traj[: max(1, at[0] - 1)], 0.005)
    tcp = panda.tcp_pose(transit)[:, :3, 3]
    far = np.linalg.norm(tcp - grasp[:3, 3], axis=1) > 0.12  # beyond the standoff: no contact allowed at all
    assert not world.check(transit[far]).in_collision.any()
    assert not world.check(densify(traj, 0.005), allow_touch="object0").objects[:, 1].any()  # never the counter


def test_boxed_in_object_is_obstructed_by_its_neighbours(panda):
    a = annotate(panda, S.boxed_in())
    assert not a.action_feasible and a.failing_stage == "collision"
    for g, side in S.BOXED_SIDE.items():
        t = a.type_labels(g)
        assert t.count(Outcome.EEF_OBSTRUCTED) == t.grasps_tried  # every candidate stops at stage 1
        obst = dict(t.obstructors)
        assert obst.get(side) == t.grasps_tried  # the box covering the entered face blocks them all
        assert S.BOXED_SIDE[S.OPPOSITE[g]] not in obst  # the far side is never reached
        assert t.obstruction_ratio(side) == 1.0
    top = a.type_labels("Top")
    assert top.count(Outcome.EEF_OBSTRUCTED) == top.grasps_tried
    assert set(dict(top.obstructors)) <= set(S.BOXED_SIDE.values())


def test_out_of_reach_object_has_no_ik_for_every_type(panda):
    a = annotate(panda, S.out_of_reach())
    assert not a.action_feasible
    for t in a.types:
        assert t.no_ik_count == t.grasps_tried and not t.ik_feasible
        assert t.count(Outcome.NO_IK) + t.count(Outcome.EEF_OBSTRUCTED) == t.grasps_tried
    assert a.ik_vector().tolist() == [0] * 5
    # independent: the hand would have to be farther from the shoulder than the arm is long
    shoulder = np.array([0.0, 0.0, 0.333])
    assert np.linalg.norm(np.array([1.1, 0.0, 0.36]) - shoulder) > 0.855 + 0.107 + 0.105 - 0.03


def test_object_under_a_shelf_has_top_obstructed_by_the_shelf(panda):
    a = annotate(panda, S.under_shelf())
    top = a.type_labels("Top")
    assert top.count(Outcome.EEF_OBSTRUCTED) == top.grasps_tried
    assert dict(top.obstructors).get("obstacle0") == top.grasps_tried
    assert not top.feasible and top.ik_feasible  # reachable, but the shelf is in the way


def test_labels_do_not_depend_on_annotator_reuse(panda):
    # One annotator per scene is shared by its objects in a worker; a fresh one gives the same labels.
    scene = S.free_object()
    shared = ObjectAnnotator(panda, scene, default_params("panda"))
    shared.annotate("object0", task_rng("panda", "test", scene.scene_id, "object0"))
    again = shared.annotate("object0", task_rng("panda", "test", scene.scene_id, "object0"))
    fresh = annotate(panda, scene)
    for g in GRASP_TYPES:
        assert again.type_labels(g) == fresh.type_labels(g)
    np.testing.assert_array_equal(again.trajectory, fresh.trajectory)


@pytest.mark.parametrize("name", ["panda", "pr2_right", "pr2_left"])
def test_analytic_jacobian_matches_finite_differences(name):
    from grnfactory.annotate.motion import analytic_jacobian, jacobian
    from grnfactory.robots import get_robot

    robot = get_robot(name)
    q = robot.sample_configurations(5, np.random.default_rng(3))
    pa, ja = analytic_jacobian(robot)(q)
    pn, jn = jacobian(robot.tcp_pose, q)
    np.testing.assert_allclose(pa, pn, atol=1e-12)
    np.testing.assert_allclose(ja, jn, atol=2e-5)


def test_ompl_backend_labels_the_free_object_feasible(panda):
    from dataclasses import replace

    a = annotate(panda, S.free_object(), replace(default_params("panda"), planner="rrtconnect-ompl"))
    assert a.action_feasible and a.planner == "rrtconnect-ompl"
    np.testing.assert_allclose(a.trajectory[0], panda.home)


def test_planner_timeouts_are_undecided_never_infeasible(panda, tmp_path):
    # A wall between the robot and the object: no straight joint path from home, and a planner
    # allowed a single iteration runs out of budget on every query.
    from dataclasses import replace

    from grnfactory.dataset.labels_io import read_label_shard, write_label_shard

    params = replace(default_params("panda"), plan_max_iterations=1)
    a = annotate(panda, S.walled_object(), params)
    assert not a.action_feasible and a.action_undecided and a.failing_stage == "undecided"
    timed_out = [t for t in a.types if t.count(Outcome.PLANNER_TIMEOUT)]
    assert timed_out and all(t.undecided and not t.feasible for t in timed_out)
    assert all(t.count(Outcome.PLANNER_TIMEOUT) <= params.max_timeouts_per_type for t in a.types)
    assert all(t.count(Outcome.MOTION_PLANNING) == 0 for t in a.types)  # a timeout is no proof
    capped = [t for t in timed_out if t.count(Outcome.NOT_PLANNED)]
    assert all(t.count(Outcome.PLANNER_TIMEOUT) == params.max_timeouts_per_type for t in capped)
    write_label_shard(tmp_path / "l.parquet", [a])
    back = read_label_shard(tmp_path / "l.parquet")[0]
    assert back.action_undecided and back.types == a.types
