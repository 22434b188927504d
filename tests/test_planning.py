"""Planner tests on toy worlds: axis-aligned boxes in joint space (2-D and 7-D)."""

from __future__ import annotations

import numpy as np
import pytest

from grnfactory.errors import PlanningError
from grnfactory.planning import BiTRRTConfig, PlanStatus, densify, interpolate_edge, plan


class BoxWorld:
    """Obstacles = axis-aligned boxes (lo, hi) in joint space; records every batch size."""

    def __init__(self, boxes: list[tuple[list[float], list[float]]]) -> None:
        self.lo = np.array([b[0] for b in boxes], dtype=float)
        self.hi = np.array([b[1] for b in boxes], dtype=float)
        self.batches: list[int] = []

    def inside(self, q: np.ndarray) -> np.ndarray:
        q = np.atleast_2d(q)
        if len(self.lo) == 0:
            return np.zeros(len(q), dtype=bool)
        return np.any(np.all((q[:, None, :] >= self.lo) & (q[:, None, :] <= self.hi), axis=2), axis=1)

    def __call__(self, q: np.ndarray) -> np.ndarray:
        self.batches.append(len(q))
        return ~self.inside(q)


def assert_densely_valid(world: BoxWorld, path: np.ndarray, start: np.ndarray, goal: np.ndarray) -> None:
    """Independent check: the polyline sampled at 1e-3 per joint never enters a box."""
    np.testing.assert_allclose(path[0], start)
    np.testing.assert_allclose(path[-1], goal)
    assert not world.inside(densify(path, 1e-3)).any()


LO2, HI2 = np.array([-1.0, -1.0]), np.array([1.0, 1.0])
WALL = BoxWorld([([-0.1, -1.0], [0.1, 0.6])])  # a wall with a gap at the top
BACKEND_NAMES = ["bitrrt", "rrtconnect-ompl"]


def test_interpolate_edge_respects_resolution():
    s = interpolate_edge(np.zeros(3), np.array([0.1, -0.25, 0.05]), 0.01)
    assert len(s) == 26
    assert np.max(np.abs(np.diff(s, axis=0))) <= 0.01 + 1e-12
    np.testing.assert_allclose(s[-1], [0.1, -0.25, 0.05])


@pytest.mark.parametrize("backend", BACKEND_NAMES)
def test_free_space_direct(backend):
    world = BoxWorld([])
    start, goal = np.array([-0.5, -0.5]), np.array([0.7, 0.4])
    r = plan(start, goal, LO2, HI2, world, 0.05, 1.0, np.random.default_rng(0), backend)
    assert r.status is PlanStatus.FEASIBLE and r.feasible
    assert_densely_valid(world, r.path, start, goal)
    assert r.dense_resolution == 0.01 and r.budget_s == 1.0 and r.planner == backend


def test_bitrrt_edges_are_checked_in_one_batch():
    world = BoxWorld([])
    r = plan(np.array([-0.9, 0.0]), np.array([0.9, 0.0]), LO2, HI2, world, 0.01, 1.0, np.random.default_rng(0))
    assert r.feasible
    # start+goal, then the 1.8 rad edge at 0.01 (180 states) as every 4th state then the rest,
    # then the whole path re-checked densely in one call
    assert world.batches == [2, 45, 135, 181]


@pytest.mark.parametrize("backend", BACKEND_NAMES)
def test_around_a_wall_2d(backend):
    world = BoxWorld([([-0.1, -1.0], [0.1, 0.6])])
    start, goal = np.array([-0.5, 0.0]), np.array([0.5, 0.0])
    r = plan(start, goal, LO2, HI2, world, 0.02, 5.0, np.random.default_rng(1), backend)
    assert r.status is PlanStatus.FEASIBLE
    assert len(r.path) >= 3  # the straight line is blocked
    assert_densely_valid(world, r.path, start, goal)
    assert np.max(r.path[:, 1]) > 0.6  # it went over the wall


def test_around_a_box_7d():
    world = BoxWorld([([-0.4] * 7, [0.4] * 7)])
    lo, hi = -np.ones(7) * 2, np.ones(7) * 2
    start, goal = -np.ones(7), np.ones(7)
    for seed in range(3):
        r = plan(start, goal, lo, hi, world, 0.05, 5.0, np.random.default_rng(seed))
        assert r.status is PlanStatus.FEASIBLE
        assert_densely_valid(world, r.path, start, goal)


def test_fine_resolution_still_connects():
    # The connection range does not shrink with the checking resolution (OMPL's C++ BiTRRT does).
    world = BoxWorld([([-0.1, -1.0], [0.1, 0.6])])
    r = plan(np.array([-0.5, 0.0]), np.array([0.5, 0.0]), LO2, HI2, world, 0.001, 10.0, np.random.default_rng(2))
    assert r.status is PlanStatus.FEASIBLE


