"""The pick pipeline of one movable object (../shared/design/labels.md), batched per stage.

Stages per grasp candidate, in order; the first failed stage is its outcome:

1. gripper alone (hand + fingers, no arm) at the grasp pose and at TCP poses every
   ``gripper_approach_step`` along the approach (pre-grasp -> grasp): one ``check_gripper`` batch
   for all candidates of all types, fingers may touch the target -> ``eef_obstructed`` + objects;
2. IK at the grasp pose, up to 8 solutions, for EVERY candidate (``no_ik_count``) -> ``no_ik``;
3. full robot at each IK solution (fingers may touch the target), one batch -> ``arm_collision``
   (objects of the least-obstructed solution) or ``self_collision``;
4. approach (pre-grasp -> grasp): the fast follower (motion.follow_line, Jacobian steps) from each
   collision-free IK solution, nearest home first; a line it finds counts once every joint segment
   is certified collision-free (robots.certify). When it fails from every solution, the complete
   straight-path search (annotate.straight) decides: ``approach`` (proof at its stated resolution),
   ``approach_undecided`` / ``lift_undecided`` (undecided), ``lift`` (an approach exists, no lift
   continues it: decided before any planning), or a certified straight motion;
5. motion plan home -> the pre-grasp configuration of a certified straight motion (BiTRRT or OMPL);
   a found transit path counts once certified (else re-planned once); when no candidate of the
   type was feasible at the base budget, the candidates every query of which timed out are asked
   once more, in order until one is feasible, with the budget (seconds and BiTRRT iterations)
   times ``plan_escalation`` -> home in collision is
   ``motion_planning`` (a proof); a spent budget or a backend ERROR is ``planner_timeout``
   (undecided; the row's ``error`` field names how many queries erred and why); joint limits are
   compared with the shared ``planning.JOINT_LIMIT_TOL`` and clipped everywhere;
6. lift: straight up ``lift_height`` with the object attached (it may touch its own support on the
   segments that start below ``lift_support_allowance``): the follower's lift, certified, else the
   complete search (with the follower's approaches as seeds) -> ``lift`` / ``lift_undecided``.

Stage 6 of the first live candidate of each type is computed in one batch before planning. Each
candidate gets at most ``max_plans_per_candidate`` queries (one per certified straight motion,
nearest-to-home solutions first). A type stops planning after its first feasible candidate; later
candidates that pass stages 1-3 are ``not_planned``. It also stops after ``max_timeouts_per_type``
candidates ended in ``planner_timeout`` (neighbouring grasps of a type share their hard goal region,
so more searches mostly burn time); the rest are ``not_planned`` too: neither feasible nor
infeasible, and the type stays *undecided* unless another candidate decided it.

Stage 4 runs lazily, candidate by candidate in type order, just before the candidate would be
planned (the follower of each type's first candidate in one batch up front, the others' when they
are reached; the complete search when the follower gave up): once a type has stopped planning
no label needs it, so its later candidates are ``not_planned`` whatever the follower did (their
stage 4 is not decided; they are neither feasible nor infeasible, and the type is feasible or
undecided anyway).
"""

from __future__ import annotations

import functools
import time
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from grnfactory.annotate.motion import analytic_jacobian, follow_line, line_steps
from grnfactory.annotate.params import AnnotateParams
from grnfactory.annotate.straight import StraightResult, StraightSearch
from grnfactory.labels import (
    GRASP_TYPES,
    AnnotationStatus,
    GraspTypeLabels,
    ObjectAnnotation,
    Outcome,
    failing_stage_of,
)
from grnfactory.planning import PlanStatus, plan
from grnfactory.scene import Scene

STAGES = ("grasps", "gripper", "ik", "collision", "approach", "lift", "planning")


