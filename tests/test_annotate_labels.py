"""The pick pipeline on hand-built Panda scenes, one per label case, with independent checks."""

from __future__ import annotations

import _annot_scenes as S
import numpy as np
import pytest

from grnfactory.annotate import ObjectAnnotator, default_params, task_rng
from grnfactory.annotate.motion import pose_error
from grnfactory.labels import GRASP_TYPES, Outcome
from grnfactory.planning import densify


@pytest.fixture(scope="module")
def panda():
    from grnfactory.robots import get_robot

    return get_robot("panda")


def annotate(robot, scene, params=None):
    params = params or default_params(robot.name)
    a = ObjectAnnotator(robot, scene, params).annotate(
        "object0", task_rng(robot.name, scene.split, scene.scene_id, "object0")
    )
    a.validate()
    return a


def test_free_object_is_feasible_with_a_valid_trajectory(panda):
    from grnfactory.robots.exact import ExactChecker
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
    at = np.flatnonzero(
        (np.linalg.norm(err[:, :3], axis=1) <= 1e-3) & (np.linalg.norm(err[:, 3:], axis=1) <= np.radians(0.5))
    )
    assert len(at) >= 1
    # the EXACT mesh checker at 5 mm-rad steps: beyond the standoff nothing may touch anything;
    # along the whole trajectory (approach and lift included) nothing but the target is ever touched
    exact = ExactChecker(panda, scene)
    transit = densify(traj[: max(1, at[0] - 1)], 0.005)
    tcp = panda.tcp_pose(transit)[:, :3, 3]
    far = np.linalg.norm(tcp - grasp[:3, 3], axis=1) > 0.12
    assert far.sum() > 50
    assert not exact.check(transit[far]).in_collision.any()
    whole = exact.check(densify(traj, 0.005), allow_touch="object0")
    others = [k for k, oid in enumerate(exact.object_ids) if oid != "object0"]
    assert not whole.objects[:, others].any() and not whole.self_collision.any()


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
    # independent: every grasp pose is farther from the first joint's origin than the arm's maximum
    # reach, the sum of the fixed distances between successive joint origins and the TCP (FK)
    from grnfactory.robots.grasps import sample_grasps

    q = panda.sample_configurations(20, np.random.default_rng(4))
    origins = panda.tree.frames(q)[:, : panda.dof, :3, 3]  # [M, dof, 3] joint origins
    chain = np.concatenate([origins, panda.tcp_pose(q)[:, None, :3, 3]], axis=1)
    seg = np.linalg.norm(np.diff(chain, axis=1), axis=2)  # [M, dof]
    np.testing.assert_allclose(seg, np.broadcast_to(seg[0], seg.shape), atol=1e-9)  # rigid links
    np.testing.assert_allclose(origins[:, 0], np.broadcast_to(origins[0, 0], (len(q), 3)), atol=1e-12)
    reach = seg[0].sum()
    assert 0.9 < reach < 1.3
    grasps = sample_grasps(S.out_of_reach().get("object0"), panda)
    for g in GRASP_TYPES:
        d = np.linalg.norm(grasps[g].poses[:, :3, 3] - origins[0, 0], axis=1)
        assert np.all(d > reach), (g, d.min(), reach)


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
    # allowed a single iteration (no escalation) runs out of budget on every query.
    from dataclasses import replace

    from grnfactory.dataset.labels_io import read_label_shard, write_label_shard

    params = replace(default_params("panda"), plan_max_iterations=1, plan_escalation=1.0)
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


# --- stages 3, 4 and 6 on a low ceiling -------------------------------------------------------

ORDER = ["eef_obstructed", "no_ik", "arm_collision", "approach", "motion_planning", "lift"]  # labels.md stages
STAGE_NAME = {
    "eef_obstructed": "collision",
    "no_ik": "ik",
    "arm_collision": "collision",
    "self_collision": "collision",
    "approach": "approach",
    "motion_planning": "motion_planning",
    "lift": "lift",
}


def candidates(robot, scene):
    """The pipeline's candidates after stages 1-4 (outcome None = passed them)."""
    from grnfactory.annotate.pipeline import STAGES

    ann = ObjectAnnotator(robot, scene, default_params(robot.name))
    return ann, ann._stages_1_to_4(scene.get("object0"), np.random.default_rng(0), dict.fromkeys(STAGES, 0.0))


def _boxes_overlap(a_center, a_half, b_center, b_half) -> bool:
    return bool(np.all(np.abs(np.asarray(a_center) - np.asarray(b_center)) < np.asarray(a_half) + np.asarray(b_half)))


