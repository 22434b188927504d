"""A BiTRRT-style bidirectional planner (Devaurs, Siméon, Cortés 2013), implemented here.

Two trees grow from the start and the goal. Each iteration samples a configuration, extends the
current tree's nearest node toward it by at most ``range``, and accepts the new node only if

1. the **transition test** on the state cost accepts the move (T-RRT): moves that lower the cost
   always pass; an uphill move of cost increase dc passes when exp(-dc / T) > 0.5, which *cools*
   the temperature T /= exp(dc / (0.1 * cost_range)); a rejection *heats* it, T *= exp(0.1)
   (the adaptation rule of Devaurs et al. and OMPL's BiTRRT), and
2. the edge is valid: all of its interpolated states (per-joint step <= ``resolution``) go to the
   checker in ONE ``check_batch`` call.

After each accepted node the planner attempts to **connect** the other tree: its nearest node is
joined to the new one by a straight edge when they are within ``connect_range``, and the connecting
move must pass the transition test too. ``connect_range`` is a distance in joint space, independent
of the checking resolution (OMPL's C++ BiTRRT ties it to the resolution and then fails to connect
in free space at fine resolutions).

State cost (our choice, documented in the README): the *joint-limit cost*
c(q) = mean_i ((q_i - mid_i) / half_range_i)^2 in [0, 1], cheap and vectorised. With it the
transition test steers growth away from joint limits; it is NOT a clearance cost, so in the
collision sense the planner behaves like a bidirectional RRT with a mild bias, and with a uniform
cost (``cost=None`` in :class:`BiTRRTConfig` replaced by a constant) it degenerates to an
RRT-Connect-like search with single-step extension. Devaurs' "min expand control" (refinement
control) is not implemented. The search is sampling-based: when the budget or the iteration cap
is spent the verdict is TIMEOUT (undecided), never a proof of infeasibility.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from grnfactory.planning.path import CountingChecker

CostFn = Callable[[np.ndarray], np.ndarray]  # [B, dof] -> [B]
DistanceFn = Callable[[np.ndarray, np.ndarray], np.ndarray]  # (q [dof], nodes [n, dof]) -> [n]


def euclidean(q: np.ndarray, nodes: np.ndarray) -> np.ndarray:
    return np.sqrt(np.sum((nodes - q) ** 2, axis=1))


SampleFn = Callable[[np.random.Generator], np.ndarray]  # rng -> [dof]


def joint_limit_cost(lower: np.ndarray, upper: np.ndarray) -> CostFn:
    """c(q) = mean_i ((q_i - mid_i) / half_range_i)^2 : 0 at mid-range, 1 at every limit."""
    mid = (np.asarray(lower) + np.asarray(upper)) / 2.0
    half = np.maximum((np.asarray(upper) - np.asarray(lower)) / 2.0, 1e-12)

    def cost(q: np.ndarray) -> np.ndarray:
        return np.mean(((np.atleast_2d(q) - mid) / half) ** 2, axis=1)

    return cost


@dataclass(frozen=True)
class BiTRRTConfig:
    """Tuning of :class:`BiTRRT`. Distances are Euclidean in joint space (rad / m).

    range: max extension step; None = 0.2 x the diagonal of the joint box (OMPL's default rule).
    connect_range: max length of a tree-connection edge; None = unlimited.
    max_iterations: iteration cap (a cap reached is TIMEOUT).
    init_temperature, temp_change_factor: T-RRT temperature start and heating factor.
    cost_threshold: states costlier than this are never added.
    """

    range: float | None = None
    connect_range: float | None = None
    max_iterations: int = 5000
    init_temperature: float = 100.0
    temp_change_factor: float = math.exp(0.1)
    cost_threshold: float = math.inf


class _Tree:
    """Nodes [n, dof] with parent indices and costs; brute-force nearest neighbour (trees are small)."""

    def __init__(
        self, root: np.ndarray, root_cost: float, distance: DistanceFn = euclidean, capacity: int = 256
    ) -> None:
        dof = len(root)
        self.distance = distance
        self.nodes = np.empty((capacity, dof))
        self.parent = np.empty(capacity, dtype=np.int64)
        self.cost = np.empty(capacity)
        self.n = 0
        self.add(root, -1, root_cost)

    def add(self, q: np.ndarray, parent: int, cost: float) -> int:
        if self.n == len(self.nodes):
            grow = len(self.nodes)
            self.nodes = np.concatenate([self.nodes, np.empty_like(self.nodes[:grow])])
            self.parent = np.concatenate([self.parent, np.empty(grow, dtype=np.int64)])
            self.cost = np.concatenate([self.cost, np.empty(grow)])
        self.nodes[self.n] = q
        self.parent[self.n] = parent
        self.cost[self.n] = cost
        self.n += 1
        return self.n - 1

    def nearest(self, q: np.ndarray) -> tuple[int, float]:
        d = self.distance(q, self.nodes[: self.n])
        i = int(np.argmin(d))
        return i, float(d[i])

    def branch(self, i: int) -> np.ndarray:
        """Root -> node i, [k, dof]."""
        idx = []
        while i >= 0:
            idx.append(i)
            i = int(self.parent[i])
        return self.nodes[idx[::-1]].copy()


class BiTRRT:
    """Bidirectional T-RRT over small callables: ``sample(rng) -> [dof]``, ``cost(q[B]) -> [B]``,
    ``distance(q, nodes[n]) -> [n]`` (default Euclidean; used for nearest neighbours, and ``range``
    is in its units) and a :class:`CountingChecker` wrapping ``check_batch`` for edges.
    Interpolation is linear in the joint box (every planning joint has finite bounds). With the
    defaults and a ``robots.collision.StateValidity`` check, the iterations run in numba
    (:meth:`_solve_kernel`, the same search bit for bit); ``kernel=False`` keeps the Python loop."""

    def __init__(
        self,
        lower: np.ndarray,
        upper: np.ndarray,
        checker: CountingChecker,
        resolution: float,
        config: BiTRRTConfig = BiTRRTConfig(),
        cost: CostFn | None = None,
        sample: SampleFn | None = None,
        distance: DistanceFn | None = None,
        kernel: bool = True,
    ) -> None:
        self.lower = np.asarray(lower, dtype=np.float64)
        self.upper = np.asarray(upper, dtype=np.float64)
        self.checker = checker
        self.resolution = float(resolution)
        self.config = config
        extent = float(np.linalg.norm(self.upper - self.lower))
        self.range = config.range if config.range is not None else 0.2 * extent
        self.connect_range = config.connect_range if config.connect_range is not None else math.inf
        self.cost = cost if cost is not None else joint_limit_cost(self.lower, self.upper)
        span = self.upper - self.lower
        # rng.uniform(lower, upper) is lower + (upper - lower) * random(): the same draws, bit for
        # bit, without its per-call argument broadcasting
        self.sample = sample if sample is not None else (lambda rng: self.lower + span * rng.random(len(span)))
        self.distance = distance if distance is not None else euclidean
        # the numba iterations (planning._bitrrt_kernel) reproduce the default cost, sampler and
        # distance only, and the edge test of robots.collision.StateValidity (nothing may touch)
        from grnfactory.robots.collision import StateValidity

        # (exactly StateValidity: a subclass may test states or edges by other rules); kernel=False
        # keeps the Python loop (the reference the kernel is tested against)
        check = getattr(checker, "_check", None)
        native = kernel and cost is None and sample is None and distance is None
        self._world = check.world if native and type(check) is StateValidity else None
        self.temperature = config.init_temperature
        self.best_cost = math.inf
        self.worst_cost = -math.inf
        self.iterations = 0

    # --- T-RRT transition test ----------------------------------------------------------------
    def _note_cost(self, c: float) -> None:
        self.best_cost = min(self.best_cost, c)
        self.worst_cost = max(self.worst_cost, c)

    def transition_test(self, parent_cost: float, child_cost: float) -> bool:
        if child_cost > self.config.cost_threshold:
            return False
        dc = child_cost - parent_cost
        if dc <= 0.0:
            return True
        if math.exp(-dc / max(self.temperature, 1e-300)) > 0.5:
            cost_range = self.worst_cost - self.best_cost
            if cost_range > 1e-12:
                # exp(dc / (0.1 range)) overflows for a large rise over a small range: past 700 the
                # temperature is at its floor anyway
                self.temperature = max(self.temperature * math.exp(-min(dc / (0.1 * cost_range), 700.0)), 1e-300)
            return True
        self.temperature *= self.config.temp_change_factor
        return False

    # --- search -------------------------------------------------------------------------------
    def solve(
        self, start: np.ndarray, goal: np.ndarray, deadline: float, rng: np.random.Generator
    ) -> np.ndarray | None:
        """A path [T, dof] start -> goal whose edges are valid at ``resolution``, or None when the
        deadline (a :func:`time.thread_time` value: CPU seconds of the calling thread, so that
        the load of other processes cannot end a search early) or the iteration cap is reached
        first. Start and goal must already be known valid."""
        c_start, c_goal = (float(c) for c in self.cost(np.stack([start, goal])))
        self._note_cost(c_start)
        self._note_cost(c_goal)
        # The direct edge first: in free space this answers in one batched check.
        if self.checker.edge_valid(start, goal, self.resolution):
            return np.stack([start, goal])
        if self._world is not None:
            return self._solve_kernel(start, goal, c_start, c_goal, deadline, rng)
        trees = [_Tree(start, c_start, self.distance), _Tree(goal, c_goal, self.distance)]
        a = 0  # index of the tree extended this iteration (0 = start tree)
        while self.iterations < self.config.max_iterations:
            # the CPU clock is a system call (~5 us here, far more under a profiler): read it every
            # 8th iteration only; it is the backstop, the iteration cap is what ends a search
            if self.iterations % 8 == 0 and time.thread_time() >= deadline:
                break
            self.iterations += 1
            ta, tb = trees[a], trees[1 - a]
            q_rand = self.sample(rng)
            i_near, d = ta.nearest(q_rand)
            if d < 1e-12:
                a = 1 - a
                continue
            q_near = ta.nodes[i_near]
            q_new = q_near + (q_rand - q_near) * min(1.0, self.range / d)  # a step of `range` in `distance` units
            c_new = float(self.cost(q_new[None])[0])
            if not self.transition_test(float(ta.cost[i_near]), c_new) or not self.checker.edge_valid(
                q_near, q_new, self.resolution
            ):
                a = 1 - a
                continue
            self._note_cost(c_new)
            i_new = ta.add(q_new, i_near, c_new)
            # Connection attempt: the other tree's nearest node straight to the new node.
            j_near, dj = tb.nearest(q_new)
            if dj <= self.connect_range and self.transition_test(float(tb.cost[j_near]), c_new):
                if self.checker.edge_valid(tb.nodes[j_near], q_new, self.resolution):
                    pa = ta.branch(i_new)
                    pb = tb.branch(j_near)[::-1]
                    path = np.concatenate([pa, pb], axis=0) if a == 0 else np.concatenate([pb[::-1], pa[::-1]], axis=0)
                    return path
            a = 1 - a
        return None

    #: iterations per kernel call; the CPU clock is read between calls (a multiple of 8, so at a
    #: subset of the Python loop's reading points)
    CHUNK = 64

    def _solve_kernel(
        self,
        start: np.ndarray,
        goal: np.ndarray,
        c_start: float,
        c_goal: float,
        deadline: float,
        rng: np.random.Generator,
    ) -> np.ndarray | None:
        """:meth:`solve`'s loop in numba (planning._bitrrt_kernel.grow), CHUNK iterations a call:
        the same iterations, nodes, verdict, configurations checked and random draws (the chunk's
        draws are taken at once; on a connection or the cap, the generator is set back and moved
        on by exactly the draws used), so the generator's later draws are unchanged too. All of
        this while the CPU-time deadline does not bind: it is read every CHUNK iterations, not
        every 8th, so a search ended by the backstop may run up to CHUNK - 1 more iterations."""
        from grnfactory.planning._bitrrt_kernel import CAPPED, CONNECTED, grow

        assert self._world is not None
        dof = len(start)
        cap = self.config.max_iterations - self.iterations + 1
        nodes = [np.empty((cap, dof)), np.empty((cap, dof))]
        parent = [np.empty(cap, dtype=np.int64), np.empty(cap, dtype=np.int64)]
        cost = [np.empty(cap), np.empty(cap)]
        for t, (q, c) in enumerate(((start, c_start), (goal, c_goal))):
            nodes[t][0], parent[t][0], cost[t][0] = q, -1, c
        fstate = np.array([self.temperature, self.best_cost, self.worst_cost])
        istate = np.array([self.iterations, 0, 1, 1, 0, -1, -1], dtype=np.int64)
        mid = (self.lower + self.upper) / 2.0
        half = np.maximum((self.upper - self.lower) / 2.0, 1e-12)
        span = self.upper - self.lower
        world_args = self._world.edge_kernel_args()
        status = CAPPED
        while istate[0] < self.config.max_iterations:
            if time.thread_time() >= deadline:
                break
            before = int(istate[0])
            saved = rng.bit_generator.state
            draws = rng.random((self.CHUNK, dof))
            status = grow(
                draws, nodes[0], parent[0], cost[0], nodes[1], parent[1], cost[1], fstate, istate, self.lower, span,
                mid, half, float(self.range), float(self.connect_range), int(self.config.max_iterations),
                float(self.config.temp_change_factor), float(self.config.cost_threshold), float(self.resolution), 4,
                *world_args,
            )  # fmt: skip
            used = int(istate[0]) - before
            if used < self.CHUNK:  # give back the draws of iterations that did not run
                rng.bit_generator.state = saved
                rng.random((used, dof))
            if status != 0:
                break
        self.iterations = int(istate[0])
        self.temperature, self.best_cost, self.worst_cost = (float(x) for x in fstate)
        self.checker.n_checks += int(istate[4])
        if status != CONNECTED:
            return None
        a, i_new, j_near = int(istate[1]), int(istate[5]), int(istate[6])
        pa = _branch(nodes[a], parent[a], i_new)
        pb = _branch(nodes[1 - a], parent[1 - a], j_near)[::-1]
        return np.concatenate([pa, pb], axis=0) if a == 0 else np.concatenate([pb[::-1], pa[::-1]], axis=0)


def _branch(nodes: np.ndarray, parent: np.ndarray, i: int) -> np.ndarray:
    """Root -> node i of a tree in arrays, [k, dof] (as _Tree.branch)."""
    idx = []
    while i >= 0:
        idx.append(i)
        i = int(parent[i])
    return nodes[idx[::-1]].copy()
