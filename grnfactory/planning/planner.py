"""``plan()``: one joint-space query on either backend, with validation and a dense re-check.

Every path a backend returns is re-checked densely (per-joint step <= ``dense_resolution``,
default 0.01 rad / m) in one batch before the verdict is FEASIBLE. If the dense re-check fails
(an obstacle thinner than the planning resolution), BiTRRT re-plans at half the resolution within
the remaining budget; OMPL is re-run once at the dense resolution. Shortcutting uses the planning
resolution for its candidate edges and the result is re-checked densely like any path.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from grnfactory.errors import PlanningError
from grnfactory.planning.bitrrt import BiTRRT, BiTRRTConfig, CostFn
from grnfactory.planning.path import CountingChecker, path_valid, shortcut
from grnfactory.planning.result import JOINT_LIMIT_TOL, PlanResult, PlanStatus

BACKENDS: tuple[str, ...] = ("bitrrt", "rrtconnect-ompl")
DENSE_RESOLUTION = 0.01


def _as_vector(name: str, v: np.ndarray, dof: int | None = None) -> np.ndarray:
    a = np.asarray(v, dtype=np.float64)
    if a.ndim != 1 or (dof is not None and len(a) != dof):
        raise PlanningError(
            f"{name} must be a vector of length {dof if dof is not None else 'dof'}, got shape {a.shape}"
        )
    if not np.all(np.isfinite(a)):
        raise PlanningError(f"{name} contains non-finite values")
    return a


def plan(
    start: np.ndarray,
    goal: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    check_batch: Callable[[np.ndarray], np.ndarray],
    resolution: float,
    budget_s: float,
    rng: np.random.Generator,
    backend: str = "bitrrt",
    *,
    dense_resolution: float = DENSE_RESOLUTION,
    config: BiTRRTConfig | None = None,
    cost: CostFn | None = None,
    shortcut_attempts: int = 30,
) -> PlanResult:
    """Plan a collision-free joint path start -> goal.

    Args:
        start, goal: [dof] configurations; lower, upper: [dof] joint bounds.
        check_batch: [B, dof] -> [B] bool, True = valid (collision-free).
        resolution: max per-joint step of the edge checks while planning (rad / m).
        budget_s: budget (s) in CPU seconds of the calling thread (:func:`time.thread_time`), not
            wall time, so that another process's load cannot turn a query into a timeout (BiTRRT's
            iteration cap is the first limit; this is the backstop); OMPL's own solve takes what is
            left of it as a wall-clock limit. backend: "bitrrt" (default) or "rrtconnect-ompl".
        rng: the query's generator (BiTRRT is fully determined by it; see ompl_backend for OMPL).
        dense_resolution: max per-joint step of the final re-check (<= resolution is enforced).
        config, cost: BiTRRT tuning and state cost; shortcut_attempts: random shortcut tries.

    Returns a PlanResult; TIMEOUT when the budget or iteration cap ran out (undecided).
    Raises PlanningError on misuse (shapes, unknown backend, non-positive resolution/budget).
    """
    t0 = time.perf_counter()
    if backend not in BACKENDS:
        raise PlanningError(f"unknown planner backend {backend!r}; known: {', '.join(BACKENDS)}")
    lower = _as_vector("lower", lower)
    dof = len(lower)
    upper = _as_vector("upper", upper, dof)
    start = _as_vector("start", start, dof)
    goal = _as_vector("goal", goal, dof)
    if resolution <= 0 or budget_s <= 0 or dense_resolution <= 0:
        raise PlanningError("resolution, dense_resolution and budget_s must be positive")
    dense_resolution = min(dense_resolution, resolution)
    checker = CountingChecker(check_batch)

    def result(
        status: PlanStatus, path: np.ndarray | None = None, iterations: int = 0, message: str = ""
    ) -> PlanResult:
        return PlanResult(
            status,
            path,
            time.perf_counter() - t0,
            float(budget_s),
            checker.n_checks,
            backend,
            iterations,
            message,
            dense_resolution,
        )

    def in_bounds(q: np.ndarray) -> bool:
        return bool(np.all(q >= lower - JOINT_LIMIT_TOL) and np.all(q <= upper + JOINT_LIMIT_TOL))

    start_ok, goal_ok = in_bounds(start), in_bounds(goal)
    start, goal = np.clip(start, lower, upper), np.clip(goal, lower, upper)  # within tolerance: onto the limits
    ends = checker(np.stack([start, goal]))
    if not start_ok or not ends[0]:
        return result(PlanStatus.INVALID_START, message="start out of bounds" if not start_ok else "start in collision")
    if not goal_ok or not ends[1]:
        return result(PlanStatus.INVALID_GOAL, message="goal out of bounds" if not goal_ok else "goal in collision")

    deadline = time.thread_time() + budget_s  # CPU seconds of this thread (see budget_s)
    iterations = 0
    res = float(resolution)
    if backend == "bitrrt":
        while True:
            planner = BiTRRT(lower, upper, checker, res, config or BiTRRTConfig(), cost=cost)
            path = planner.solve(start, goal, deadline, rng)
            iterations += planner.iterations
            if path is None:
                return result(PlanStatus.TIMEOUT, iterations=iterations, message="budget or iteration cap spent")
            path = shortcut(path, checker, res, rng, shortcut_attempts)
            if path_valid(path, checker, dense_resolution):
                return result(PlanStatus.FEASIBLE, path, iterations)
            if res <= dense_resolution or time.thread_time() >= deadline:
                return result(PlanStatus.TIMEOUT, iterations=iterations, message="no densely valid path within budget")
            res = max(res / 2.0, dense_resolution)
    from grnfactory.planning.ompl_backend import solve_rrtconnect

    for attempt_res in (res, dense_resolution):
        remaining = deadline - time.thread_time()
        if remaining <= 0:
            break
        name, path = solve_rrtconnect(start, goal, lower, upper, checker, attempt_res, remaining, rng)
        if path is None:
            if name in ("TIMEOUT", "APPROXIMATE_SOLUTION"):
                return result(PlanStatus.TIMEOUT, message=f"OMPL {name}")
            return result(PlanStatus.ERROR, message=f"OMPL {name}")
        path = shortcut(path, checker, attempt_res, rng, shortcut_attempts)
        if path_valid(path, checker, dense_resolution):
            return result(PlanStatus.FEASIBLE, path)
        if attempt_res <= dense_resolution:
            break
    return result(PlanStatus.TIMEOUT, message="no densely valid path within budget")
