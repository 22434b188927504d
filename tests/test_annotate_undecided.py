"""Fewer undecided labels, still exact (issue 9): the relaxed refutation, the certified
depth-first search (annotate.straight_relaxed) and the planner escalation (annotate.pipeline)."""

from __future__ import annotations

from dataclasses import replace

import _annot_scenes as S
import numpy as np
import pytest

from grnfactory.annotate import ObjectAnnotator, default_params, task_rng
from grnfactory.annotate.pipeline import STAGES, _attachment
from grnfactory.annotate.straight import MAX_JOINT_JUMP, far_from, raw_solutions_batch, waypoints
from grnfactory.labels import Outcome
from grnfactory.planning import PlanStatus, densify
from grnfactory.robots.certify import Segment, certify_path

PROOFS = (Outcome.APPROACH, Outcome.LIFT)


@pytest.fixture(scope="module")
def panda():
    from grnfactory.robots import get_robot

    return get_robot("panda")


def _live(robot, scene, oid="object0", params=None):
    """(annotator, the candidates that passed stages 1-3) of scene's object oid."""
    ann = ObjectAnnotator(robot, scene, params or default_params(robot.name))
    cands = ann._follow(scene.get(oid), np.random.default_rng(0), dict.fromkeys(STAGES, 0.0))
    return ann, [c for c in cands if c.outcome is None]


def test_the_refutations_last_step_holds_for_the_exact_mesh_checker(panda):
    # the 1.5 cm ceiling blocks the arm along some side approaches: the relaxed graph dies at some
    # waypoint k. Its proof rests on one fact: every state of waypoint k within MAX_JOINT_JUMP of a
    # reachable state of waypoint k - 1 (every state, at k = 0) collides. Re-derived here from the
    # IK grid and the continuations, and checked with the exact fcl mesh checker.
    from grnfactory.robots.exact import ExactChecker

    scene = S.low_ceiling(0.015)
    obj = scene.get("object0")
    ann, live = _live(panda, scene)
    exact = ExactChecker(panda, scene)
    s = ann.straight
    refuted = 0
    for c in live:
        g, poses, n_a = s.relaxed(obj, c.pose, c.pregrasp)
        if not g.refutes_approach:
            continue
        refuted += 1
        k = g.dead_at
        assert k is not None and k <= n_a
        grid = raw_solutions_batch(panda, poses[k : k + 1], s.free)[0]
        if k == 0:
            states = grid
        else:
            prev = g.layers[k - 1][g.reach[k - 1]]
            x, ok = s._continue_rows(prev, poses[k])
            states = np.concatenate([grid, far_from(x[ok], grid)])
            near = np.max(np.abs(states[:, None, :] - prev[None]), axis=2).min(axis=1) <= MAX_JOINT_JUMP
            states = states[near]
        if len(states):
            hit = np.asarray(exact.check(states, allow_touch=obj.id).in_collision, bool)
            assert hit.all(), f"{c.grasp_type} {c.index}: waypoint {k}, {int((~hit).sum())} of {len(states)} free"
    assert refuted >= 1


@pytest.mark.parametrize(
    "make", [lambda: S.low_ceiling(0.015), lambda: S.walled_object(bottom=0.5), S.under_shelf, S.free_object]
)
def test_the_refutation_never_contradicts_the_full_layered_search(panda, make):
    # the relaxed graph contains the layered search's graph: where it is dead, the layered search
    # (run on its own, exhaustive) proves the same; the annotator's order of work never turns a
    # layered `feasible` into a proof, nor a layered proof into `feasible` without a certified path
    scene = make()
    obj = scene.get("object0")
    ann, live = _live(panda, scene)
    s = ann.straight
    seen: dict[str, int] = {}
    for c in live[:10]:
        g, _, _ = s.relaxed(obj, c.pose, c.pregrasp)
        layered = s.search(obj, c.pose, c.pregrasp, method="layered").outcome
        full = s.search(obj, c.pose, c.pregrasp).outcome
        if g.refutes_approach:
            assert layered is Outcome.APPROACH and full is Outcome.APPROACH
        elif g.refutes_motion:
            assert layered in PROOFS and full in PROOFS
        if layered is Outcome.FEASIBLE:
            assert not g.refutes_motion and full is not Outcome.APPROACH and full is not Outcome.LIFT
        key = "approach" if g.refutes_approach else "motion" if g.refutes_motion else "open"
        seen[key] = seen.get(key, 0) + 1
    if make is S.free_object:
        assert seen.get("open", 0) >= 1
    else:
        assert seen.get("approach", 0) + seen.get("motion", 0) >= 1, seen


