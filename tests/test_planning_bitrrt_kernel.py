"""BiTRRT's numba iterations (planning._bitrrt_kernel) against its Python loop: on many queries
over random box scenes, both robots, the same path (bit for bit), iterations, configurations
checked, temperature and generator state afterwards, for connected, capped and direct queries."""

from __future__ import annotations

import numpy as np
import pytest

from grnfactory.planning.bitrrt import BiTRRT, BiTRRTConfig
from grnfactory.planning.path import CountingChecker
from grnfactory.robots import get_robot
from grnfactory.robots.collision import CollisionWorld, StateValidity
from grnfactory.robots.testing import random_box_scene


def _free(world: CollisionWorld, robot, rng: np.random.Generator, n: int) -> np.ndarray:
    q = robot.sample_configurations(8 * n, rng)
    return q[~world.collides(q)][:n]


def _run(world, robot, start, goal, seed: int, config: BiTRRTConfig, kernel: bool):
    checker = CountingChecker(StateValidity(world))
    planner = BiTRRT(robot.lower, robot.upper, checker, 0.05, config, kernel=kernel)
    rng = np.random.default_rng(seed)
    path = planner.solve(start, goal, float("inf"), rng)
    return path, planner.iterations, checker.n_checks, planner.temperature, rng.random(4)


@pytest.mark.parametrize("name", ["panda", "pr2_right"])
def test_kernel_iterations_equal_the_python_loop(name: str) -> None:
    robot = get_robot(name)
    rng = np.random.default_rng(7)
    seen = {"connected": 0, "capped": 0, "long": 0}
    for trial in range(6):
        world = CollisionWorld(robot, random_box_scene(robot, rng, n_boxes=25))
        q = _free(world, robot, rng, 8)
        for i in range(0, len(q) - 1, 2):
            cap = 40 if (trial + i) % 3 == 0 else 1500
            config = BiTRRTConfig(range=0.6, max_iterations=cap)
            py = _run(world, robot, q[i], q[i + 1], 100 * trial + i, config, kernel=False)
            nb = _run(world, robot, q[i], q[i + 1], 100 * trial + i, config, kernel=True)
            assert (py[0] is None) == (nb[0] is None)
            if py[0] is not None:
                assert np.array_equal(py[0], nb[0])
                seen["connected"] += 1
            else:
                seen["capped"] += 1
            assert py[1:4] == nb[1:4]
            assert np.array_equal(py[4], nb[4])  # the generator moved on by the same draws
            seen["long"] += py[1] > BiTRRT.CHUNK
    assert seen["connected"] >= 3 and seen["capped"] >= 2 and seen["long"] >= 2, seen


def test_kernel_used_only_for_the_default_search() -> None:
    """A custom cost, sampler or distance, or a check without a CollisionWorld, keeps the Python loop."""
    robot = get_robot("panda")
    world = CollisionWorld(robot, random_box_scene(robot, np.random.default_rng(0)))
    assert BiTRRT(robot.lower, robot.upper, CountingChecker(StateValidity(world)), 0.05)._world is world
    custom = BiTRRT(robot.lower, robot.upper, CountingChecker(StateValidity(world)), 0.05, cost=lambda q: q[:, 0])
    assert custom._world is None
    plain = BiTRRT(robot.lower, robot.upper, CountingChecker(lambda q: np.ones(len(q), bool)), 0.05)
    assert plain._world is None