def test_lift_under_a_low_ceiling_and_the_furthest_stage_rule(panda):
    scene = S.low_ceiling(0.06)
    a = annotate(panda, scene)
    assert not a.action_feasible and not a.action_undecided
    present = {o for t in a.types for o, n in t.outcomes.items() if n}
    assert {"eef_obstructed", "arm_collision", "approach", "lift"} <= present  # mixed outcomes
    # furthest stage, computed here from the stage order of labels.md
    furthest = max((o for o in present if o in ORDER), key=ORDER.index)
    assert furthest == "lift" and a.failing_stage == STAGE_NAME[furthest]
    lifted = [t for t in a.types if t.count(Outcome.LIFT)]
    assert lifted and all(t.grasp_type != "Top" for t in lifted)  # Top never gets under the board
    # independent: the object raised by lift_height overlaps the board, so no lift can be free
    obj, board = scene.get("object0"), scene.get("obstacle0")
    up = np.array([obj.abs_pose.x, obj.abs_pose.y, obj.abs_pose.z + default_params("panda").lift_height])
    assert _boxes_overlap(
        up,
        np.array(obj.dimensions) / 2,
        [board.abs_pose.x, board.abs_pose.y, board.abs_pose.z],
        np.array(board.dimensions) / 2,
    )


def test_approach_outcome_when_the_arm_but_not_the_hand_hits_the_ceiling(panda):
    from grnfactory.annotate.motion import follow_line
    from grnfactory.robots.exact import ExactChecker

    scene = S.low_ceiling(0.015)
    a = annotate(panda, scene)
    assert a.failing_stage == "approach" and sum(t.count(Outcome.APPROACH) for t in a.types) >= 2
    ann, cands = candidates(panda, scene)
    exact = ExactChecker(panda, scene)
    p = ann.params
    appr = [c for c in cands if c.outcome is Outcome.APPROACH]
    assert len(appr) == sum(t.count(Outcome.APPROACH) for t in a.types)
    for c in appr:
        # the hand alone is free along the whole approach (exact), so stage 1 rightly passed it
        n = 11
        tcp = np.repeat(c.pose[None], n, axis=0)
        tcp[:, :3, 3] = c.pose[:3, 3] + np.linspace(0, 1, n)[:, None] * (c.pregrasp[:3, 3] - c.pose[:3, 3])
        assert not exact.check_gripper(tcp, allow_touch="object0").any()
        # every IK solution the exact checker finds free at the grasp either cannot follow the line
        # to the pre-grasp pose or collides on the way (exact checker, 5 mm-rad steps)
        free = ~exact.check(c.solutions, allow_touch="object0").in_collision
        assert free.any()
        lines, ok = follow_line(
            panda.tcp_pose,
            c.solutions[free],
            c.pregrasp[:3, 3] - c.pose[:3, 3],
            panda.lower,
            panda.upper,
            p.cartesian_step,
            p.line_pos_tol,
            p.line_rot_tol,
            corrections=p.line_corrections,
        )
        for line, followable in zip(lines, ok):
            if followable:
                assert exact.check(densify(line, 0.005), allow_touch="object0").in_collision.any()


def test_self_collision_and_least_obstructed_stage3_obstructors(panda):
    from grnfactory.robots.exact import ExactChecker

    scene = S.low_ceiling(0.06)
    ann, cands = candidates(panda, scene)
    exact = ExactChecker(panda, scene)
    ids = exact.object_ids
    selfc = [c for c in cands if c.outcome is Outcome.SELF_COLLISION]
    assert selfc
    for c in selfc:  # every solution collides; some touch no scene object, only the robot itself
        r = exact.check(c.solutions, allow_touch="object0")
        assert r.in_collision.all()
        assert np.any(r.self_collision & ~r.objects.any(axis=1))
        assert c.obstructors == ()
    arm = [c for c in cands if c.outcome is Outcome.ARM_COLLISION]
    meaningful = 0
    for c in arm:
        r = exact.check(c.solutions, allow_touch="object0")
        assert r.in_collision.all()
        n_obj = r.objects.sum(axis=1)
        assert n_obj.min() >= 1
        # the named objects are those of a least-obstructed solution, not the first or the union
        least = {frozenset(ids[j] for j in np.flatnonzero(r.objects[k])) for k in np.flatnonzero(n_obj == n_obj.min())}
        assert frozenset(c.obstructors) in least
        meaningful += n_obj.max() > n_obj.min()
    assert meaningful >= 1  # some candidate where "least obstructed" differs from "any solution"
    a = annotate(panda, scene)
    for t in a.types:  # the stored counts are the per-candidate obstructors summed over the type
        want = {}
        for c in cands:
            if c.grasp_type == t.grasp_type:
                for oid in c.obstructors:
                    want[oid] = want.get(oid, 0) + 1
        assert dict(t.obstructors) == want