def test_the_depth_first_path_is_certified_and_replays_free_on_the_exact_checker(panda):
    # panda-3d-4 val scene 9, object2, Top candidate 0: the follower refuses it, a straight path
    # exists. The depth-first search alone must return one at the stated resolution, certified,
    # and free at every 0.001 rad state under the exact mesh checker.
    from grnfactory.annotate.verify import REPLAY_RESOLUTION
    from grnfactory.generate import generate_scene
    from grnfactory.recipes import load_recipe
    from grnfactory.robots.exact import ExactChecker

    scene = generate_scene(load_recipe("panda-3d-4"), "val", 9)
    obj = scene.get("object2")
    ann, live = _live(panda, scene, "object2")
    c = next(c for c in live if c.grasp_type == "Top" and c.index == 0)
    assert all(v is None for v in c.approach.values())  # the follower gave up
    r = ann.straight.search(obj, c.pose, c.pregrasp, method="depth_first")
    assert r.outcome is Outcome.FEASIBLE and r.approach is not None and r.lift is not None
    poses, n_a = waypoints(c.pose, c.pregrasp, ann.params.lift_height)
    path = np.concatenate([r.approach, r.lift[1:]])
    assert len(path) == len(poses) and len(r.approach) == n_a + 1
    tcp = panda.tcp_pose(path)
    assert np.allclose(tcp[:, :3, 3], poses[:, :3, 3], atol=1e-3)
    assert np.all(np.abs(np.diff(path, axis=0)) <= MAX_JOINT_JUMP + 1e-12)
    assert panda.in_limits(path).all()
    assert certify_path(ann.world, r.approach, allow_touch=obj.id) is Segment.FREE
    exact = ExactChecker(panda, scene)
    dense = densify(r.approach, REPLAY_RESOLUTION)
    assert not np.asarray(exact.check(dense, allow_touch=obj.id).in_collision).any()
    # the lift: the support may be touched while the object has risen less than the allowance
    lift = densify(r.lift, REPLAY_RESOLUTION)
    rise = panda.tcp_pose(lift)[:, 2, 3] - c.pose[2, 3]
    near = rise < ann.params.lift_support_allowance
    for mask, ignore in ((near, (obj.id, obj.frame_id)), (~near, (obj.id,))):
        att = _attachment(obj, c.pose, ignore)
        if mask.any():
            assert not np.asarray(exact.check(lift[mask], attached=att, allow_touch=obj.id).in_collision).any()


def test_a_seed_survives_an_empty_approach_layer(panda):
    # stage 6 with the follower's approach as seed: even when no pre-grasp IK state of the grid is
    # collision-free (here: every state of waypoint 0 forbidden), the seed's grasp state is reached,
    # so the verdict is about the lift (feasible here), never an approach verdict
    scene = S.free_object()
    obj = scene.get("object0")
    ann, live = _live(panda, scene)
    c = next(c for c in live if any(v is not None for v in c.approach.values()))
    seed = next(v for v in c.approach.values() if v is not None)
    s = ann.straight
    valid = s._valid

    def no_pregrasp_state(obj_, grasp, q, k, n_a, lift_rules=False):
        out = valid(obj_, grasp, q, k, n_a, lift_rules)
        return np.zeros_like(out) if k == 0 and not lift_rules else out

    s._valid = no_pregrasp_state
    s._probe = lambda *a, **kw: None  # the layered passes decide, not the probe
    for method in ("full", "layered"):
        r = s.search(obj, c.pose, c.pregrasp, seeds=(seed,), method=method)
        assert r.outcome is Outcome.FEASIBLE, method
        assert np.array_equal(r.approach, seed)


