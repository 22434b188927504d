"""Stages 4 and 6 decided by the complete straight-path search (annotate.straight, labels.md)."""

from __future__ import annotations

import _annot_scenes as S
import numpy as np
import pytest

from grnfactory.annotate import ObjectAnnotator, default_params, task_rng
from grnfactory.annotate.pipeline import STAGES, _attachment
from grnfactory.annotate.straight import MAX_JOINT_JUMP, WAYPOINT_STEP, waypoints
from grnfactory.labels import Outcome
from grnfactory.robots.certify import Segment, certify_path


@pytest.fixture(scope="module")
def panda():
    from grnfactory.robots import get_robot

    return get_robot("panda")


def _stage4(robot, scene, oid="object0"):
    ann = ObjectAnnotator(robot, scene, default_params(robot.name))
    return ann, ann._stages_1_to_4(scene.get(oid), np.random.default_rng(0), dict.fromkeys(STAGES, 0.0))


def _on_line(robot, path, poses):
    tcp = robot.tcp_pose(path)
    assert np.allclose(tcp[:, :3, 3], poses[:, :3, 3], atol=1e-3)
    assert np.allclose(tcp[:, :3, :3], poses[:, :3, :3], atol=1e-2)


def test_follower_refused_but_a_straight_path_exists(panda):
    # panda-3d-4 val scene 9, object2, Top candidate 0 (found by bench/scan_straight.py): the damped
    # least-squares follower fails from every collision-free IK solution; the old annotator wrote
    # `approach`. The complete search finds a certified straight path, so the candidate goes on.
    from grnfactory.generate import generate_scene
    from grnfactory.recipes import load_recipe

    scene = generate_scene(load_recipe("panda-3d-4"), "val", 9)
    ann, cands = _stage4(panda, scene, "object2")
    c = next(c for c in cands if c.grasp_type == "Top" and c.index == 0)
    assert c.free and all(v is None for v in c.approach.values())  # the follower gave up
    assert c.outcome is None and c.straight.outcome is Outcome.FEASIBLE
    poses, n_a = waypoints(c.pose, c.pregrasp, ann.params.lift_height)
    path = np.concatenate([c.straight.approach, c.straight.lift[1:]])
    assert len(path) == len(poses)
    _on_line(panda, path, poses)
    assert np.all(np.abs(np.diff(path, axis=0)) <= MAX_JOINT_JUMP + 1e-12)
    assert np.max(np.linalg.norm(np.diff(poses[:, :3, 3], axis=0), axis=1)) <= WAYPOINT_STEP + 1e-12
    assert certify_path(ann.world, c.straight.approach, allow_touch="object2") is Segment.FREE
    obj = scene.get("object2")
    a = ann.annotate("object2", task_rng("panda", scene.split, scene.scene_id, "object2"))
    top = a.type_labels("Top")
    assert top.count(Outcome.APPROACH) == sum(
        1 for c in cands if c.grasp_type == "Top" and c.outcome is Outcome.APPROACH
    )
    assert obj is not None and top.count(Outcome.APPROACH) < top.grasps_tried


def test_truly_blocked_approach_is_still_approach_and_proven(panda):
    # the 1.5 cm ceiling blocks the arm along some side approaches (tests/_annot_scenes.py)
    scene = S.low_ceiling(0.015)
    ann, cands = _stage4(panda, scene)
    blocked = [c for c in cands if c.outcome is Outcome.APPROACH]
    assert blocked
    for c in blocked:
        assert c.straight is not None and c.straight.outcome is Outcome.APPROACH
        # reproduced by a fresh search, whatever the follower did
        assert ann.straight.search(scene.get("object0"), c.pose, c.pregrasp).outcome is Outcome.APPROACH