def test_thin_wall_missed_by_coarse_resolution_is_caught():
    # 0.03-thick wall: edges checked at 0.2 can jump it; the dense re-check (0.01) must catch that.
    world = BoxWorld([([-0.015, -1.0], [0.015, 0.8])])
    start, goal = np.array([-0.5, 0.0]), np.array([0.5, 0.0])
    r = plan(start, goal, LO2, HI2, world, 0.2, 10.0, np.random.default_rng(3))
    assert r.status is PlanStatus.FEASIBLE
    assert_densely_valid(world, r.path, start, goal)


@pytest.mark.parametrize("backend", BACKEND_NAMES)
def test_invalid_start_and_goal(backend):
    world = BoxWorld([([-0.1, -0.1], [0.1, 0.1])])
    rng = np.random.default_rng(0)
    inside, free = np.zeros(2), np.array([0.5, 0.5])
    assert plan(inside, free, LO2, HI2, world, 0.05, 1.0, rng, backend).status is PlanStatus.INVALID_START
    assert plan(free, inside, LO2, HI2, world, 0.05, 1.0, rng, backend).status is PlanStatus.INVALID_GOAL
    out = np.array([1.5, 0.0])
    r = plan(out, free, LO2, HI2, world, 0.05, 1.0, rng, backend)
    assert r.status is PlanStatus.INVALID_START and "bounds" in r.message
    assert plan(free, out, LO2, HI2, world, 0.05, 1.0, rng, backend).status is PlanStatus.INVALID_GOAL


@pytest.mark.parametrize("backend", BACKEND_NAMES)
def test_unreachable_goal_is_timeout_not_infeasible(backend):
    # The goal sits in a free pocket enclosed by a closed shell: no path exists, and a sampling
    # planner can only say that its budget ran out.
    shell = [([0.2, 0.2], [0.8, 0.3]), ([0.2, 0.7], [0.8, 0.8]), ([0.2, 0.2], [0.3, 0.8]), ([0.7, 0.2], [0.8, 0.8])]
    world = BoxWorld(shell)
    r = plan(
        np.array([-0.5, -0.5]),
        np.array([0.5, 0.5]),
        LO2,
        HI2,
        world,
        0.02,
        0.3,
        np.random.default_rng(0),
        backend,
        config=BiTRRTConfig(max_iterations=10**9),
    )
    assert r.status is PlanStatus.TIMEOUT and r.undecided and not r.feasible
    assert r.path is None
    assert r.time_s >= 0.25 and r.budget_s == 0.3  # (time_s is wall time: no upper bound on a loaded machine)


def test_iteration_cap_is_timeout():
    shell = [([0.2, 0.2], [0.8, 0.3]), ([0.2, 0.7], [0.8, 0.8]), ([0.2, 0.2], [0.3, 0.8]), ([0.7, 0.2], [0.8, 0.8])]
    r = plan(
        np.array([-0.5, -0.5]),
        np.array([0.5, 0.5]),
        LO2,
        HI2,
        BoxWorld(shell),
        0.02,
        60.0,
        np.random.default_rng(0),
        config=BiTRRTConfig(max_iterations=50),
    )
    assert r.status is PlanStatus.TIMEOUT and r.iterations == 50 and r.time_s < 30


def test_budget_is_cpu_time_so_a_stalled_machine_does_not_end_the_search():
    # Each check sleeps 20 ms (wall time, no CPU): 40 iterations take >= 0.8 s of wall time but far
    # less than the 0.3 s budget of CPU time, so the iteration cap, not the budget, must end the
    # search. With a wall-clock deadline this stopped after ~15 iterations: labels then depended
    # on how loaded the machine was.
    import time

    shell = BoxWorld(
        [([0.2, 0.2], [0.8, 0.3]), ([0.2, 0.7], [0.8, 0.8]), ([0.2, 0.2], [0.3, 0.8]), ([0.7, 0.2], [0.8, 0.8])]
    )

    def stalled(q: np.ndarray) -> np.ndarray:
        time.sleep(0.02)
        return shell(q)

    r = plan(np.array([-0.5, -0.5]), np.array([0.5, 0.5]), LO2, HI2, stalled, 0.02, 0.3, np.random.default_rng(0),
             config=BiTRRTConfig(max_iterations=40))  # fmt: skip
    assert r.status is PlanStatus.TIMEOUT and r.iterations == 40 and r.time_s >= 0.8