def _recording_plan(monkeypatch):
    """Record (budget s, iteration cap, status) of every planning query (the real planner runs)."""
    import grnfactory.annotate.pipeline as pl

    calls: list[tuple[float, int, PlanStatus]] = []
    real = pl.plan

    def rec(*args, **kw):
        r = real(*args, **kw)
        calls.append((args[6], kw["config"].max_iterations, r.status))
        return r

    monkeypatch.setattr(pl, "plan", rec)
    return calls


def test_planner_escalation_reasks_a_types_timed_out_candidates_once_none_was_feasible(panda, monkeypatch):
    # the wall between robot and counter blocks the direct home -> pre-grasp edge; one BiTRRT
    # iteration does not get around it: every query of the base round times out. A type that found
    # no feasible candidate at the base budget asks its timed-out candidates again, in order, with 4x
    # the seconds and iterations, until one is feasible; with plan_escalation 1 nothing is re-asked
    calls = _recording_plan(monkeypatch)
    scene = S.walled_object()
    base = replace(default_params("panda"), plan_max_iterations=1)
    for esc in (4.0, 1.0):
        ann = ObjectAnnotator(panda, scene, replace(base, plan_escalation=esc))
        log: list[tuple[str, int, float, Outcome]] = []  # (type, candidate, scale, outcome) per call
        real = ann._plan_candidate

        def spy(c, obj, rng, home_ok, times, scale=1.0, real=real, log=log):
            out = real(c, obj, rng, home_ok, times, scale)
            log.append((c.grasp_type, c.index, scale, out[0]))
            return out

        ann._plan_candidate = spy
        calls.clear()
        a = ann.annotate("object0", task_rng(panda.name, scene.split, scene.scene_id, "object0"))
        a.validate()
        base_calls = [x for x in calls if x[1] == 1]
        assert base_calls and all(st is PlanStatus.TIMEOUT for _, _, st in base_calls)
        if esc == 1.0:
            assert all(x[1] == 1 for x in calls) and all(s == 1.0 for _, _, s, _ in log)
            continue
        assert {(b, it) for b, it, _ in calls if it != 1} == {(4 * base.plan_budget_s, 4)}
        escalated = 0
        for g in dict.fromkeys(t for t, _, _, _ in log):
            rows = [r for r in log if r[0] == g]
            first = [r for r in rows if r[2] == 1.0]
            again = [r for r in rows if r[2] != 1.0]
            assert rows == first + again  # a type's base round, then its escalation, then the next type
            assert all(r[3] is Outcome.PLANNER_TIMEOUT for r in first)
            assert [r[1] for r in again] == [r[1] for r in first][: len(again)]  # in order
            assert all(r[3] is Outcome.PLANNER_TIMEOUT for r in again[:-1])  # stops at the first feasible
            escalated += len(again)
            t = a.type_labels(g)
            assert t.feasible == any(r[3] is Outcome.FEASIBLE for r in again)
        assert escalated


def test_a_type_with_a_feasible_candidate_is_not_escalated(panda, monkeypatch):
    # free object: every type's first planned candidate is feasible at the base budget, so no
    # query is asked again with the escalated budget (and no candidate is planned after it)
    calls = _recording_plan(monkeypatch)
    scene = S.free_object()
    ann = ObjectAnnotator(panda, scene, default_params("panda"))
    a = ann.annotate("object0", task_rng(panda.name, scene.split, scene.scene_id, "object0"))
    assert a.action_feasible and calls
    assert all(it == ann.params.plan_max_iterations for _, it, _ in calls)
    for t in a.types:
        assert t.count(Outcome.PLANNER_TIMEOUT) == 0 and t.count(Outcome.FEASIBLE) <= 1