def test_an_undecided_straight_motion_is_written_undecided_never_infeasible(panda, monkeypatch):
    # The follower held to an impossible 1e-9 m line tolerance never succeeds, so the complete
    # search decides every candidate. With waypoints 2 cm apart (joint steps large enough for the
    # midpoint pads to reach the target and its support) and no bisection at all (a segment whose
    # padded midpoint check hits is at once below the 10 rad minimum step), certification can
    # neither certify those edges nor prove them colliding: undecided.
    from dataclasses import replace

    import grnfactory.annotate.straight as straight

    monkeypatch.setattr(straight, "WAYPOINT_STEP", 0.02)
    scene = S.free_object()
    ann = ObjectAnnotator(panda, scene, replace(default_params("panda"), line_pos_tol=1e-9))
    ann.straight.min_step = 10.0
    a = ann.annotate("object0", task_rng(panda.name, scene.split, scene.scene_id, "object0"))
    a.validate()
    und = [t for t in a.types if t.count(Outcome.APPROACH_UNDECIDED) or t.count(Outcome.LIFT_UNDECIDED)]
    assert und, {t.grasp_type: t.outcomes for t in a.types}
    for t in und:
        assert t.feasible or t.undecided  # never counted infeasible
    # with the default certification the same candidates are decided
    ann2 = ObjectAnnotator(panda, scene, replace(default_params("panda"), line_pos_tol=1e-9))
    b = ann2.annotate("object0", task_rng(panda.name, scene.split, scene.scene_id, "object0"))
    assert sum(t.count(Outcome.APPROACH_UNDECIDED) + t.count(Outcome.LIFT_UNDECIDED) for t in b.types) < sum(
        t.count(Outcome.APPROACH_UNDECIDED) + t.count(Outcome.LIFT_UNDECIDED) for t in a.types
    )


def test_a_spent_check_budget_leaves_the_candidate_undecided(panda):
    # the wall 0.5 m up blocks the side grasps' lifts; through the IK states (the rigid-part check
    # off) that is a proof that needs many checks: with a budget too small to finish the search the
    # same candidates are undecided, never infeasible
    scene = S.walled_object(bottom=0.5)
    ann, cands = _stage4(panda, scene)
    obj = scene.get("object0")
    ann.straight.rigid_check = False
    lifted = [
        c for c in cands if c.outcome is None and ann.straight.search(obj, c.pose, c.pregrasp).outcome is Outcome.LIFT
    ]
    assert lifted
    ann.straight.max_checks = 10
    for c in lifted:
        got = ann.straight.search(obj, c.pose, c.pregrasp).outcome
        assert got in (Outcome.APPROACH_UNDECIDED, Outcome.LIFT_UNDECIDED)
    # the held box against the wall at the lifted poses proves the lift blocked with no state
    # checked; only the approach question is left, and a spent budget on it leaves `lift`
    ann.straight.rigid_check = True
    blocked = [c for c in lifted if ann.straight._rigid_blocked(obj, c.pose, c.pregrasp) is Outcome.LIFT]
    assert blocked
    for c in blocked:
        assert ann.straight.search(obj, c.pose, c.pregrasp).outcome is Outcome.LIFT


def test_a_search_call_rechecks_no_state(panda):
    # a `lift` proof runs the relaxed graph, then the layered pass on the approach: the states and
    # edges an earlier part of the call decided are reused (same verdicts), so no exact state check
    # is repeated
    scene = S.walled_object(bottom=0.5)
    ann, cands = _stage4(panda, scene)
    obj = scene.get("object0")
    world = ann.world

    class Recording:
        robot = world.robot

        def __init__(self) -> None:
            self.seen: list[tuple] = []

        def collides(self, q, attached=None, allow_touch=None, pads=None):
            if pads is None:
                rules = (allow_touch, None if attached is None else attached.ignore)
                self.seen += [(rules, r.tobytes()) for r in np.atleast_2d(q)]
            return world.collides(q, attached=attached, allow_touch=allow_touch, pads=pads)

        def tcp_blocked(self, tcp_poses, **kw):  # TCP poses, not states: nothing to record
            return world.tcp_blocked(tcp_poses, **kw)

    rec = Recording()
    ann.straight.world = rec
    lifted = [c for c in cands if c.outcome is None and c.grasp_type in ("Left", "Right", "Front", "Rear")]
    for c in lifted:
        rec.seen.clear()
        if ann.straight.search(obj, c.pose, c.pregrasp).outcome is Outcome.LIFT:
            assert rec.seen and len(set(rec.seen)) == len(rec.seen)
            break
    else:
        pytest.fail("no lift proof among the side grasps")


