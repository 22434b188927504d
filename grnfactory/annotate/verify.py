"""``verify_labels``: independent re-checks of stored labels (labels.md "What verification checks").

For each sampled object row:

- feasible: its trajectory is replayed densely (per-joint step <= REPLAY_RESOLUTION, 0.001 rad)
  against the EXACT mesh checker (robots.exact.ExactChecker), in three segments found by FK:
  transit (home -> pre-grasp, nothing may touch), approach (pre-grasp -> grasp, fingers may touch
  the target), lift (object attached, its support allowed during the first
  ``lift_support_allowance``), and every joint segment of it must be certified collision-free
  between its states (robots.certify, the same rules; labels.md "Between checked states"); it must
  start at home, stay within joint limits, and its grasp configuration must put the TCP on the
  stored grasp pose (<= 1 mm, <= 0.5 deg);
- approach / lift: the candidates that pass stages 1-3 (recomputed) are searched again by the
  complete straight-path search (annotate.straight), run for every one of them whatever the fast
  follower does, through the IK states only (the rigid-part shortcut off) and with 4x the
  annotator's check budget (the approach-only depth-first step keeps its own, so it ends where the
  annotator's did); per type, the stored ``approach`` count must not exceed the candidates it proves
  ``approach``, and ``approach`` + ``lift`` not those it proves ``approach`` or ``lift``;
- IK: every candidate the annotator's exhaustive search leaves unsolved is re-solved by an
  independent search (:func:`exhaustive_ik_solved`: our closed forms at
  EXHAUSTIVE_CLOSED_FORM_SAMPLES random free-parameter values and the analytic libraries at
  EXHAUSTIVE_FREE_SAMPLES, where the target is not provably out of reach, then
  damped-least-squares restarts on the robot's own FK from random in-limit configurations); the
  number of candidates without a solution must equal the stored ``no_ik_count`` of each type;
- stage 1: every object the fast checker names at stage 1 must also intersect the gripper under
  the exact checker at one of the same TCP poses.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from grnfactory.annotate.motion import pose_error
from grnfactory.annotate.params import AnnotateParams
from grnfactory.annotate.pipeline import ObjectAnnotator
from grnfactory.annotate.worker import task_rng
from grnfactory.labels import GRASP_TYPES, AnnotationStatus, ObjectAnnotation
from grnfactory.planning import JOINT_LIMIT_TOL, densify
from grnfactory.scene import Scene

REPLAY_RESOLUTION = 0.001
#: exhaustive IK: random free-parameter draws per target on top of the grid for the libraries
#: (geofik q7; pr2-ikfast (torso, upper_arm_roll)), then damped-least-squares restarts from random
#: in-limit configurations
EXHAUSTIVE_FREE_SAMPLES = {"geofik": 1024, "ikfast": 400}
#: random free-parameter draws of our closed-form IK (cheap, batched) per target
EXHAUSTIVE_CLOSED_FORM_SAMPLES = 4096
DLS_RESTARTS = 48
DLS_ITERATIONS = 150
DLS_DAMPING = 0.05
DLS_MAX_STEP = 0.2  # rad or m per joint per iteration
POS_TOL, ROT_TOL = 1e-3, np.radians(0.5)


@dataclass(frozen=True)
class Disagreement:
    scene_id: str
    object_id: str
    check: str  # "trajectory", "grasp_pose", "ik", "obstructor", "straight"
    message: str

    def __str__(self) -> str:
        return f"{self.scene_id}/{self.object_id} [{self.check}] {self.message}"


def _pose_close(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    e = pose_error(a, b)
    return (np.linalg.norm(e[..., :3], axis=-1) <= POS_TOL) & (np.linalg.norm(e[..., 3:], axis=-1) <= ROT_TOL)


def dls_ik(
    robot, targets: np.ndarray, rng: np.random.Generator, restarts: int = DLS_RESTARTS, iterations: int = DLS_ITERATIONS
) -> np.ndarray:
    """Numerical IK independent of the analytic libraries: damped least squares on the robot's own
    FK / Jacobian from ``restarts`` random in-limit starts per target, clipped to the joint limits.

    targets: [N,4,4] TCP poses. Returns [N] bool: some restart converged to an in-limit solution
    that passes ``robots.ik.verify_solutions`` (<= 1 mm, <= 0.5 deg).
    """
    from grnfactory.annotate.motion import analytic_jacobian
    from grnfactory.robots.ik import verify_solutions

    targets = np.asarray(targets, dtype=np.float64)
    n = len(targets)
    if n == 0:
        return np.zeros(0, dtype=bool)
    lo, hi = np.asarray(robot.lower, dtype=np.float64), np.asarray(robot.upper, dtype=np.float64)
    jac = analytic_jacobian(robot)
    tgt = np.repeat(targets, restarts, axis=0)  # [N*R,4,4]
    q = rng.uniform(lo, hi, size=(len(tgt), len(lo)))
    eye = np.eye(6)[None]
    for _ in range(iterations):
        pose, j = jac(q)
        err = pose_error(tgt, pose)
        jjt = j @ np.swapaxes(j, 1, 2) + DLS_DAMPING**2 * eye
        dq = np.einsum("mji,mj->mi", j, np.linalg.solve(jjt, err[..., None])[..., 0])
        q = np.clip(q + np.clip(dq, -DLS_MAX_STEP, DLS_MAX_STEP), lo, hi)
    ok = np.zeros(n, dtype=bool)
    for i in range(n):
        ok[i] = verify_solutions(robot, q[i * restarts : (i + 1) * restarts], targets[i]).any()
    return ok


def exhaustive_ik_solved(robot, targets: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """[N] bool: target [N,4,4] has an in-limit, FK-verified IK solution under a search that is
    independent of the annotator's (its own random free-parameter draws, the analytic libraries
    instead of our closed forms, no reach proof trusted):

    1. targets not out of reach: the libraries (geofikpy / pr2-ikfast) at the coarse grid plus
       EXHAUSTIVE_FREE_SAMPLES random free values, and our closed forms at
       EXHAUSTIVE_CLOSED_FORM_SAMPLES random free values (the same draws for all targets);
    2. every target still unsolved: :func:`dls_ik` (random in-limit restarts on our own FK).
    """
    from grnfactory.robots.ik import free_parameters, library_raw_solutions, raw_solutions_batch, reach_excluded

    targets = np.asarray(targets, dtype=np.float64).reshape(-1, 4, 4)
    ok = np.zeros(len(targets), dtype=bool)
    if len(targets) == 0:
        return ok
    near = np.flatnonzero(~reach_excluded(robot, targets))
    if len(near):
        n_free = EXHAUSTIVE_FREE_SAMPLES["geofik" if robot.ik_backend == "geofik" else "ikfast"]
        lib_free = free_parameters(robot, rng, n_free)
        ours_free = free_parameters(robot, rng, EXHAUSTIVE_CLOSED_FORM_SAMPLES)
        for i, s in zip(near, raw_solutions_batch(robot, targets[near], ours_free), strict=True):
            ok[i] = len(s) > 0
        for i in near[~ok[near]]:
            ok[i] = len(library_raw_solutions(robot, targets[i], lib_free)) > 0
    if (~ok).any():
        ok[~ok] = dls_ik(robot, targets[~ok], rng)
    return ok


class LabelVerifier:
    """Re-checks the rows of one scene with the exact checker and exhaustive IK."""

    def __init__(self, robot, scene: Scene, params: AnnotateParams) -> None:
        from grnfactory.robots.collision import CollisionWorld
        from grnfactory.robots.exact import ExactChecker

        self.robot, self.scene, self.params = robot, scene, params
        self.exact = ExactChecker(robot, scene)
        self.fast = CollisionWorld(robot, scene)
        self.ids = tuple(self.fast.object_ids)
        self._annotator: ObjectAnnotator | None = None  # built on first use (straight-path re-check)

    def verify(self, a: ObjectAnnotation) -> list[Disagreement]:
        from grnfactory.robots.grasps import sample_grasps

        obj = self.scene.get(a.object_id)
        grasps = sample_grasps(obj, self.robot)
        out: list[Disagreement] = []
        out += self._ik(a, grasps)
        out += self._stage1(a, obj, grasps)
        out += self._straight(a, obj)
        if a.action_feasible:
            out += self._trajectory(a, obj, grasps)
        return out

    def _d(self, a: ObjectAnnotation, check: str, msg: str) -> Disagreement:
        return Disagreement(a.scene_id, a.object_id, check, msg)

    def _ik(self, a: ObjectAnnotation, grasps) -> list[Disagreement]:
        # The annotator's grid first (cheap); only its unsolved candidates get the exhaustive search.
        from grnfactory.robots.ik import solve_ik

        rng = np.random.default_rng(
            [7919, *task_rng(self.robot.name, a.split, a.scene_id, a.object_id).integers(0, 2**31, 2)]
        )
        out = []
        for g in GRASP_TYPES:
            poses = np.asarray(grasps[g].poses)
            solved = np.array([len(solve_ik(self.robot, p, max_solutions=1)) > 0 for p in poses], dtype=bool)
            if (~solved).any():
                solved[~solved] = exhaustive_ik_solved(self.robot, poses[~solved], rng)
            t = a.type_labels(g)
            n_no = int((~solved).sum())
            if t.grasps_tried != len(solved):
                out.append(self._d(a, "ik", f"{g}: {t.grasps_tried} grasps stored, the sampler gives {len(solved)}"))
            elif n_no != t.no_ik_count:
                out.append(
                    self._d(a, "ik", f"{g}: no_ik_count {t.no_ik_count} stored, exhaustive IK leaves {n_no} unsolved")
                )
        return out

    def _straight(self, a: ObjectAnnotation, obj) -> list[Disagreement]:
        from grnfactory.annotate.pipeline import STAGES
        from grnfactory.labels import Outcome

        wanted = [
            g for g in GRASP_TYPES if a.type_labels(g).count(Outcome.APPROACH) or a.type_labels(g).count(Outcome.LIFT)
        ]
        if not wanted:
            return []
        if self._annotator is None:
            self._annotator = ObjectAnnotator(self.robot, self.scene, self.params, world=self.fast)
            # through the IK states only: the annotator's rigid-part shortcut is what this re-checks
            # (with 4x the check budget: a proof the shortcut found cheaply may take the states more)
            from grnfactory.annotate.straight import DFS_CHECKS, MAX_CHECKS

            self._annotator.straight.rigid_check = False
            self._annotator.straight.max_checks = 4 * MAX_CHECKS
            self._annotator.straight.dfs_checks = 4 * DFS_CHECKS
        ann = self._annotator
        cands = ann._stages_1_to_3(obj, np.random.default_rng(0), dict.fromkeys(STAGES, 0.0))
        out = []
        for g in wanted:
            verdicts = [
                ann.straight.search(obj, c.pose, c.pregrasp).outcome
                for c in cands
                if c.grasp_type == g and c.outcome is None
            ]
            n_app = sum(v is Outcome.APPROACH for v in verdicts)
            n_blocked = n_app + sum(v is Outcome.LIFT for v in verdicts)
            t = a.type_labels(g)
            if t.count(Outcome.APPROACH) > n_app or t.count(Outcome.APPROACH) + t.count(Outcome.LIFT) > n_blocked:
                out.append(
                    self._d(
                        a,
                        "straight",
                        f"{g}: approach {t.count(Outcome.APPROACH)} / lift {t.count(Outcome.LIFT)} stored, the complete "
                        f"straight-path search proves approach for {n_app} and approach or lift for {n_blocked} "
                        f"of {len(verdicts)} candidates past stage 3",
                    )
                )
        return out

    def _stage1(self, a: ObjectAnnotation, obj, grasps) -> list[Disagreement]:
        step = self.params.gripper_approach_step
        out = []
        for g in GRASP_TYPES:
            gs = grasps[g]
            for i in range(len(gs.poses)):
                pose, pre = np.asarray(gs.poses[i]), np.asarray(gs.pregrasp[i])
                n = max(2, int(np.ceil(np.linalg.norm(pre[:3, 3] - pose[:3, 3]) / step)) + 1)
                tcp = np.repeat(pose[None], n, axis=0)
                tcp[:, :3, 3] = pose[:3, 3] + np.linspace(0, 1, n)[:, None] * (pre[:3, 3] - pose[:3, 3])
                fast = np.asarray(self.fast.check_gripper(tcp, allow_touch=obj.id), bool)
                if not fast.any():
                    continue
                exact = np.asarray(self.exact.check_gripper(tcp, allow_touch=obj.id), bool)
                for j in np.flatnonzero(fast.any(axis=0)):
                    if not exact[:, j].any():
                        out.append(
                            self._d(
                                a,
                                "obstructor",
                                f"{g} grasp {i}: {self.ids[j]} named at stage 1 but the exact checker finds no contact",
                            )
                        )
            stored = dict(a.type_labels(g).obstructors)
            for oid in stored:
                if oid not in self.ids:
                    out.append(self._d(a, "obstructor", f"{g}: obstructor {oid!r} is not a scene object"))
        return out

    def _certified(self, a: ObjectAnnotation, name: str, qa: np.ndarray, qb: np.ndarray, **kw) -> list[Disagreement]:
        """The joint segments qa[i] -> qb[i] certified collision-free between their states."""
        from grnfactory.robots.certify import Segment, certify_segments

        v = certify_segments(self.fast, qa, qb, **kw)
        n_col, n_unc = int((v == Segment.COLLIDES).sum()), int((v == Segment.UNCERTAIN).sum())
        if not n_col and not n_unc:
            return []
        return [
            self._d(
                a,
                "trajectory",
                f"{name} segment: {n_col} of {len(v)} joint segments collide between their states, {n_unc} are "
                "not certified (certified check)",
            )
        ]

    def _trajectory(self, a: ObjectAnnotation, obj, grasps) -> list[Disagreement]:
        from grnfactory.annotate.pipeline import _attachment

        traj = np.asarray(a.trajectory)
        out = []
        gs = grasps[a.trajectory_grasp_type]
        grasp, pre = np.asarray(gs.poses[a.trajectory_grasp_index]), np.asarray(gs.pregrasp[a.trajectory_grasp_index])
        if not np.allclose(traj[0], self.robot.home, atol=1e-9):
            out.append(self._d(a, "trajectory", "does not start at the home configuration"))
        lo, hi = np.asarray(self.robot.lower), np.asarray(self.robot.upper)
        if np.any(traj < lo - JOINT_LIMIT_TOL) or np.any(traj > hi + JOINT_LIMIT_TOL):
            out.append(self._d(a, "trajectory", "leaves the joint limits"))
        tcp = self.robot.tcp_pose(traj)
        at_grasp = np.flatnonzero(_pose_close(grasp[None], tcp))
        if len(at_grasp) == 0:
            return out + [self._d(a, "grasp_pose", "no configuration of the trajectory puts the TCP on the grasp pose")]
        ig = int(at_grasp[0])
        at_pre = np.flatnonzero(_pose_close(pre[None], tcp[: ig + 1]))
        if len(at_pre) == 0:
            return out + [self._d(a, "trajectory", "no configuration before the grasp reaches the pre-grasp pose")]
        ip = int(at_pre[-1])
        checks = [("transit", traj[: ip + 1], {}), ("approach", traj[ip : ig + 1], {"allow_touch": obj.id})]
        for name, seg, kw in checks:
            out += self._certified(a, name, seg[:-1], seg[1:], **kw)
            dense = densify(seg, REPLAY_RESOLUTION)
            bad = np.asarray(self.exact.check(dense, **kw).in_collision, bool)
            if bad.any():
                out.append(
                    self._d(
                        a,
                        "trajectory",
                        f"{name} segment collides at {int(bad.sum())} of {len(dense)} dense states (exact checker)",
                    )
                )
        low = self.robot.tcp_pose(traj[ig:-1])[:, 2, 3] - grasp[2, 3] < self.params.lift_support_allowance
        for mask, ignore in ((low, (obj.id, obj.frame_id)), (~low, (obj.id,))):
            if mask.any():
                att = _attachment(obj, grasp, ignore)
                out += self._certified(
                    a, "lift", traj[ig:-1][mask], traj[ig + 1 :][mask], attached=att, allow_touch=obj.id
                )
        lift = densify(traj[ig:], REPLAY_RESOLUTION)
        rise = self.robot.tcp_pose(lift)[:, 2, 3] - grasp[2, 3]
        near = rise < self.params.lift_support_allowance
        bad = np.zeros(len(lift), dtype=bool)
        for mask, ignore in ((near, (obj.id, obj.frame_id)), (~near, (obj.id,))):
            if mask.any():
                bad[mask] = np.asarray(
                    self.exact.check(
                        lift[mask], attached=_attachment(obj, grasp, ignore), allow_touch=obj.id
                    ).in_collision,
                    bool,
                )
        if bad.any():
            out.append(
                self._d(
                    a,
                    "trajectory",
                    f"lift segment collides at {int(bad.sum())} of {len(lift)} dense states (exact checker)",
                )
            )
        if rise[-1] < self.params.lift_height - 2e-3:
            out.append(self._d(a, "trajectory", f"lift rises {rise[-1]:.3f} m < {self.params.lift_height} m"))
        return out


def verify_labels(root: Path, robot_name: str, sample: int | None = None, seed: int = 0, progress: bool = True):
    """Verify (a seeded sample of) the ok rows of ``labels/<robot>``; returns (n_checked, [Disagreement])."""
    from grnfactory.dataset.reader import Dataset
    from grnfactory.progress import tqdm
    from grnfactory.robots import get_robot

    ds = Dataset(Path(root))
    params = AnnotateParams(**ds.labels_manifest(robot_name).params)
    rows = [a for a in ds.iter_annotations(robot_name) if a.status is AnnotationStatus.OK]
    if sample is not None and sample < len(rows):
        keep = np.sort(np.random.default_rng(seed).choice(len(rows), size=sample, replace=False))
        rows = [rows[i] for i in keep]
    wanted = {(a.split, a.scene_id) for a in rows}
    scenes = {(s.split, s.scene_id): s for s in ds.iter_scenes() if (s.split, s.scene_id) in wanted}
    robot = get_robot(robot_name)
    found: list[Disagreement] = []
    verifier = None
    for a in tqdm(rows, unit="obj", desc="verify", disable=not progress):
        if verifier is None or (verifier.scene.split, verifier.scene.scene_id) != (a.split, a.scene_id):
            verifier = LabelVerifier(robot, scenes[(a.split, a.scene_id)], params)
        found += verifier.verify(a)
    return len(rows), found


__all__ = ["Disagreement", "LabelVerifier", "verify_labels"]