def test_plan_escalation_below_one_is_refused():
    from grnfactory.errors import PlanningError

    with pytest.raises(PlanningError, match="plan_escalation must be >= 1"):
        replace(default_params("panda"), plan_escalation=0.5)


def test_a_candidates_follower_line_does_not_depend_on_its_batch(panda):
    # follow_line takes its waypoint count from the longest line of a batch; the pipeline batches
    # by waypoint count, so a candidate's approach line is the same alone and beside a longer one
    from dataclasses import replace as dc_replace

    scene = S.free_object()
    ann, live = _live(panda, scene)
    c = next(c for c in live if c.free)
    s = c.free[0]
    alone = dc_replace(c, approach={})
    ann._approach("object0", [(alone, s)])
    assert alone.approach[s] is not None
    far = c.pregrasp.copy()
    far[:3, 3] = c.pose[:3, 3] + 1.6 * (c.pregrasp[:3, 3] - c.pose[:3, 3])  # more waypoints
    mixed, longer = dc_replace(c, approach={}), dc_replace(c, pregrasp=far, approach={})
    ann._approach("object0", [(mixed, s), (longer, s)])
    assert np.array_equal(mixed.approach[s], alone.approach[s])


def test_a_refuted_motion_with_a_depth_first_approach_is_lift_as_the_layered_search_says(panda, monkeypatch):
    # the wall 0.5 m up blocks the side grasps' lifts: the relaxed graph refutes every straight
    # motion but reaches the grasp. The depth-first search over its approach part then finds a
    # certified approach (an exact replay on the mesh checker is free), so the candidate is `lift`,
    # the verdict of the exhaustive layered pass run on its own.
    from grnfactory.annotate.straight import _CountingWorld
    from grnfactory.annotate.straight_relaxed import approach_part, certified_dfs
    from grnfactory.annotate.verify import REPLAY_RESOLUTION
    from grnfactory.robots.exact import ExactChecker

    scene = S.walled_object(bottom=0.5)
    obj = scene.get("object0")
    ann, live = _live(panda, scene)
    s = ann.straight
    exact = ExactChecker(panda, scene)
    found = 0
    for c in live:
        g, poses, n_a = s.relaxed(obj, c.pose, c.pregrasp)
        if not g.refutes_motion or g.refutes_approach:
            continue
        part = approach_part(g, n_a)
        assert len(part.layers) == n_a + 1 and not part.refutes_motion
        world, s.world = s.world, _CountingWorld(s.world, s.max_checks)  # as inside a search call
        try:
            r = certified_dfs(s, obj, c.pose, poses[: n_a + 1], n_a, part, (), s.approach_dfs_checks)
        finally:
            s.world = world
        assert s.search(obj, c.pose, c.pregrasp, method="layered").outcome is Outcome.LIFT
        if r is None:
            assert s.search(obj, c.pose, c.pregrasp).outcome is Outcome.LIFT
            continue
        with monkeypatch.context() as m:  # the depth-first approach decides: no layered pass runs
            m.setattr(type(s), "_search", lambda *a, **k: pytest.fail("the layered pass ran"))
            assert s.search(obj, c.pose, c.pregrasp).outcome is Outcome.LIFT
        found += 1
        assert len(r.approach) == n_a + 1
        assert np.allclose(panda.tcp_pose(r.approach)[:, :3, 3], poses[: n_a + 1, :3, 3], atol=1e-3)
        assert certify_path(ann.world, r.approach, allow_touch=obj.id) is Segment.FREE
        dense = densify(r.approach, REPLAY_RESOLUTION)
        assert not np.asarray(exact.check(dense, allow_touch=obj.id).in_collision).any()
    assert found >= 1