def test_every_layer_state_is_within_its_layer_margin(panda):
    # the rigid-part check's margin at a waypoint (StraightSearch._layer_margin: its grid states'
    # FK misses, the continuations' acceptance tolerance) must cover every state the relaxed graph
    # (which contains the layered search's) holds there, continuations included
    from grnfactory.annotate.straight import CONTINUATION_POS_TOL
    from grnfactory.robots.ik import rotation_angle

    scene = S.free_object()
    ann, cands = _stage4(panda, scene)
    obj = scene.get("object0")
    n_cont = 0
    for c in [c for c in cands if c.outcome is None][:3]:
        g, poses, n_a = ann.straight.relaxed(obj, c.pose, c.pregrasp)
        assert g.dead_at is None
        for k, q in enumerate(g.layers):
            pos, rot = ann.straight._layer_margin(poses, k, None)
            T = panda.tcp_pose(q)
            assert np.all(np.linalg.norm(T[:, :3, 3] - poses[k][None, :3, 3], axis=1) <= pos)
            assert np.all(rotation_angle(T[:, :3, :3], poses[k][None, :3, :3]) <= rot)
            grid = ann.straight.grid_at(poses, k)
            n_cont += int(sum(not (grid == row).all(axis=1).any() for row in q))  # rows not from the grid
        assert pos >= CONTINUATION_POS_TOL
    assert n_cont > 0  # continuations were there to be covered


def test_the_depth_first_probe_finds_a_certified_lift_from_a_seed(panda):
    # the probe runs before the layered passes when the follower's approach exists (stage 6); what
    # it returns must meet the same resolution (states on the line, joint jumps <= MAX_JOINT_JUMP,
    # every segment certified FREE, the seed's approach kept)
    scene = S.free_object()
    ann, cands = _stage4(panda, scene)
    obj = scene.get("object0")
    c = next(c for c in cands if c.outcome is None and any(v is not None for v in c.approach.values()))
    seed = next(v for v in c.approach.values() if v is not None)
    r = ann.straight._probe(obj, c.pose, c.pregrasp, (seed,))
    assert r is not None and r.outcome is Outcome.FEASIBLE
    assert np.array_equal(r.approach, seed) and np.array_equal(r.lift[0], seed[-1])
    poses, n_a = waypoints(c.pose, c.pregrasp, ann.params.lift_height)
    _on_line(panda, r.lift, poses[n_a:])
    assert np.all(np.abs(np.diff(r.lift, axis=0)) <= MAX_JOINT_JUMP + 1e-12)
    att = _attachment(obj, c.pose, (obj.id, obj.frame_id))
    assert certify_path(ann.world, r.lift, allow_touch="object0", attached=att) is Segment.FREE


def test_the_hand_and_held_box_refute_a_lift_as_the_ik_states_do(panda):
    # low_ceiling(0.06): room for side grasps, none for the 10 cm lift: the held box meets the board
    # whatever the arm does. The rigid-part check (CollisionWorld.tcp_blocked at the waypoint poses:
    # hand, fingers, held box) proves `lift` before any IK state is computed; the search through the
    # IK states alone (rigid check off: verify's way) and the exhaustive layered pass must agree.
    from grnfactory.robots.ik import solve_ik

    scene = S.low_ceiling(0.06)
    obj = scene.get("object0")
    ann = ObjectAnnotator(panda, scene, default_params("panda"))
    cands = ann._stages_1_to_3(obj, np.random.default_rng(0), dict.fromkeys(STAGES, 0.0))
    live = [c for c in cands if c.outcome is None]
    picked = [next(c for c in live if c.grasp_type == g) for g in dict.fromkeys(c.grasp_type for c in live)]
    search = ann.straight
    by_rigid = [c for c in picked if search._rigid_blocked(obj, c.pose, c.pregrasp) is Outcome.LIFT]
    assert by_rigid, [c.grasp_type for c in picked]
    for c in picked:
        search.rigid_check = True
        fast = search.search(obj, c.pose, c.pregrasp).outcome
        search.rigid_check = False
        full = search.search(obj, c.pose, c.pregrasp).outcome
        layered = search.search(obj, c.pose, c.pregrasp, method="layered").outcome
        assert fast is full is layered, (c.grasp_type, c.index, fast, full, layered)
    # stage 6: with the follower's certified approaches as seeds the shortcut answers `lift` at once;
    # the search through the IK states (from the same seeds) and the layered pass must agree
    seeded = 0
    for c in picked:
        ann._follow_candidates(obj.id, [c], dict.fromkeys(STAGES, 0.0))
        seeds = tuple(v for v in c.approach.values() if v is not None)
        if not seeds:
            continue
        seeded += search._rigid_blocked(obj, c.pose, c.pregrasp, approach=False) is Outcome.LIFT
        search.rigid_check = True
        fast = search.search(obj, c.pose, c.pregrasp, seeds=seeds).outcome
        search.rigid_check = False
        full = search.search(obj, c.pose, c.pregrasp, seeds=seeds).outcome
        layered = search.search(obj, c.pose, c.pregrasp, seeds=seeds, method="layered").outcome
        assert fast is full is layered, (c.grasp_type, c.index, fast, full, layered)
    assert seeded  # the shortcut decided some seeded search
    search.rigid_check = True
    # what the check claims, state by state: every IK solution at the lifted pose collides (lift rules)
    c = by_rigid[0]
    top = c.pose.copy()
    top[2, 3] += ann.params.lift_height
    sols = solve_ik(panda, top, max_solutions=8)
    assert len(sols)
    att = _attachment(obj, c.pose, (obj.id,))
    assert ann.world.collides(np.asarray(sols), allow_touch=obj.id, attached=att).all()
    assert ann.world.tcp_blocked(top[None], allow_touch=obj.id, attached=att).all()
    # and nothing is refuted where the object is free
    free = S.free_object()
    ann2 = ObjectAnnotator(panda, free, default_params("panda"))
    fobj = free.get("object0")
    fc = [
        c for c in ann2._stages_1_to_3(fobj, np.random.default_rng(0), dict.fromkeys(STAGES, 0.0)) if c.outcome is None
    ]
    assert fc and all(ann2.straight._rigid_blocked(fobj, c.pose, c.pregrasp) is None for c in fc)