@dataclass
class _Candidate:
    grasp_type: str
    index: int  # index within its type's GraspSet
    pose: np.ndarray  # [4,4] TCP at grasp
    pregrasp: np.ndarray  # [4,4] TCP at standoff
    outcome: Outcome | None = None
    obstructors: tuple[str, ...] = ()
    solutions: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))  # [k, dof], set at stage 2
    free: list[int] = field(default_factory=list)  # collision-free solution indices, nearest home first
    followed: bool = False  # the follower's rounds ran (stage 4, ``approach``)
    approach: dict[int, np.ndarray | None] = field(default_factory=dict)  # sol -> [S, dof] pre -> grasp
    lift: dict[int, np.ndarray | None] = field(default_factory=dict)  # sol -> [S, dof] grasp -> up
    straight: StraightResult | None = None  # the complete search's verdict, once it ran
    trajectory: np.ndarray | None = None


def _attachment(obj, pose: np.ndarray, ignore: tuple[str, ...]):
    """The target box rigidly attached to the TCP at ``pose`` (robots.collision.Attachment)."""
    from grnfactory.robots.collision import Attachment
    from grnfactory.robots.grasps import object_pose_matrix

    return Attachment(
        tcp_T_box=np.linalg.inv(pose) @ object_pose_matrix(obj),
        half_extents=np.asarray(obj.dimensions, dtype=np.float64) / 2.0,
        ignore=ignore,
    )