def test_bitrrt_is_deterministic_given_rng():
    world = BoxWorld([([-0.1, -1.0], [0.1, 0.6])])
    args = (np.array([-0.5, 0.0]), np.array([0.5, 0.0]), LO2, HI2, world, 0.02, 10.0)
    a = plan(*args, np.random.default_rng(7))
    b = plan(*args, np.random.default_rng(7))
    c = plan(*args, np.random.default_rng(8))
    np.testing.assert_array_equal(a.path, b.path)
    assert a.path.shape != c.path.shape or not np.array_equal(a.path, c.path)


def test_misuse_raises_planning_error():
    world = BoxWorld([])
    rng = np.random.default_rng(0)
    with pytest.raises(PlanningError, match="unknown planner backend 'rrt'; known: bitrrt, rrtconnect-ompl"):
        plan(np.zeros(2), np.ones(2) * 0.5, LO2, HI2, world, 0.05, 1.0, rng, "rrt")
    with pytest.raises(PlanningError, match="start must be a vector of length 2"):
        plan(np.zeros(3), np.ones(2) * 0.5, LO2, HI2, world, 0.05, 1.0, rng)
    with pytest.raises(PlanningError, match="positive"):
        plan(np.zeros(2), np.ones(2) * 0.5, LO2, HI2, world, 0.0, 1.0, rng)


def test_planning_package_imports_no_heavy_backend():
    import subprocess
    import sys

    code = "import sys, grnfactory.planning; print(any(m in sys.modules for m in ('ompl', 'pybullet', 'fcl', 'torch')))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_bitrrt_runs_on_custom_callables():
    # Weighted distance, a sampler restricted to the upper half, and a uniform cost (then the
    # transition test always passes: RRT-Connect-like behaviour).
    import time

    from grnfactory.planning import BiTRRT, CountingChecker

    world = BoxWorld([([-0.1, -1.0], [0.1, 0.6])])
    checker = CountingChecker(world)
    w = np.array([1.0, 3.0])
    planner = BiTRRT(
        LO2,
        HI2,
        checker,
        0.02,
        BiTRRTConfig(range=0.3),
        cost=lambda q: np.zeros(len(np.atleast_2d(q))),
        sample=lambda rng: rng.uniform([-1.0, 0.0], [1.0, 1.0]),
        distance=lambda q, nodes: np.sqrt(np.sum(w * (nodes - q) ** 2, axis=1)),
    )
    start, goal = np.array([-0.5, 0.0]), np.array([0.5, 0.0])
    path = planner.solve(start, goal, time.perf_counter() + 5.0, np.random.default_rng(4))
    assert path is not None and planner.temperature == BiTRRTConfig().init_temperature  # never uphill
    assert_densely_valid(world, densify(path, 0.02), start, goal)
    assert checker.n_checks > 0 and max(world.batches) > 1


def test_rounding_outside_the_limits_is_no_invalid_goal():
    # IK and Cartesian following accept configurations JOINT_LIMIT_TOL outside the limits; the
    # planner must treat them the same (clipped), not as an INVALID_GOAL "proof".
    from grnfactory.planning import JOINT_LIMIT_TOL, PlanStatus, plan

    lower, upper = -np.ones(3), np.ones(3)
    start = np.zeros(3)
    goal = np.array([1.0 + 0.5 * JOINT_LIMIT_TOL, 0.2, -1.0 - 0.5 * JOINT_LIMIT_TOL])
    r = plan(start, goal, lower, upper, lambda q: np.ones(len(q), bool), 0.05, 1.0, np.random.default_rng(0))
    assert r.status is PlanStatus.FEASIBLE
    assert np.all(r.path >= lower) and np.all(r.path <= upper)
    far = goal + np.array([2 * JOINT_LIMIT_TOL, 0, 0])
    assert (
        plan(start, far, lower, upper, lambda q: np.ones(len(q), bool), 0.05, 1.0, np.random.default_rng(0)).status
        is PlanStatus.INVALID_GOAL
    )


def test_transition_test_survives_a_huge_cost_rise_over_a_tiny_range():
    """A cost rise far above the seen cost range once overflowed math.exp in the temperature update
    (OverflowError inside a planning query); the temperature now bottoms out at a tiny positive value."""
    from grnfactory.planning.bitrrt import BiTRRT
    from grnfactory.planning.path import CountingChecker

    lo, hi = np.zeros(2), np.ones(2)
    p = BiTRRT(lo, hi, CountingChecker(lambda q: np.ones(len(q), dtype=bool)), 0.01)
    p.best_cost, p.worst_cost = 0.0, 1e-9
    p.temperature = 1e300  # accept the rise, then cool by exp(-min(rise / (0.1 range), 700))
    assert p.transition_test(0.0, 1.0) is True
    assert 0.0 < p.temperature == pytest.approx(1e300 * np.exp(-700.0))
