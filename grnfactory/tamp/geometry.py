"""The geometric planner of the TAMP layer: picks (the annotator's pipeline), places and carries.

- **Pick**: :class:`grnfactory.annotate.pipeline.ObjectAnnotator` on the current state; its feasible
  trajectory (home -> pre-grasp -> grasp -> lift) and its labels (per-type feasibility, IK counts,
  obstructors) are both used: the labels feed back into the GRN planner when a pick fails.
- **Place** (paper §3: the reversed pick at the placement pose): free placement poses come from the
  shared place sampler (:mod:`grnfactory.tamp.placement`: the pick pose turned about the arm's pan
  axis, clearest first); the object is moved there and the pick stages are run for the grasp the
  robot holds it with — IK at that grasp pose (the pick's grasp configuration with the pan joint
  turned, when FK confirms it, then the IK solver's solutions), the full robot with the object attached, the straight lift
  line with the object attached, the straight retreat to the pre-grasp pose, a motion plan pre-grasp
  -> home — and the result is reversed. The annotator picks its own grasp, so it cannot be reused
  here: a place must keep the grasp of its pick (no regrasp). A motion plan with the object attached
  (the carry) joins the pick's lift end to the placement's lift start.

Every pick and every placement attempt counts as one geometric-planner call.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from grnfactory.annotate.params import AnnotateParams, default_params
from grnfactory.errors import GrnFactoryError
from grnfactory.labels import ObjectAnnotation
from grnfactory.scene import Pose, Scene
from grnfactory.tamp.placement import pan_axis, ring_placements, uniform_placements
from grnfactory.tamp.problems import Problem, Region


@dataclass
class Step:
    """One pick or place (plan file step). trajectory [T, dof]; segments: (name, start, end) index
    ranges of the trajectory, inclusive, used by the replay."""

    action: str
    object: str
    robot: str
    grasp_type: str
    grasp_index: int
    object_pose: tuple[float, float, float, float]
    support: str
    trajectory: np.ndarray
    segments: list[tuple[str, int, int]] = field(default_factory=list)


@dataclass(frozen=True)
class CallRecord:
    """One geometric-planner call: ``kind`` pick or place, the object and arm, the verdict
    (``feasible``), its CPU time (s), the grasp type (a feasible pick's trajectory type, or the held
    type of a place), the failing stage (labels' ``failing_stage`` of a pick; ``place`` for a failed
    placement, ``none`` when feasible) and the objects involved (a pick's obstructors over all its
    types; a place's support)."""

    kind: str
    object: str
    robot: str
    feasible: bool
    time_s: float
    grasp_type: str
    failing_stage: str
    objects: tuple[str, ...]

    def to_dict(self) -> dict:
        return {"kind": self.kind, "object": self.object, "robot": self.robot, "feasible": self.feasible,
                "time_s": round(self.time_s, 4), "grasp_type": self.grasp_type,
                "failing_stage": self.failing_stage, "objects": list(self.objects)}  # fmt: skip


def move_object(scene: Scene, oid: str, pose: Pose, support: str) -> Scene:
    """``scene`` with ``oid`` at absolute ``pose`` on ``support`` (nothing stands on a movable box here)."""
    sup = scene.get(support)
    objs = tuple(
        replace(o, abs_pose=pose, pose=sup.abs_pose.relative(pose), frame_id=support) if o.id == oid else o
        for o in scene.objects
    )
    return replace(scene, objects=objs)


def without(scene: Scene, oid: str) -> Scene:
    """``scene`` without object ``oid`` (for collision worlds only: ids are no longer contiguous)."""
    return replace(scene, objects=tuple(o for o in scene.objects if o.id != oid))


class GeometricPlanner:
    """Pick and place checks on a problem's robots, with call counters.

    Attributes:
        calls: geometric-planner calls so far (picks + placement attempts).
        place_tries: placement poses tried per place.
        time_s: CPU time spent in those calls (s, this process).
        log: one record per call (:class:`CallRecord`), in call order.
    """

    def __init__(self, problem: Problem, place_tries: int = 6, params: dict[str, AnnotateParams] | None = None):
        from grnfactory.robots import get_robot

        self.problem = problem
        self.robots = {r: get_robot(r) for r in problem.robots}
        self.params = params or {r: default_params(r) for r in problem.robots}
        self.place_tries = place_tries
        self.calls = 0
        self.time_s = 0.0
        self.log: list[CallRecord] = []

    def pick(self, scene: Scene, robot: str, oid: str, rng: np.random.Generator) -> ObjectAnnotation:
        """The annotator's labels and trajectory for picking ``oid`` with ``robot`` in ``scene``."""
        from grnfactory.annotate.pipeline import ObjectAnnotator, error_annotation

        t = time.process_time()
        self.calls += 1
        try:
            a = ObjectAnnotator(self.robots[robot], scene, self.params[robot]).annotate(oid, rng)
        except (OverflowError, FloatingPointError, ZeroDivisionError) as exc:  # a backend's arithmetic error
            a = error_annotation(scene, oid, robot, self.params[robot], f"{type(exc).__name__}: {exc}")
        dt = time.process_time() - t
        self.time_s += dt
        hit = sorted({ob for tl in a.types for ob, _ in tl.obstructors})
        self.log.append(CallRecord("pick", oid, robot, a.action_feasible, dt, a.trajectory_grasp_type or "",
                                   a.failing_stage, tuple(hit)))  # fmt: skip
        return a

    def pick_step(self, scene: Scene, robot: str, a: ObjectAnnotation) -> Step:
        """The plan step of a feasible pick annotation (segments found by FK, as verify does)."""
        from grnfactory.robots.grasps import sample_grasps

        o = scene.get(a.object_id)
        if a.trajectory is None or a.trajectory_grasp_type is None or a.trajectory_grasp_index is None:
            raise GrnFactoryError(f"{a.object_id}: pick_step needs a feasible annotation")
        gs = sample_grasps(o, self.robots[robot])[a.trajectory_grasp_type]
        traj = np.asarray(a.trajectory, dtype=np.float64)
        ig, ip = _grasp_indices(self.robots[robot], traj, gs.poses[a.trajectory_grasp_index],
                                gs.pregrasp[a.trajectory_grasp_index])  # fmt: skip
        return Step(
            "pick",
            a.object_id,
            robot,
            str(a.trajectory_grasp_type),
            int(a.trajectory_grasp_index or 0),
            o.abs_pose.as_tuple(),
            o.frame_id,
            traj,
            [("transit", 0, ip), ("approach", ip, ig), ("lift", ig, len(traj) - 1)],
        )

    def placements(
        self, scene: Scene, pick: Step, regions: tuple[Region, ...], rng: np.random.Generator
    ) -> list[tuple[Pose, str]]:
        """Up to ``place_tries`` placement poses (and supports) for the object of ``pick``: the shared
        sampler's ring candidates (pan angle within the joint limits from the pick's grasp
        configuration), topped up with uniform samples."""
        j, cx, cy = pan_axis(pick.robot)
        robot = self.robots[pick.robot]
        qj = float(pick.trajectory[_segment(pick, "approach")[1], j])
        span = (max(float(robot.lower[j]) - qj, -np.pi), min(float(robot.upper[j]) - qj, np.pi))
        from grnfactory.robots.grasps import sample_grasps

        z = np.asarray(sample_grasps(scene.get(pick.object), robot)[pick.grasp_type].poses[pick.grasp_index])[:2, 2]
        approach = None if np.linalg.norm(z) < 0.5 else (float(z[0]), float(z[1]))  # None: from above
        out = ring_placements(scene, pick.object, regions, (cx, cy), span, self.place_tries, approach)
        if len(out) < self.place_tries:
            out += uniform_placements(scene, pick.object, regions, rng, self.place_tries - len(out), pick.grasp_type)
        return out

    def place(
        self, scene: Scene, pick: Step, regions: tuple[Region, ...], rng: np.random.Generator
    ) -> tuple[Step, Scene] | None:
        """Place the object of ``pick`` (held since then) in one of ``regions``; (step, new state) or
        None. Each placement pose tried is one geometric-planner call."""
        for pose, support in self.placements(scene, pick, regions, rng):
            t = time.process_time()
            self.calls += 1
            res = self._place_at(scene, pick, pose, support, rng)
            dt = time.process_time() - t
            self.time_s += dt
            self.log.append(CallRecord("place", pick.object, pick.robot, res is not None, dt, pick.grasp_type,
                                       "none" if res is not None else "place", (support,)))  # fmt: skip
            if res is not None:
                return res
        return None

    @staticmethod
    def _certified(w_new, w_carry, transit, carry, lift, back, att, oid, support, grasp_z, p) -> bool:  # noqa: ANN001
        """Every joint segment of the place's motions certified collision-free between its states
        (labels.md "Between checked states", robots.certify), under the rules of each motion: the
        carry with the object held, the lowering with its new support allowed in the last
        ``lift_support_allowance``, the retreat with the fingers touching it, the transit home."""
        from grnfactory.robots.certify import certify_segments

        tcp_z = w_new.robot.tcp_pose(lift[:-1])[:, 2, 3] - grasp_z
        near = tcp_z < p.lift_support_allowance
        checks = [
            certify_segments(w_carry, carry[:-1], carry[1:], attached=att((oid,))),
            certify_segments(w_new, transit[:-1], transit[1:]),
            certify_segments(w_new, back[:-1], back[1:], allow_touch=oid),
        ]
        for mask, ignore in ((near, (oid, support)), (~near, (oid,))):
            if mask.any():
                checks.append(
                    certify_segments(w_new, lift[:-1][mask], lift[1:][mask], allow_touch=oid, attached=att(ignore))
                )
        return all(_all_free(c) for c in checks)

    def _place_at(
        self, scene: Scene, pick: Step, pose: Pose, support: str, rng: np.random.Generator
    ) -> tuple[Step, Scene] | None:
        from grnfactory.annotate.motion import analytic_jacobian, follow_line
        from grnfactory.planning import densify
        from grnfactory.robots.collision import Attachment, CollisionWorld
        from grnfactory.robots.grasps import object_pose_matrix, sample_grasps
        from grnfactory.robots.ik import solve_ik

        robot, p = self.robots[pick.robot], self.params[pick.robot]
        lo, hi = np.asarray(robot.lower), np.asarray(robot.upper)
        oid = pick.object
        new = move_object(scene, oid, pose, support)
        obj = new.get(oid)
        gs = sample_grasps(obj, robot)[pick.grasp_type]
        T, pre = np.asarray(gs.poses[pick.grasp_index]), np.asarray(gs.pregrasp[pick.grasp_index])
        box_in_tcp = np.linalg.inv(T) @ object_pose_matrix(obj)
        half = np.asarray(obj.dimensions) / 2

        def att(ignore: tuple[str, ...]) -> Attachment:
            return Attachment(tcp_T_box=box_in_tcp, half_extents=half, ignore=ignore)

        w_new = CollisionWorld(robot, new)
        w_carry = CollisionWorld(robot, without(scene, oid))
        q_from = pick.trajectory[-1]
        sols = np.asarray(solve_ik(robot, T, max_solutions=p.max_ik), dtype=np.float64).reshape(-1, len(lo))
        sols = sols[np.argsort(np.linalg.norm(sols - q_from, axis=1), kind="stable")]
        turned = _turned_grasp(robot, pick, pose, T)
        if turned is not None:
            sols = np.concatenate([turned[None], sols])
        if not len(sols):
            return None
        ok = ~np.asarray(w_new.collides(sols, attached=att((oid, support)), allow_touch=oid), bool)
        jac = analytic_jacobian(robot)
        for q in sols[ok][:2]:
            lift, lok = follow_line(robot.tcp_pose, q[None], np.array([0.0, 0.0, p.lift_height]), lo, hi,
                                    p.cartesian_step, p.line_pos_tol, p.line_rot_tol, p.line_corrections, jac=jac)  # fmt: skip
            back, bok = follow_line(robot.tcp_pose, q[None], pre[:3, 3] - T[:3, 3], lo, hi, p.cartesian_step,
                                    p.line_pos_tol, p.line_rot_tol, p.line_corrections, jac=jac)  # fmt: skip
            if not (lok[0] and bok[0]):
                continue
            lift, back = lift[0], back[0]
            dl = densify(lift, p.dense_resolution)
            rise = robot.tcp_pose(dl)[:, 2, 3] - T[2, 3]
            near = rise < p.lift_support_allowance
            bad = np.asarray(w_new.collides(dl[~near], attached=att((oid,)), allow_touch=oid), bool).any()
            bad |= bool(near.any()) and bool(
                np.asarray(w_new.collides(dl[near], attached=att((oid, support)), allow_touch=oid), bool).any()
            )
            if bad or np.asarray(w_new.collides(densify(back, p.dense_resolution), allow_touch=oid), bool).any():
                continue
            cfg = _bitrrt_config(p)

            def valid_new(qs: np.ndarray) -> np.ndarray:
                return ~np.asarray(w_new.collides(np.atleast_2d(qs)), dtype=bool)

            def valid_carry(qs: np.ndarray) -> np.ndarray:
                return ~np.asarray(w_carry.collides(np.atleast_2d(qs), attached=att((oid,))), dtype=bool)

            home = np.asarray(robot.home, dtype=np.float64)
            transit = _direct_or_plan(back[-1], home, lo, hi, valid_new, p, rng, cfg)
            if transit is None:
                continue
            carry = _direct_or_plan(q_from, lift[-1], lo, hi, valid_carry, p, rng, cfg)
            if carry is None:
                continue
            if not self._certified(w_new, w_carry, transit, carry, lift, back, att, oid, support, T[2, 3], p):
                continue
            down = lift[::-1]
            traj = np.concatenate([carry, down[1:], back[1:], transit[1:]])
            a, b, c = len(carry) - 1, len(carry) - 1 + len(down) - 1, len(carry) - 1 + len(down) - 1 + len(back) - 1
            segs = [("carry", 0, a), ("lower", a, b), ("retreat", b, c), ("transit", c, len(traj) - 1)]
            step = Step(
                "place", oid, pick.robot, pick.grasp_type, pick.grasp_index, pose.as_tuple(), support, traj, segs
            )
            return step, new
        return None


def _segment(step: Step, name: str) -> tuple[int, int]:
    """(start, end) trajectory indices of segment ``name`` of ``step``."""
    for n, a, b in step.segments:
        if n == name:
            return a, b
    raise GrnFactoryError(f"{step.action} of {step.object}: no {name!r} segment")


def _turned_grasp(robot, pick: Step, pose: Pose, T: np.ndarray) -> np.ndarray | None:
    """The pick's grasp configuration with the pan joint turned by the placement's yaw change, when
    it is within the joint limits and FK puts the TCP on ``T`` (1 mm, 0.5 deg); else None."""
    from grnfactory.annotate.motion import pose_error

    j = pan_axis(pick.robot)[0]
    q = np.array(pick.trajectory[_segment(pick, "approach")[1]], dtype=np.float64)
    q[j] += float(np.angle(np.exp(1j * (pose.yaw - pick.object_pose[3]))))
    if not bool(robot.in_limits(q[None])[0]):
        return None
    e = pose_error(T[None], robot.tcp_pose(q[None]))[0]
    if np.linalg.norm(e[:3]) > 1e-3 or np.linalg.norm(e[3:]) > np.radians(0.5):
        return None
    return q


def _all_free(verdicts: np.ndarray) -> bool:
    from grnfactory.robots.certify import Segment

    return bool(np.all(np.asarray(verdicts) == Segment.FREE))


def _grasp_indices(robot, traj: np.ndarray, grasp: np.ndarray, pre: np.ndarray) -> tuple[int, int]:
    """(index of the first configuration at the grasp pose, last one before it at the pre-grasp pose)."""
    from grnfactory.annotate.motion import pose_error

    tcp = robot.tcp_pose(traj)

    def close(target: np.ndarray, poses: np.ndarray) -> np.ndarray:
        e = pose_error(np.broadcast_to(target, poses.shape), poses)
        return (np.linalg.norm(e[..., :3], axis=-1) <= 1e-3) & (np.linalg.norm(e[..., 3:], axis=-1) <= np.radians(0.5))

    at_g = np.flatnonzero(close(np.asarray(grasp), tcp))
    ig = int(at_g[0]) if len(at_g) else len(traj) - 1
    at_p = np.flatnonzero(close(np.asarray(pre), tcp[: ig + 1]))
    return ig, int(at_p[-1]) if len(at_p) else 0


def _direct_or_plan(start, goal, lo, hi, valid, p: AnnotateParams, rng: np.random.Generator, cfg):
    """[T, dof] joint path start -> goal of a place query, or None (no path found: never a proof).

    The straight joint-space edge first (kept when every state on it at ``dense_resolution`` is
    valid; returned at ``plan_resolution`` waypoints, which the caller certifies like any path): a
    placement on the pick's ring is reached by turning the pan joint, so the edge often is the path.
    Otherwise ``planning.plan``; None also when its backend raised an arithmetic error (seen: an
    OverflowError in BiTRRT's transition test)."""
    from grnfactory.planning import PlanStatus, densify, plan

    start, goal = np.asarray(start, dtype=np.float64), np.asarray(goal, dtype=np.float64)
    edge = np.stack([start, goal])
    if bool(np.all(valid(densify(edge, p.dense_resolution)))):
        return densify(edge, p.plan_resolution)
    try:
        r = plan(start, goal, lo, hi, valid, p.plan_resolution, p.plan_budget_s, rng, p.planner,
                 dense_resolution=p.dense_resolution, config=cfg)  # fmt: skip
    except (OverflowError, FloatingPointError, ZeroDivisionError):
        return None
    return r.path if r.status is PlanStatus.FEASIBLE and r.path is not None else None


def _bitrrt_config(p: AnnotateParams):
    from grnfactory.planning import BiTRRTConfig

    return BiTRRTConfig(range=p.plan_range, max_iterations=p.plan_max_iterations)