class ObjectAnnotator:
    """Annotates the movable objects of one scene for one robot (the CollisionWorld is built once)."""

    def __init__(self, robot, scene: Scene, params: AnnotateParams, world=None) -> None:
        from grnfactory.robots.collision import CollisionWorld

        self.robot = robot
        self.scene = scene
        self.params = params
        self.world = world if world is not None else CollisionWorld(robot, scene)
        self.lower = np.asarray(robot.lower, dtype=np.float64)
        self.upper = np.asarray(robot.upper, dtype=np.float64)
        self.home = np.asarray(robot.home, dtype=np.float64)
        self._home_valid: bool | None = None
        self._jac = analytic_jacobian(robot) if hasattr(robot, "tree") else None
        self.ids = tuple(self.world.object_ids)
        self.straight = StraightSearch(
            robot, self.world, _attachment, params.lift_height, params.lift_support_allowance
        )

    # --- helpers -----------------------------------------------------------------------------
    @functools.cached_property
    def _valid(self):
        """The planner's check (robots.collision.StateValidity): q [B, dof] -> [B] collision-free."""
        from grnfactory.robots.collision import StateValidity

        return StateValidity(self.world)

    def home_valid(self) -> bool:
        if self._home_valid is None:
            self._home_valid = bool(self._valid(self.home[None])[0])
        return self._home_valid

    def _certified(self, paths: list[np.ndarray], **check_kw: Any) -> np.ndarray:
        """[len(paths)] bool: every segment of each polyline certified FREE (robots.certify); all
        segments of all paths in one batch."""
        from grnfactory.robots.certify import Segment, certify_segments

        if not paths:
            return np.zeros(0, dtype=bool)
        # every state once (consecutive segments share one), then the segments of the paths whose
        # states are all free, their endpoints known free: the verdicts of certifying them directly
        v_owner = np.concatenate([np.full(len(p), i) for i, p in enumerate(paths)])
        hit = np.asarray(self.world.collides(np.concatenate(paths), **check_kw), dtype=bool)
        ok = ~np.bincount(v_owner, weights=hit, minlength=len(paths)).astype(bool)
        live = [i for i in range(len(paths)) if ok[i] and len(paths[i]) > 1]
        if live:
            owner = np.concatenate([np.full(len(paths[i]) - 1, i) for i in live])
            v = certify_segments(
                self.world,
                np.concatenate([paths[i][:-1] for i in live]),
                np.concatenate([paths[i][1:] for i in live]),
                endpoints_checked=True,
                **check_kw,
            )
            ok &= ~np.bincount(owner, weights=v != Segment.FREE, minlength=len(paths)).astype(bool)
        return ok

    # --- stage 4 and 6 for a batch of (candidate, solution) pairs -------------------------------
    def _lines(self, q0: np.ndarray, delta: np.ndarray) -> tuple[list[np.ndarray], np.ndarray]:
        """The follower's lines [S+1, dof] from q0 [M, dof] moving the TCP by delta [M, 3], and ok
        [M]. follow_line takes its number of waypoints from the longest line of its batch: one
        batch per waypoint count (motion.line_steps), so that a line does not depend on which
        others share it."""
        p = self.params
        n_steps = line_steps(delta, p.cartesian_step)
        lines: list[np.ndarray] = [np.zeros((0, 0))] * len(q0)
        ok = np.zeros(len(q0), dtype=bool)
        for n in np.unique(n_steps):
            rows = np.flatnonzero(n_steps == n)
            got, fine = follow_line(
                self.robot.tcp_pose,
                q0[rows],
                delta[rows],
                self.lower,
                self.upper,
                p.cartesian_step,
                p.line_pos_tol,
                p.line_rot_tol,
                corrections=p.line_corrections,
                jac=self._jac,
            )
            for j, r in enumerate(rows):
                lines[r], ok[r] = got[j], fine[j]
        return lines, ok

    def _approach(self, oid: str, pairs: list[tuple[_Candidate, int]]) -> None:
        if not pairs:
            return
        q0 = np.stack([c.solutions[s] for c, s in pairs])
        lines, ok = self._lines(q0, np.stack([c.pregrasp[:3, 3] - c.pose[:3, 3] for c, _ in pairs]))
        idx = [i for i in range(len(pairs)) if ok[i]]
        free = self._certified([lines[i] for i in idx], allow_touch=oid)
        good = {i for i, f in zip(idx, free) if f}
        for i, (c, s) in enumerate(pairs):
            c.approach[s] = lines[i][::-1].copy() if i in good else None  # pre-grasp -> grasp

    def _lift(self, obj, pairs: list[tuple[_Candidate, int]]) -> None:
        if not pairs:
            return
        p = self.params
        q0 = np.stack([c.solutions[s] for c, s in pairs])
        lines, ok = self._lines(q0, np.tile([0.0, 0.0, p.lift_height], (len(pairs), 1)))
        from grnfactory.robots.certify import Segment, certify_segments

        for i, (c, s) in enumerate(pairs):
            c.lift[s] = None
            if not ok[i]:
                continue
            # The object may touch its support on the segments that start below the allowance.
            line = lines[i]
            low = self.robot.tcp_pose(line[:-1])[:, 2, 3] - c.pose[2, 3] < p.lift_support_allowance
            good = True
            for mask, ignore in ((low, (obj.id, obj.frame_id)), (~low, (obj.id,))):
                if mask.any() and good:
                    att = _attachment(obj, c.pose, ignore)
                    # the states of these segments once each (neighbours share one), then the
                    # segments with their endpoints known free
                    states = np.zeros(len(line), dtype=bool)
                    states[:-1] |= mask
                    states[1:] |= mask
                    if np.any(self.world.collides(line[states], allow_touch=obj.id, attached=att)):
                        good = False
                        break
                    v = certify_segments(
                        self.world,
                        line[:-1][mask],
                        line[1:][mask],
                        allow_touch=obj.id,
                        attached=att,
                        endpoints_checked=True,
                    )
                    good = bool(np.all(v == Segment.FREE))
            if good:
                c.lift[s] = line.copy()

    # --- the object ---------------------------------------------------------------------------
    def _stages_1_to_3(self, obj, rng: np.random.Generator, times: dict[str, float]) -> list[_Candidate]:
        """The candidates after stages 1-3 (outcome None: passed them; ``free``: their IK solutions)."""
        from grnfactory.robots.grasps import sample_grasps
        from grnfactory.robots.ik import solve_ik_batch

        p = self.params
        object_id = obj.id

        t = time.perf_counter()
        grasp_sets = sample_grasps(obj, self.robot)
        cands: list[_Candidate] = []
        for g in GRASP_TYPES:
            gs = grasp_sets[g]
            for i in range(len(gs.poses)):
                cands.append(_Candidate(g, i, np.asarray(gs.poses[i]), np.asarray(gs.pregrasp[i])))
        times["grasps"] += time.perf_counter() - t

        # 1. gripper alone along the approach (one batch)
        t = time.perf_counter()
        n_along = max(
            2,
            int(
                np.ceil(max(np.linalg.norm(c.pregrasp[:3, 3] - c.pose[:3, 3]) for c in cands) / p.gripper_approach_step)
            )
            + 1,
        )
        alphas = np.linspace(0.0, 1.0, n_along)
        tcp = np.empty((len(cands), n_along, 4, 4))
        for k, c in enumerate(cands):
            tcp[k] = c.pose
            tcp[k, :, :3, 3] = c.pose[:3, 3][None] + alphas[:, None] * (c.pregrasp[:3, 3] - c.pose[:3, 3])[None]
        per_pose = np.asarray(self.world.check_gripper(tcp.reshape(-1, 4, 4), allow_touch=object_id), bool)
        hits = np.asarray(per_pose.reshape(len(cands), n_along, -1).any(axis=1))
        for k, c in enumerate(cands):
            if hits[k].any():
                c.outcome = Outcome.EEF_OBSTRUCTED
                c.obstructors = tuple(self.ids[j] for j in np.flatnonzero(hits[k]))
        times["gripper"] += time.perf_counter() - t

        # 2. IK for every candidate, whatever its stage-1 outcome
        t = time.perf_counter()
        sols = solve_ik_batch(self.robot, np.stack([c.pose for c in cands]), max_solutions=p.max_ik)
        for c, q in zip(cands, sols):
            c.solutions = np.asarray(q, dtype=np.float64).reshape(-1, len(self.lower))
            if c.outcome is None and len(c.solutions) == 0:
                c.outcome = Outcome.NO_IK
        times["ik"] += time.perf_counter() - t

        # 3. full robot at every IK solution (one batch)
        t = time.perf_counter()
        live = [c for c in cands if c.outcome is None]
        if live:
            qs = np.concatenate([c.solutions for c in live])
            rep = self.world.check(qs, allow_touch=object_id)
            in_col = np.asarray(rep.in_collision, bool)
            objs = np.asarray(rep.objects, bool)
            k0 = 0
            for c in live:
                k = len(c.solutions)
                sl = slice(k0, k0 + k)
                k0 += k
                free = np.flatnonzero(~in_col[sl])
                if len(free):
                    d = np.linalg.norm(c.solutions[free] - self.home, axis=1)
                    c.free = [int(i) for i in free[np.argsort(d, kind="stable")]]
                    continue
                n_obj = objs[sl].sum(axis=1)
                best = int(np.argmin(n_obj))
                if n_obj[best] == 0:
                    c.outcome = Outcome.SELF_COLLISION
                else:
                    c.outcome = Outcome.ARM_COLLISION
                    c.obstructors = tuple(self.ids[j] for j in np.flatnonzero(objs[sl][best]))
        times["collision"] += time.perf_counter() - t
        return cands

    def _stages_1_to_4(self, obj, rng: np.random.Generator, times: dict[str, float]) -> list[_Candidate]:
        """The candidates with stage 4 decided for every one that passed stages 1-3 (``annotate``
        decides it lazily instead, in type order)."""
        cands = self._follow(obj, rng, times)
        for c in cands:
            self._decide_approach(c, obj, times)
        return cands

    def _follow(
        self, obj, rng: np.random.Generator, times: dict[str, float], firsts_only: bool = False
    ) -> list[_Candidate]:
        """Stages 1-3 and the fast follower of stage 4 (``approach``: its certified lines) for every
        candidate that passed stages 1-3, or (``firsts_only``: ``annotate``) for the first of each
        type only; :meth:`_decide_approach` runs it for the others when they are reached."""
        cands = self._stages_1_to_3(obj, rng, times)
        live = [c for c in cands if c.outcome is None]
        if firsts_only:
            firsts: dict[str, _Candidate] = {}
            for c in live:
                firsts.setdefault(c.grasp_type, c)
            live = list(firsts.values())
        self._follow_candidates(obj.id, live, times)
        # the complete search of the candidates the follower gave up on runs lazily, in type order
        # (:meth:`_decide_approach`): a type that stops planning never pays for it
        return cands

    def _follow_candidates(self, object_id: str, cands: list[_Candidate], times: dict[str, float]) -> None:
        """The follower's certified approach lines of candidates that passed stages 1-3, in rounds:
        nearest-home solution first, the next one only for those that failed; each round batched
        per waypoint count (:meth:`_approach`), so a line does not depend on its batch-mates."""
        p = self.params
        t = time.perf_counter()
        pending = [c for c in cands if not c.followed]
        for c in pending:
            c.followed = True
        for rnd in range(p.max_ik):
            pairs = [(c, c.free[rnd]) for c in pending if rnd < len(c.free)]
            self._approach(object_id, pairs)
            pending = [c for c, s in pairs if c.approach[s] is None]
            if not pending:
                break
        times["approach"] += time.perf_counter() - t

    def _decide_approach(self, c: _Candidate, obj, times: dict[str, float]) -> bool:
        """Stage 4 of a candidate that passed stages 1-3: True if it passes (the follower's
        certified approach, else the complete search's path); else its outcome is set (``approach``,
        ``approach_undecided``, ``lift_undecided`` or ``lift``)."""
        if c.outcome is not None:
            return False
        if not c.followed:
            self._follow_candidates(obj.id, [c], times)
        if any(v is not None for v in c.approach.values()) or c.straight is not None:
            return True
        # the follower gave up: no proof; the complete search decides
        t = time.perf_counter()
        c.straight = self.straight.search(obj, c.pose, c.pregrasp)
        times["approach"] += time.perf_counter() - t
        if c.straight.outcome is not Outcome.FEASIBLE:
            c.outcome = c.straight.outcome
        return c.outcome is None

    def annotate(self, object_id: str, rng: np.random.Generator) -> ObjectAnnotation:
        """All labels of one movable object (see the module docstring for the stages)."""
        p = self.params
        t_start = time.perf_counter()
        times = dict.fromkeys(STAGES, 0.0)
        self._plan_errors: list[str] = []
        obj = self.scene.get(object_id)
        col = {oid: i for i, oid in enumerate(self.ids)}
        cands = self._follow(obj, rng, times, firsts_only=True)

        # 6 first, batched, for the first approach-valid solution of each type's first live
        # candidate: usually the only ones that get planned
        t = time.perf_counter()
        firsts = []
        for g in GRASP_TYPES:
            c = next((c for c in cands if c.grasp_type == g and c.outcome is None), None)
            s = None if c is None else next((s for s in c.free if c.approach.get(s) is not None), None)
            if c is not None and s is not None:
                firsts.append((c, s))
        self._lift(obj, firsts)
        times["lift"] += time.perf_counter() - t

        # 5 (+ 6 where not yet done) per type, in candidate order, stopping after the first feasible;
        # the budget escalation only for a type that found none at the base budget
        home_ok = self.home_valid()
        for g in GRASP_TYPES:
            done = False
            timeouts = 0
            timed_out: list[_Candidate] = []  # every query timed out at the base budget (no ERROR)
            for c in (c for c in cands if c.grasp_type == g and c.outcome is None):
                if done or timeouts >= p.max_timeouts_per_type:
                    c.outcome = Outcome.NOT_PLANNED  # stage 4 onwards not computed (see the docstring)
                    continue
                if not self._decide_approach(c, obj, times):
                    continue
                c.outcome, all_timeouts = self._plan_candidate(c, obj, rng, home_ok, times)
                done = c.outcome is Outcome.FEASIBLE
                timeouts += c.outcome is Outcome.PLANNER_TIMEOUT
                if all_timeouts:
                    timed_out.append(c)
            if p.plan_escalation > 1.0 and not done:
                for c in timed_out:
                    c.outcome, _ = self._plan_candidate(c, obj, rng, home_ok, times, p.plan_escalation)
                    if c.outcome is Outcome.FEASIBLE:
                        break

        types = []
        for g in GRASP_TYPES:
            cs = [c for c in cands if c.grasp_type == g]
            counts = Counter(_decided(c).value for c in cs)
            obst = Counter(oid for c in cs for oid in c.obstructors)
            types.append(
                GraspTypeLabels(
                    grasp_type=g,
                    grasps_tried=len(cs),
                    outcomes=dict(counts),
                    no_ik_count=sum(int(len(c.solutions) == 0) for c in cs),
                    obstructors=tuple(sorted(obst.items(), key=lambda kv: (-kv[1], col.get(kv[0], 1 << 30), kv[0]))),
                )
            )
        types_t = tuple(types)
        chosen = next((c for c in cands if c.outcome is Outcome.FEASIBLE), None)
        return ObjectAnnotation(
            scene_id=self.scene.scene_id,
            object_id=object_id,
            split=self.scene.split,
            robot=self.robot.name,
            status=AnnotationStatus.OK,
            types=types_t,
            failing_stage=failing_stage_of(types_t),
            planning_time_s=time.perf_counter() - t_start,
            planner=p.planner,
            planner_budget_s=p.plan_budget_s,
            trajectory=None if chosen is None else chosen.trajectory,
            trajectory_grasp_type=None if chosen is None else chosen.grasp_type,
            trajectory_grasp_index=None if chosen is None else chosen.index,
            stage_times_s=times,
            error=plan_error_note(self._plan_errors),
        )

    def _straight_options(
        self, c: _Candidate, obj, times: dict[str, float]
    ) -> list[tuple[np.ndarray, np.ndarray]] | Outcome:
        """Certified straight motions (approach [S, dof] pre-grasp -> grasp, lift [S', dof]) of a
        candidate that passed stage 4, at most ``max_plans_per_candidate``, nearest-home IK solution
        first: the fast follower's first, else the complete search's. None found: the search's
        verdict (``lift``, ``lift_undecided``; an approach exists, so never ``approach``)."""
        p = self.params
        out: list[tuple[np.ndarray, np.ndarray]] = []
        for s in c.free:
            if len(out) >= p.max_plans_per_candidate:
                break
            if s not in c.approach:
                t = time.perf_counter()
                self._approach(obj.id, [(c, s)])
                times["approach"] += time.perf_counter() - t
            if c.approach[s] is None:
                continue
            if s not in c.lift:
                t = time.perf_counter()
                self._lift(obj, [(c, s)])
                times["lift"] += time.perf_counter() - t
            a, lf = c.approach[s], c.lift[s]
            if a is not None and lf is not None:
                out.append((a, lf))
        if out:
            return out
        if c.straight is None:
            t = time.perf_counter()
            seeds = tuple(v for v in c.approach.values() if v is not None)
            c.straight = self.straight.search(obj, c.pose, c.pregrasp, seeds=seeds)
            times["lift"] += time.perf_counter() - t
        r = c.straight
        if r.outcome is Outcome.FEASIBLE:
            assert r.approach is not None and r.lift is not None
            return [(r.approach, r.lift)]
        if r.outcome in (Outcome.APPROACH, Outcome.APPROACH_UNDECIDED):
            return Outcome.LIFT_UNDECIDED  # cannot happen with seeds; never a false proof
        return r.outcome

    def _plan_candidate(
        self, c: _Candidate, obj, rng: np.random.Generator, home_ok: bool, times: dict[str, float], scale: float = 1.0
    ) -> tuple[Outcome, bool]:
        """Stage 5 (home -> the pre-grasp state of a certified straight motion) of one candidate
        that passed stage 4, with the budget (seconds and BiTRRT iterations) times ``scale``:
        (its outcome, whether every query timed out). A found transit path counts only once
        certified (robots.certify); one that is not is re-planned once, then the query is undecided."""
        from grnfactory.robots.certify import Segment, certify_path

        p = self.params
        options = self._straight_options(c, obj, times)
        if isinstance(options, Outcome):
            return options, False
        if not home_ok:
            return Outcome.MOTION_PLANNING, False  # home in collision: no plan from home exists
        statuses: list[PlanStatus] = []
        for approach, lift in options:
            for _attempt in range(2):
                t = time.perf_counter()
                r = plan(
                    self.home,
                    approach[0],
                    self.lower,
                    self.upper,
                    self._valid,
                    p.plan_resolution,
                    p.plan_budget_s * scale,
                    rng,
                    p.planner,
                    dense_resolution=p.dense_resolution,
                    config=_bitrrt_config(p, scale),
                )
                certified = r.status is not PlanStatus.FEASIBLE or (
                    r.path is not None and certify_path(self.world, r.path) is Segment.FREE
                )
                times["planning"] += time.perf_counter() - t
                statuses.append(r.status)
                if not certified:
                    continue  # a path that is not certified between its states: re-plan
                if r.status is PlanStatus.ERROR:  # undecided like a timeout, but named in the row's `error`
                    self._plan_errors.append(f"{c.grasp_type} grasp {c.index}: {r.message or 'planner error'}")
                if r.status is PlanStatus.FEASIBLE and r.path is not None:
                    c.trajectory = np.concatenate([r.path, approach[1:], lift[1:]], axis=0)
                    return Outcome.FEASIBLE, False
                break
        # sampling planners never prove infeasibility (PlanStatus.INFEASIBLE is never returned)
        return Outcome.PLANNER_TIMEOUT, all(st is PlanStatus.TIMEOUT for st in statuses)

    def pick_queries(self, object_id: str, rng: np.random.Generator) -> list[tuple[str, np.ndarray]]:
        """(grasp type, pre-grasp configuration [dof]) of the first candidate of each type that passes
        stages 1-4: the home -> pre-grasp planning queries a pick of this object asks (benchmarks)."""
        cands = self._follow(self.scene.get(object_id), rng, dict.fromkeys(STAGES, 0.0))
        out = []
        obj = self.scene.get(object_id)
        times = dict.fromkeys(STAGES, 0.0)
        for g in GRASP_TYPES:
            c = next((c for c in cands if c.grasp_type == g and self._decide_approach(c, obj, times)), None)
            if c is None:
                continue
            first = next((a for a in (c.approach.get(s) for s in c.free) if a is not None), None)
            if first is not None:
                out.append((g, first[0].copy()))
            elif c.straight is not None and c.straight.approach is not None:
                out.append((g, c.straight.approach[0].copy()))
        return out


