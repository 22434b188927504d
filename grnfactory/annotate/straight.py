"""The complete straight-path search of stages 4 and 6 (labels.md "Stages 4 and 6").

The approach (pre-grasp -> grasp) and the lift (grasp -> ``lift_height`` straight up, object
attached) form one TCP polyline at fixed orientation. Its resolution, stated in labels.md terms:

- waypoints every <= ``WAYPOINT_STEP`` (5 mm) along each straight part (the orientation is
  constant, so the <= 2 deg condition holds trivially), the grasp pose being one of them;
- at each waypoint, the sampled IK set over all redundancy branches: every in-limit, FK-verified
  solution the analytic backend returns at the fixed free-parameter grid (robots.ik
  ``free_parameters``: Panda q7 at 48 values; PR2 torso x upper_arm_roll at 6 x 16), no dedup;
- a layered graph: edges join solutions of consecutive waypoints whose joint change is <=
  ``MAX_JOINT_JUMP`` (0.2 rad, or m for the PR2 torso) in every joint;
- states are checked with the exact-mode collision world (fingers may touch the target; during the
  lift the object is attached and may touch its support on the segments that start below
  ``lift_support_allowance``); every edge is certified (robots.certify: FREE / COLLIDES /
  UNCERTAIN).

Outcome: a path of FREE edges from the pre-grasp layer to the lifted layer -> ``feasible`` (the
path is returned); no path even through UNCERTAIN edges -> ``approach`` if the grasp layer is
unreachable from the pre-grasp layer, else ``lift`` (no straight motion; the approach alone not
proven impossible): proofs at that resolution; otherwise ``approach_undecided`` (no FREE path
reaches the grasp) or ``lift_undecided``.

Order of work (a returned path is always certified, a returned proof always holds for the
layered graph defined above): first the parts rigid in the TCP frame (hand and fingers, during
the lift the held box) at the waypoint poses (CollisionWorld.tcp_blocked, with a margin that
covers how far the layer's states can miss the pose: the continuations' CONTINUATION_POS_TOL /
CONTINUATION_ROT_TOL, the FK misses of the layer's grid states and seeds): a hit empties that
layer, so a blocked approach is ``approach`` and, with seeds, a blocked lift is ``lift``, with no
IK state computed (without seeds a blocked lift leaves only the approach question: a short
approach probe, ``APPROACH_PROBE_STARTS`` starts x ``APPROACH_PROBE_TRIES`` next states, its checks
not charged, answers ``lift`` when it finds a certified approach; else the relaxed graph below is
built up to the grasp alone); then, with seeds, a depth-first probe
(nearest next states, FREE edges only) may return a path at once; then the relaxed graph
(annotate.straight_relaxed: no edge checks; it contains this graph) proves ``approach``, or that
no straight motion exists (then only the approach question is searched: a certified approach
found depth-first over the relaxed graph's approach part is ``lift`` at once, within
``approach_dfs_checks`` configurations not charged to what follows; else the layered pass until
the grasp: ``approach`` if refuted, else ``lift``, also when the budget runs out on it); else
its depth-first certified search may
return a path; only then the exhaustive layered pass decides. Every state, continuation and edge
verdict is computed once per call and counts once against the ``MAX_CHECKS`` budget (the two
uncharged steps above bound their own work; their verdicts are reused by what follows).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from grnfactory.annotate.straight_relaxed import (
    RelaxedGraph,
    approach_part,
    certified_dfs,
    first_rows,
    relaxed_graph,
)
from grnfactory.labels import Outcome
from grnfactory.robots._joint_kernels import max_abs_diff, nearest_max_abs_diff, nearest_sources
from grnfactory.robots.certify import MIN_STEP, Segment, certify_checks, certify_segments

WAYPOINT_STEP = 0.005  # m between consecutive waypoints (at most)
#: configurations the collision world may check for one candidate's search (exact and padded checks
#: together); a search that needs more stops and its candidate is undecided (a deterministic cap,
#: so labels do not depend on the machine's load)
MAX_CHECKS = 50_000
#: configurations the depth-first certified search may check before the layered pass takes over
#: (where it finds a path it needs few: at most 6 700 on 320 bench objects; where none exists it
#: certifies every out-edge of every reachable state, which the layered pass does not need)
DFS_CHECKS = MAX_CHECKS // 5
#: the approach-only depth-first step's own budget (not charged to the layered pass after it)
APPROACH_DFS_CHECKS = 25_000
#: where the rigid parts block the lift, the approach probe's next states per waypoint and starts
APPROACH_PROBE_TRIES = 2
APPROACH_PROBE_STARTS = 3
MAX_JOINT_JUMP = 0.2  # rad (m for prismatic joints) per joint between consecutive waypoints
#: a continuation state is kept only if its TCP is this close to the waypoint pose (m, rad: far
#: tighter than IK's 1 mm / 0.5 deg), so the rigid-part check needs only this margin for them (see
#: StraightSearch._rigid_blocked); CONTINUATION_STEPS damped steps land within it for 99.97 % of
#: the continuations of the bench objects, up to CONTINUATION_EXTRA_STEPS more for the others
CONTINUATION_POS_TOL = 1e-5
CONTINUATION_ROT_TOL = 1e-5
#: a continuation state within this max-norm distance (rad or m) of a grid state is represented by it
CONTINUATION_MERGE = 0.02
CONTINUATION_STEPS = 3  # damped least-squares steps of a continuation
CONTINUATION_EXTRA_STEPS = 2  # at most this many more where it is not yet within the tolerances


@dataclass(frozen=True)
class StraightResult:
    """Verdict of the straight-path search for one grasp candidate.

    Attributes:
        outcome: FEASIBLE, APPROACH, LIFT, APPROACH_UNDECIDED or LIFT_UNDECIDED.
        approach: [S, dof] pre-grasp -> grasp (FEASIBLE only).
        lift: [S', dof] grasp -> lifted (FEASIBLE only).
    """

    outcome: Outcome
    approach: np.ndarray | None = None
    lift: np.ndarray | None = None


def raw_solutions_batch(robot, targets: np.ndarray, free: np.ndarray) -> list[np.ndarray]:
    """All in-limit FK-verified IK solutions [K_i, dof] per target [N,4,4] at the free-parameter
    samples ``free`` (robots.ik's batched closed forms; the one call site of the search)."""
    from grnfactory.robots.ik import raw_solutions_batch as batch

    return batch(robot, np.asarray(targets, dtype=np.float64), free)


class _BudgetSpent(Exception):
    """The search's configuration-check budget ran out."""


class _CountingWorld:
    """A CollisionWorld that counts the configurations it checks and stops at a cap."""

    def __init__(self, world, cap: int) -> None:
        self._w, self.n = world, 0
        self._cap: float = cap
        self.robot = world.robot

    def collides(self, q: np.ndarray, **kw) -> np.ndarray:
        self.n += len(np.atleast_2d(q))
        if self.n > self._cap:
            raise _BudgetSpent
        return self._w.collides(q, **kw)

    @contextmanager
    def uncharged(self) -> Iterator[None]:
        """A block whose checks do not count against the cap (they are still counted in ``n``): the
        block must bound its own work; afterwards the cap is what it was before the block."""
        start, cap = self.n, self._cap
        self._cap = math.inf
        try:
            yield
        finally:
            self._cap = cap + (self.n - start)

    def tcp_blocked(self, tcp_poses: np.ndarray, **kw) -> np.ndarray:
        """CollisionWorld.tcp_blocked (TCP poses, not configurations: not charged)."""
        return self._w.tcp_blocked(tcp_poses, **kw)

    def certify(self, qa: np.ndarray, qb: np.ndarray, **kw) -> tuple[np.ndarray, int]:
        """robots.certify.certify_checks, its configurations charged like those of ``collides``."""
        v, n = certify_checks(self._w, qa, qb, **kw)
        self.n += n
        if self.n > self._cap:
            raise _BudgetSpent
        return v, n


def _dedupe(q: np.ndarray, tol: float = 1e-6) -> np.ndarray:
    """q [K, dof] without near-duplicates (equal after rounding to tol), first occurrence kept."""
    if len(q) < 2:
        return q
    return q[first_rows(np.round(q / tol).astype(np.int64))]


def far_from(cont: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """The rows of cont [M, dof] farther than CONTINUATION_MERGE (max norm) from every grid state
    [K, dof]: a continuation next to a grid state adds nothing new (it is represented by it). A
    per-row filter against the fixed grid, so it keeps a subset's rows a subset."""
    if not len(cont) or not len(grid):
        return cont
    return cont[nearest_max_abs_diff(cont, grid) > CONTINUATION_MERGE]


def waypoints(grasp: np.ndarray, pregrasp: np.ndarray, lift_height: float) -> tuple[np.ndarray, int]:
    """(TCP poses [W,4,4] pre-grasp -> grasp -> lifted, index of the grasp waypoint)."""
    d = pregrasp[:3, 3] - grasp[:3, 3]
    n_a = max(1, math.ceil(float(np.linalg.norm(d)) / WAYPOINT_STEP))
    n_l = max(1, math.ceil(lift_height / WAYPOINT_STEP))
    out = np.repeat(grasp[None], n_a + n_l + 1, axis=0)
    out[: n_a + 1, :3, 3] = pregrasp[:3, 3] - np.linspace(0.0, 1.0, n_a + 1)[:, None] * d
    out[n_a:, 2, 3] = grasp[2, 3] + np.linspace(0.0, lift_height, n_l + 1)
    return out, n_a


class StraightSearch:
    """The search for one scene and robot (see the module docstring).

    Args:
        world: the CollisionWorld (exact mode) of the scene.
        attachment: callable (obj, grasp pose, ignore ids) -> robots.collision.Attachment.
    """

    def __init__(self, robot, world, attachment, lift_height: float, lift_support_allowance: float) -> None:
        from grnfactory.annotate.motion import analytic_jacobian
        from grnfactory.robots.ik import free_parameters

        self.robot, self.world, self.attachment = robot, world, attachment
        self.lift_height, self.allowance = lift_height, lift_support_allowance
        self.free = free_parameters(robot)
        self._lo = np.ascontiguousarray(robot.lower, dtype=np.float64)
        self._hi = np.ascontiguousarray(robot.upper, dtype=np.float64)
        self._jac = analytic_jacobian(robot)
        self._grid_key: tuple[bytes, bytes] | None = None  # IK sets of the last candidate's waypoints
        self._grid: dict[int, np.ndarray] = {}
        self._att: dict[tuple, object] = {}  # held boxes of the last candidate (emptied with the grid)
        # verdicts computed in this search call (exact reuse between its probe, relaxed graph,
        # depth-first and layered passes): state checks and edge certifications, keyed by rules
        # tag and bytes
        self._memo: dict[bytes, int] = {}
        self._cmemo: dict[bytes, np.ndarray | None] = {}  # continuations of this call, per state
        self._method = "full"
        self._at_grasp = False  # a certified path reaches the grasp (a budget stop: lift_undecided)
        self._motion_refuted = False  # the relaxed graph proved that no straight motion exists
        #: the rigid-part refutation of :meth:`_rigid_blocked` runs first (``verify`` turns it off, so
        #: that its re-run of the search checks these verdicts through the IK states instead)
        self.rigid_check = True
        self.min_step = MIN_STEP  # certification: smallest sub-segment before UNCERTAIN (rad or m)
        self.max_checks = MAX_CHECKS
        self.dfs_checks = DFS_CHECKS
        #: the approach-only depth-first step's own budget (verify keeps it: the step then ends where
        #: the annotator's did, and the layered pass after it decides as before)
        self.approach_dfs_checks = APPROACH_DFS_CHECKS

    def _rules(self, obj, grasp: np.ndarray, k: int, n_a: int) -> dict:
        """Collision rules of the segment starting at waypoint k (and of the states of layer k)."""
        if k < n_a:
            return {"allow_touch": obj.id}
        rise = (k - n_a) * self.lift_height / self._n_l
        ignore = (obj.id, obj.frame_id) if rise < self.allowance else (obj.id,)
        key = (obj.id, grasp.tobytes(), ignore)
        att = self._att.get(key)
        if att is None:  # built once per candidate and rule set
            att = self._att[key] = self.attachment(obj, grasp, ignore)
        return {"allow_touch": obj.id, "attached": att}

    def _memoised(self, tag: bytes, rows: np.ndarray, compute) -> np.ndarray:
        """[K] int8: ``compute(rows[miss])`` for the rows [K, n] not seen before under ``tag``, the
        stored verdicts for the others (the same deterministic function of the same inputs)."""
        keys = [tag + r.tobytes() for r in rows]
        memo = self._memo
        miss = [i for i, kk in enumerate(keys) if kk not in memo]
        if miss:
            for i, v in zip(miss, np.asarray(compute(rows[miss])).tolist()):
                memo[keys[i]] = int(v)
        return np.array([memo[kk] for kk in keys], dtype=np.int8)

    def _valid(self, obj, grasp: np.ndarray, q: np.ndarray, k: int, n_a: int, lift_rules: bool = False) -> np.ndarray:
        """[K] bool: states q of waypoint k collision-free (approach rules up to the grasp, lift
        rules after it; ``lift_rules``: the grasp layer with the object attached)."""
        if not len(q):
            return np.zeros(0, dtype=bool)
        kr = n_a if lift_rules else (0 if k <= n_a else k)
        rules = self._rules(obj, grasp, kr, n_a)
        tag = b"s%d:" % kr
        return self._memoised(tag, q, lambda x: np.asarray(self.world.collides(x, **rules), bool)) == 0

    def _continue_rows(self, q: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Local continuation of states q [M, dof] to the next waypoint's pose ``target`` [4,4]: a
        few damped least-squares steps on the robot's FK (CONTINUATION_STEPS, then up to
        CONTINUATION_EXTRA_STEPS more while not within CONTINUATION_POS_TOL / CONTINUATION_ROT_TOL
        of the pose), kept if in limits, within MAX_JOINT_JUMP and within those tolerances. It
        follows each branch through regions where the free-parameter grid's solutions jump (near
        singularities of that parameterisation). The steps and the checks run in one numba call
        (robots._dls_kernel.continue_verified; equal to :meth:`_continue_rows_reference` to
        rounding).
        Returns (continued states [M, dof] clipped to the limits, kept [M] bool)."""
        if not self._jac.kernel:
            return self._continue_rows_reference(q, target)
        from grnfactory.annotate.motion import _DAMPING
        from grnfactory.planning.result import JOINT_LIMIT_TOL
        from grnfactory.robots._dls_kernel import continue_verified

        if not len(q):
            return q.copy(), np.zeros(0, dtype=bool)
        x = np.empty_like(q, dtype=np.float64)
        ok = np.empty(len(q), dtype=np.bool_)
        continue_verified(
            np.ascontiguousarray(q, dtype=np.float64), np.ascontiguousarray(target, dtype=np.float64),
            CONTINUATION_STEPS, CONTINUATION_EXTRA_STEPS, _DAMPING, self._jac.geom, self._lo, self._hi,
            JOINT_LIMIT_TOL, CONTINUATION_POS_TOL, CONTINUATION_ROT_TOL, MAX_JOINT_JUMP, x, ok,
        )  # fmt: skip
        return x, ok

    def _continue_rows_reference(self, q: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`_continue_rows` in numpy (the kernel's reference)."""
        from grnfactory.annotate.motion import dls_step, pose_error

        if not len(q):
            return q.copy(), np.zeros(0, dtype=bool)
        x = q.copy()
        tgt = np.broadcast_to(target, (len(q), 4, 4))
        for _ in range(CONTINUATION_STEPS):
            pose, jm = self._jac(x)
            x = x + dls_step(jm, pose_error(tgt, pose))
        for _ in range(CONTINUATION_EXTRA_STEPS):  # the rows not yet within the tolerances
            pose, jm = self._jac(x)
            far = ~self._near_pose(pose, target)
            if not far.any():
                break
            x[far] = x[far] + dls_step(jm[far], pose_error(tgt[far], pose[far]))
        return self._continue_check(q, x, target)

    @staticmethod
    def _near_pose(T: np.ndarray, target: np.ndarray) -> np.ndarray:
        """[M] bool: poses T [M, 4, 4] within CONTINUATION_POS_TOL / CONTINUATION_ROT_TOL of target."""
        from grnfactory.robots.ik import pose_misses

        pos, rot = pose_misses(T, target)
        return (pos <= CONTINUATION_POS_TOL) & (rot <= CONTINUATION_ROT_TOL)

    def _continue_check(self, q: np.ndarray, x: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(x clipped to the limits, kept [M]): continuations x [M, dof] of q whose FK is within
        CONTINUATION_POS_TOL / CONTINUATION_ROT_TOL of target, in limits, within MAX_JOINT_JUMP of q."""
        ok = self._near_pose(self.robot.tcp_pose(x), target)
        ok &= self.robot.in_limits(x) & (np.max(np.abs(x - q), axis=1) <= MAX_JOINT_JUMP)
        return np.clip(x, self._lo, self._hi), ok

    def continued(self, q: np.ndarray, poses: np.ndarray, k: int) -> np.ndarray:
        """:meth:`_continue_rows` of the rows of q [M, dof] to waypoint k, memoised per row within one
        search call (the relaxed graph and the layered passes then see the very same continuation
        of a state, which their inclusion argument needs); the rows whose continuation failed
        are left out, the others kept in row order."""
        dof = self.robot.dof
        if not len(q):
            return np.zeros((0, dof))
        keys = [b"%d:" % k + r.tobytes() for r in q]
        memo = self._cmemo
        miss = [i for i, kk in enumerate(keys) if kk not in memo]
        if miss:
            x, ok = self._continue_rows(q[miss], poses[k])
            for j, i in enumerate(miss):
                memo[keys[i]] = x[j] if ok[j] else None
        rows = [r for r in (memo[kk] for kk in keys) if r is not None]
        return np.stack(rows) if rows else np.zeros((0, dof))

    def grid_at(self, poses: np.ndarray, k: int) -> np.ndarray:
        """The grid's IK set [K, dof] of waypoint k (computed once per candidate)."""
        if k not in self._grid:
            self._grid[k] = raw_solutions_batch(self.robot, poses[k : k + 1], self.free)[0]
        return self._grid[k]

    def search(
        self,
        obj,
        grasp: np.ndarray,
        pregrasp: np.ndarray,
        seeds: tuple[np.ndarray, ...] = (),
        method: str = "full",
    ) -> StraightResult:
        """Decide the straight motion of one candidate (see :meth:`_decide`); a search that would
        check more than ``max_checks`` configurations is stopped: undecided where it stood.

        method: "full" (the annotator's order of work), or one part alone, as a reference for
        tests and benchmarks: "layered" (the exhaustive layered pass) or "depth_first" (the
        relaxed graph's certified depth-first search; ``approach_undecided`` when it finds none).
        """
        if method not in ("full", "layered", "depth_first"):
            raise ValueError(f"unknown straight-search method {method!r}")
        self._method = method
        world = self.world
        self.world = _CountingWorld(world, self.max_checks)
        self._memo = {}  # reuse within this call only: its budget does not depend on earlier calls
        self._cmemo = {}
        self._at_grasp = bool(seeds)  # a seed is a certified approach
        self._motion_refuted = False
        try:
            return self._decide(obj, grasp, pregrasp, seeds)
        except _BudgetSpent:
            if self._motion_refuted:  # no straight motion exists; only approach-vs-lift was open
                return StraightResult(Outcome.LIFT)
            return StraightResult(Outcome.LIFT_UNDECIDED if self._at_grasp else Outcome.APPROACH_UNDECIDED)
        finally:
            self.world = world

    def _decide(
        self, obj, grasp: np.ndarray, pregrasp: np.ndarray, seeds: tuple[np.ndarray, ...] = ()
    ) -> StraightResult:
        """Decide the straight motion of one candidate (see the module docstring).

        seeds: approach paths [S, dof] (pre-grasp -> grasp) already certified FREE by another method
        (the fast follower): their grasp states join the grasp layer as FREE-reachable, so a ``lift``
        verdict also covers the lifts from them.
        """
        if self._method == "layered":
            return self._search(obj, grasp, pregrasp, seeds)
        if self._method == "depth_first":
            poses, n_a = self._waypoints(grasp, pregrasp)
            seed_q = self._seed_states(seeds)
            g = relaxed_graph(self, obj, grasp, poses, n_a, seed_q)
            found = certified_dfs(self, obj, grasp, poses, n_a, g, seeds, self.max_checks)
            return found or StraightResult(Outcome.APPROACH_UNDECIDED)
        # the hand (and the held box) at the waypoint poses: a hit there refutes every state of that
        # layer at once, with no IK. With seeds (an approach exists) a blocked lift is `lift`; without,
        # a blocked approach is `approach`, and a blocked lift leaves approach-vs-lift (below)
        seed_q = self._seed_states(seeds)
        blocked = self._rigid_blocked(obj, grasp, pregrasp, not seeds, True, seed_q) if self.rigid_check else None
        if blocked is Outcome.APPROACH:
            return StraightResult(Outcome.APPROACH)
        if blocked is Outcome.LIFT and seeds:
            return StraightResult(Outcome.LIFT)
        # with seeds (stage 6: the follower's approach exists, its lift failed) a lift from a seed's
        # grasp state is usually there, and the probe finds it without the layered passes
        probe = self._probe(obj, grasp, pregrasp, seeds) if seeds else None
        if probe is not None:
            return probe
        poses, n_a = self._waypoints(grasp, pregrasp)
        # the relaxed graph (annotate.straight_relaxed): a dead end there is a proof from state
        # checks alone; else its depth-first certified search usually finds the path cheaply. When
        # the rigid parts already block the lift, only its approach part is open (built alone)
        lift_blocked = blocked is Outcome.LIFT
        if lift_blocked:
            self._motion_refuted = True
            # only approach-vs-lift is open: a certified approach found by the probe answers `lift`
            # (its few checks are not charged: the passes after it keep the budget they had)
            with self.world.uncharged():
                if self._probe_path(obj, grasp, poses, n_a, (), APPROACH_PROBE_TRIES, APPROACH_PROBE_STARTS, n_a):
                    return StraightResult(Outcome.LIFT)
        g = relaxed_graph(self, obj, grasp, poses[: n_a + 1] if lift_blocked else poses, n_a, seed_q)
        if g.refutes_approach:
            return StraightResult(Outcome.APPROACH)
        if lift_blocked or g.refutes_motion:
            # no straight motion: `approach` if the approach alone is proven impossible, else `lift`
            # (also when the budget runs out on that question, see :meth:`search`)
            self._motion_refuted = True
            if seeds:
                return StraightResult(Outcome.LIFT)
            # a certified approach found depth-first answers it (`lift`); else the layered pass, with
            # the budget it would have had without this step (its checks are not charged to it)
            with self.world.uncharged():  # the step stops at its own budget
                part = approach_part(g, n_a)
                found = certified_dfs(self, obj, grasp, poses[: n_a + 1], n_a, part, (), self.approach_dfs_checks)
            if found is not None:
                return StraightResult(Outcome.LIFT)
            return self._search(obj, grasp, pregrasp, seeds, until_grasp=True)
        dfs = certified_dfs(self, obj, grasp, poses, n_a, g, seeds, self.dfs_checks)
        if dfs is not None:
            return dfs
        return self._search(obj, grasp, pregrasp, seeds)

    def _rigid_blocked(
        self,
        obj,
        grasp: np.ndarray,
        pregrasp: np.ndarray,
        approach: bool = True,
        lift: bool = True,
        seed_q: np.ndarray | None = None,
    ) -> Outcome | None:
        """What the parts rigid in the TCP frame prove alone (CollisionWorld.tcp_blocked: the hand
        and fingers, during the lift also the held box, at the waypoint poses under each layer's
        rules; ``approach`` / ``lift``: which half is tested): a hit at waypoint k means every state
        of layer k collides, whatever IK branch or continuation it came from, so the layered graph
        has no path (the relaxed graph's dead end, found without computing a state). APPROACH: a
        hit at a waypoint up to the grasp, approach rules (not tested with seeds: they already
        certify an approach); LIFT: a hit at the grasp waypoint under the lift rules or at a lift
        waypoint, i.e. no straight motion exists (a ``lift`` verdict once an approach exists);
        None: no hit, nothing proven. seed_q [S, dof]: the seeds' grasp states (in the grasp layer).

        The margin of each waypoint is what its states can miss its pose by (:meth:`_layer_margin`):
        first every waypoint at the continuations' tolerance, then each hit confirmed with its
        layer's own margin (its grid states' FK misses; the seeds' at the grasp)."""
        poses, n_a = self._waypoints(grasp, pregrasp)
        seed_q = np.zeros((0, self.robot.dof)) if seed_q is None else seed_q
        if approach and self._blocked_at(obj, poses, list(range(n_a + 1)), {"allow_touch": obj.id}, n_a, seed_q):
            return Outcome.APPROACH
        if not lift:
            return None
        groups: dict[tuple[str, ...], tuple[dict, list[int]]] = {}  # held-box ignore -> (rules, waypoints)
        for k in range(n_a, len(poses)):
            rules = self._rules(obj, grasp, k, n_a)
            groups.setdefault(rules["attached"].ignore, (rules, []))[1].append(k)
        for rules, ks in groups.values():
            if self._blocked_at(obj, poses, ks, rules, n_a, seed_q):
                return Outcome.LIFT
        return None

    def _blocked_at(self, obj, poses: np.ndarray, ks: list[int], rules: dict, n_a: int, seed_q: np.ndarray) -> bool:
        """Some waypoint of ks whose rigid parts collide under ``rules`` at every pose its layer's
        states can have (tcp_blocked with the layer's margin)."""
        world = self.world
        tight = world.tcp_blocked(poses[ks], pos_tol=CONTINUATION_POS_TOL, rot_tol=CONTINUATION_ROT_TOL, **rules)
        for k in np.asarray(ks)[np.asarray(tight, dtype=bool)]:
            pos, rot = self._layer_margin(poses, int(k), seed_q if k == n_a else None)
            if pos <= CONTINUATION_POS_TOL and rot <= CONTINUATION_ROT_TOL:
                return True
            if world.tcp_blocked(poses[k : k + 1], pos_tol=pos, rot_tol=rot, **rules)[0]:
                return True
        return False

    def _layer_margin(self, poses: np.ndarray, k: int, seed_q: np.ndarray | None) -> tuple[float, float]:
        """(m, rad): the farthest the TCP of a state of waypoint k's layer can be from its pose: the
        continuations' acceptance tolerances, the FK misses of its grid states, at the grasp
        waypoint those of the seeds' grasp states ``seed_q`` (the only other states a layer gets)."""
        from grnfactory.robots.ik import pose_misses

        rows = self.grid_at(poses, k)
        if seed_q is not None and len(seed_q):
            rows = np.concatenate([rows, seed_q])
        if not len(rows):
            return CONTINUATION_POS_TOL, CONTINUATION_ROT_TOL
        pos, rot = pose_misses(self.robot.tcp_pose(rows), poses[k])
        return max(CONTINUATION_POS_TOL, float(pos.max())), max(CONTINUATION_ROT_TOL, float(rot.max()))

    def relaxed(
        self, obj, grasp: np.ndarray, pregrasp: np.ndarray, seeds: tuple[np.ndarray, ...] = ()
    ) -> tuple[RelaxedGraph, np.ndarray, int]:
        """The relaxed graph of one candidate on its own, no budget (tests, benchmarks): (graph,
        waypoint poses [W, 4, 4], index of the grasp waypoint)."""
        self._memo, self._cmemo = {}, {}
        poses, n_a = self._waypoints(grasp, pregrasp)
        seed_q = self._seed_states(seeds)
        return relaxed_graph(self, obj, grasp, poses, n_a, seed_q), poses, n_a

    def _seed_states(self, seeds: tuple[np.ndarray, ...]) -> np.ndarray:
        """The seeds' grasp states [S, dof] (their last rows)."""
        return np.stack([sd[-1] for sd in seeds]) if seeds else np.zeros((0, self.robot.dof))

    def _waypoints(self, grasp: np.ndarray, pregrasp: np.ndarray) -> tuple[np.ndarray, int]:
        """:func:`waypoints` of the candidate; resets the grid's IK sets for a new candidate."""
        poses, n_a = waypoints(grasp, pregrasp, self.lift_height)
        self._n_l = len(poses) - 1 - n_a
        key = (grasp.tobytes(), pregrasp.tobytes())
        if self._grid_key != key:
            self._grid_key, self._grid, self._att = key, {}, {}
        return poses, n_a

    def _layer_states(self, poses: np.ndarray, k: int, x: np.ndarray, in_graph: bool = False) -> np.ndarray:
        """The states of waypoint k next to x [dof] (the grid's IK set and x's continuation),
        within MAX_JOINT_JUMP of x, nearest first (not yet collision-checked). ``in_graph``: x's
        continuation only if the graphs keep it (``far_from`` the grid), so that a path through
        these states from a reachable one is a path of the relaxed graph."""
        grid = self.grid_at(poses, k)
        cont = self.continued(x[None], poses, k)
        q = _dedupe(np.concatenate([far_from(cont, grid) if in_graph else cont, grid]))
        jump = np.max(np.abs(q - x[None]), axis=1)
        order = np.argsort(jump, kind="stable")
        return q[order[jump[order] <= MAX_JOINT_JUMP]]

    def _probe(
        self,
        obj,
        grasp: np.ndarray,
        pregrasp: np.ndarray,
        seeds: tuple[np.ndarray, ...],
        tries: int = 2,
        starts_max: int = 1,
    ) -> StraightResult | None:
        """A cheap depth-first pass over the same graph (same states, rules and certified edges):
        from the first ``starts_max`` seeds' grasp states (else pre-grasp states), the nearest of the
        next waypoint's states whose edge is FREE, at most ``tries`` per waypoint, no backtracking
        (a failed probe is pure overhead: it is kept short). A path found is
        a feasible straight motion; None proves nothing (the layered passes decide)."""
        poses, n_a = self._waypoints(grasp, pregrasp)
        found = self._probe_path(obj, grasp, poses, n_a, seeds, tries, starts_max, len(poses) - 1)
        if found is None:
            return None
        prefix, k0, full = found
        if k0 == n_a:
            return StraightResult(Outcome.FEASIBLE, prefix.copy(), full)
        return StraightResult(Outcome.FEASIBLE, full[: n_a + 1], full[n_a:])

    def _probe_path(
        self,
        obj,
        grasp: np.ndarray,
        poses: np.ndarray,
        n_a: int,
        seeds: tuple[np.ndarray, ...],
        tries: int,
        starts_max: int,
        end: int,
    ) -> tuple[np.ndarray, int, np.ndarray] | None:
        """:meth:`_probe`'s pass up to waypoint ``end``: (the start's prefix, its waypoint, the
        states from it to ``end``), or None. The grasp state must meet the lift rules too. An
        approach alone (``end`` the grasp) keeps to the relaxed graph's states (the approach
        depth-first step and ``verify``'s re-run then find an approach there too)."""
        if seeds:
            starts = [(np.asarray(sd, dtype=np.float64), n_a) for sd in seeds[:starts_max]]
        else:
            grid0 = self.grid_at(poses, 0)
            q0 = grid0[self._valid(obj, grasp, grid0, 0, n_a)]
            if end == n_a and len(q0) > starts_max:
                # an approach alone: first the pre-grasp states nearest a valid grasp state of the grid
                ga = self.grid_at(poses, n_a)
                ga = ga[self._valid(obj, grasp, ga, n_a, n_a)]
                ga = ga[self._valid(obj, grasp, ga, n_a, n_a, lift_rules=True)]
                if len(ga):
                    q0 = q0[np.argsort(nearest_max_abs_diff(q0, ga), kind="stable")]
            starts = [(x[None], 0) for x in q0[:starts_max]]
        for prefix, k0 in starts:
            x = prefix[-1]
            if k0 == n_a and not self._valid(obj, grasp, x[None], n_a, n_a, lift_rules=True)[0]:
                continue
            path = [x]
            for k in range(k0, end):
                nxt = self._layer_states(poses, k + 1, path[-1], in_graph=end == n_a)[:tries]
                ok = self._valid(obj, grasp, nxt, k + 1, n_a)
                if k + 1 == n_a:
                    ok &= self._valid(obj, grasp, nxt, n_a, n_a, lift_rules=True)
                nxt = nxt[ok]
                if not len(nxt):
                    break
                rules = self._rules(obj, grasp, k, n_a)
                dof = len(x)
                v = self._memoised(
                    b"e%d:" % k,
                    np.concatenate([np.repeat(path[-1][None], len(nxt), axis=0), nxt], axis=1),
                    lambda ab, n=dof, r=rules: certify_segments(
                        self.world, ab[:, :n], ab[:, n:], min_step=self.min_step, endpoints_checked=True, **r
                    ),
                )
                free = np.flatnonzero(v == Segment.FREE)
                if not len(free):
                    break
                path.append(nxt[free[0]])
            else:
                return prefix, k0, np.stack(path)
        return None

    def _search(
        self,
        obj,
        grasp: np.ndarray,
        pregrasp: np.ndarray,
        seeds: tuple[np.ndarray, ...],
        until_grasp: bool = False,
    ) -> StraightResult:
        """The exhaustive layered pass (module docstring). ``until_grasp``: decide the approach only; the
        grasp layer reached (over FREE or UNCERTAIN edges) returns ``lift`` (the caller has proven
        that no straight motion exists)."""
        poses, n_a = self._waypoints(grasp, pregrasp)
        dof = self.robot.dof
        seed_q = self._seed_states(seeds)

        def layer(k: int, reached: np.ndarray) -> tuple[np.ndarray, int]:
            # computed when the search gets there (a blocked approach never pays for the lift's
            # IK): the seeds (grasp layer), the grid's IK set, the continuations of reached states
            grid = self.grid_at(poses, k)
            cont = far_from(_dedupe(self.continued(reached, poses, k), CONTINUATION_MERGE / 10), grid)
            q = _dedupe(np.concatenate([seed_q if k == n_a else np.zeros((0, dof)), grid, cont]))
            ok = self._valid(obj, grasp, q, k, n_a)
            return q[ok], int(ok[: len(seed_q)].sum()) if k == n_a else 0

        layers: list[np.ndarray] = [layer(0, np.zeros((0, dof)))[0]]
        # reach_free: reachable over FREE edges; reach_any: over FREE or UNCERTAIN edges
        free_r = np.ones(len(layers[0]), dtype=bool)
        any_r = free_r.copy()
        parents: list[np.ndarray] = [np.full(len(layers[0]), -1)]
        grasp_free = False
        n_seed, n_seed_all = 0, len(seed_q)
        for k in range(len(poses) - 1):
            nxt, ns = layer(k + 1, layers[k][any_r])
            layers.append(nxt)
            free_r, any_r, par = self._advance(
                layers[k], nxt, free_r, any_r, self._rules(obj, grasp, k, n_a), b"e%d:" % k
            )
            parents.append(par)
            if k + 1 == n_a:
                n_seed = ns  # the surviving seeds lead the grasp layer (dedupe keeps the first)
                free_r[:n_seed] = True
                any_r[:n_seed] = True
                if not any_r.any():
                    return StraightResult(Outcome.APPROACH)
                if until_grasp:
                    return StraightResult(Outcome.LIFT)
                grasp_free = bool(free_r.any())
                self._at_grasp = grasp_free  # a budget stop from here on leaves the lift undecided
                # the grasp state with the object attached (lift rules at rise 0)
                lift_ok = self._valid(obj, grasp, nxt, n_a, n_a, lift_rules=True)
                free_r &= lift_ok
                any_r &= lift_ok
                if not any_r.any():
                    return StraightResult(Outcome.LIFT)
            elif not any_r.any() and not (n_seed_all and k + 1 < n_a):  # seeds: the grasp is reached
                return StraightResult(Outcome.APPROACH if k + 1 <= n_a else Outcome.LIFT)
        if not free_r.any():
            return StraightResult(Outcome.APPROACH_UNDECIDED if not grasp_free else Outcome.LIFT_UNDECIDED)
        # backtrack one FREE path (through a seed: its own approach)
        idx = int(np.flatnonzero(free_r)[0])
        path = [layers[-1][idx]]
        for k in range(len(layers) - 1, n_a, -1):
            idx = int(parents[k][idx])
            path.append(layers[k - 1][idx])
        lift = np.stack(path[::-1])
        if idx < n_seed:
            hit = int(np.flatnonzero(np.all(seed_q == layers[n_a][idx], axis=1))[0])
            return StraightResult(Outcome.FEASIBLE, np.asarray(seeds[hit]).copy(), lift)
        back = [layers[n_a][idx]]
        for k in range(n_a, 0, -1):
            idx = int(parents[k][idx])
            back.append(layers[k - 1][idx])
        return StraightResult(Outcome.FEASIBLE, np.stack(back[::-1]), lift)

    def _advance(
        self,
        a: np.ndarray,
        b: np.ndarray,
        free_r: np.ndarray,
        any_r: np.ndarray,
        rules: dict,
        tag: bytes,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Reachability of layer b from layer a: (free [Kb], any [Kb], FREE-path parent [Kb])."""
        nf = np.zeros(len(b), dtype=bool)
        na = np.zeros(len(b), dtype=bool)
        par = np.full(len(b), -1)
        if len(a) == 0 or len(b) == 0 or not any_r.any():
            return nf, na, par
        jump = max_abs_diff(a, b)  # [Ka, Kb] max-norm joint jumps
        near = (jump <= MAX_JOINT_JUMP) & any_r[:, None]
        # rounds: each target's next-nearest untried edge, one batch per round, until every target
        # is decided (FREE-reachable, or reachable and no FREE-reachable source left) or out of
        # edges.
        while True:
            # each undecided target's nearest untried source; a source not FREE-reachable can only
            # add reach
            src, tgt = nearest_sources(jump, near, nf, na, free_r)
            if not len(tgt):
                break
            dof = a.shape[1]
            v = self._memoised(
                tag,
                np.concatenate([a[src[tgt]], b[tgt]], axis=1),
                lambda ab, n=dof: certify_segments(
                    self.world, ab[:, :n], ab[:, n:], min_step=self.min_step, endpoints_checked=True, **rules
                ),
            )
            near[src[tgt], tgt] = False  # tried
            na[tgt[v != Segment.COLLIDES]] = True
            ok = (v == Segment.FREE) & free_r[src[tgt]]
            nf[tgt[ok]] = True
            par[tgt[ok]] = src[tgt[ok]]
        return nf, na, par