def test_a_blocked_lift_is_answered_by_a_probed_approach(panda):
    # low_ceiling(0.1): the held box meets the board at the top of the lift (the rigid parts prove
    # it), the side approaches are free: only approach-vs-lift is open, and the approach probe's
    # certified approach answers `lift` before any relaxed graph is built; the search through the
    # IK states (rigid check off) and the exhaustive layered pass agree
    import grnfactory.annotate.straight as straight_mod

    scene = S.low_ceiling(0.1)
    obj = scene.get("object0")
    ann = ObjectAnnotator(panda, scene, default_params("panda"))
    cands = ann._stages_1_to_3(obj, np.random.default_rng(0), dict.fromkeys(STAGES, 0.0))
    search = ann.straight
    blocked = [c for c in cands if c.outcome is None and search._rigid_blocked(obj, c.pose, c.pregrasp) is Outcome.LIFT]
    built: list[int] = []
    real = straight_mod.relaxed_graph
    by_probe = []
    try:
        straight_mod.relaxed_graph = lambda *a, **k: built.append(1) or real(*a, **k)
        for c in blocked:
            built.clear()
            if search.search(obj, c.pose, c.pregrasp).outcome is Outcome.LIFT and not built:
                by_probe.append(c)
    finally:
        straight_mod.relaxed_graph = real
    assert by_probe, len(blocked)
    search.rigid_check = False
    for c in by_probe:
        assert search.search(obj, c.pose, c.pregrasp).outcome is Outcome.LIFT
        assert search.search(obj, c.pose, c.pregrasp, method="layered").outcome is Outcome.LIFT
    search.rigid_check = True


def test_dedupe_keeps_the_first_of_each_rounded_row_in_order():
    from grnfactory.annotate.straight import _dedupe

    rng = np.random.default_rng(4)
    for _ in range(200):
        n = int(rng.integers(0, 30))
        q = rng.normal(size=(n, 7)) * 1e-5
        if n > 3:
            q[rng.integers(0, n, 4)] = q[rng.integers(0, n, 4)]  # exact repeats
            q[rng.integers(0, n, 2)] += 1e-8  # within the rounding of 1e-6
        keys = np.round(q / 1e-6).astype(np.int64)
        _, first = np.unique(keys, axis=0, return_index=True)  # the definition
        np.testing.assert_array_equal(_dedupe(q), q[np.sort(first)] if n >= 2 else q)


def test_exact_unique_drops_exactly_equal_rows_first_kept():
    """The relaxed graph's exact dedupe equals np.unique(axis=0)'s rows (first occurrence, in order),
    with 0.0 and -0.0 equal as numbers are."""
    from grnfactory.annotate.straight_relaxed import _exact_unique

    rng = np.random.default_rng(9)
    for _ in range(300):
        n = int(rng.integers(0, 30))
        q = rng.integers(-2, 3, (n, 4)).astype(float) * rng.choice([1.0, -1.0], (1, 4))
        q[rng.random(q.shape) < 0.1] *= -0.0
        _, first = np.unique(q, axis=0, return_index=True)  # the definition
        np.testing.assert_array_equal(_exact_unique(q), q[np.sort(first)] if n >= 2 else q)