def _decided(c: _Candidate) -> Outcome:
    """The outcome of a candidate after every stage ran (each candidate ends with exactly one)."""
    if c.outcome is None:
        raise AssertionError(f"{c.grasp_type} candidate {c.index} has no outcome")
    return c.outcome


def plan_error_note(errors: list[str]) -> str | None:
    """The ``error`` text of an ok row some of whose planning queries ended in PlanStatus.ERROR
    (those count as planner_timeout: undecided, never a proof); None when there was none."""
    if not errors:
        return None
    return (
        f"{len(errors)} planning quer{'y' if len(errors) == 1 else 'ies'} ended in a planner ERROR (counted as planner_timeout): "
        + "; ".join(errors[:3])
    )


def _bitrrt_config(p: AnnotateParams, scale: float = 1.0):
    """BiTRRT settings of a query; ``scale`` multiplies the iteration cap (planner escalation)."""
    from grnfactory.planning import BiTRRTConfig

    return BiTRRTConfig(range=p.plan_range, max_iterations=int(round(p.plan_max_iterations * scale)))


def error_annotation(
    scene: Scene, object_id: str, robot_name: str, params: AnnotateParams, message: str
) -> ObjectAnnotation:
    """The row stored for an object whose annotation raised (after one retry)."""
    return ObjectAnnotation(
        scene_id=scene.scene_id,
        object_id=object_id,
        split=scene.split,
        robot=robot_name,
        status=AnnotationStatus.ERROR,
        failing_stage="error",
        planner=params.planner,
        planner_budget_s=params.plan_budget_s,
        error=message or "error",
    )


def annotate_object(
    scene: Scene, object_id: str, robot, params: AnnotateParams, rng: np.random.Generator
) -> ObjectAnnotation:
    """Labels of one movable object (builds the scene's CollisionWorld; use ObjectAnnotator for many)."""
    return ObjectAnnotator(robot, scene, params).annotate(object_id, rng)
