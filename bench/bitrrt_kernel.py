"""BiTRRT's numba iterations (planning._bitrrt_kernel) against its Python loop, in one run.

Random box scenes (robots.testing.random_box_scene, 25 boxes), pairs of collision-free
configurations, each query solved by both paths with the same seed: the script checks that both
give the same path (bit for bit), iterations, configurations checked and generator state, and
prints the CPU time of each and their ratio (best of ``--reps`` passes over the queries).

Usage: python bench/bitrrt_kernel.py [--scenes 6] [--pairs 4] [--reps 3] [--cap 1500]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from grnfactory.planning.bitrrt import BiTRRT, BiTRRTConfig  # noqa: E402
from grnfactory.planning.path import CountingChecker  # noqa: E402
from grnfactory.robots import get_robot  # noqa: E402
from grnfactory.robots.collision import CollisionWorld, StateValidity  # noqa: E402
from grnfactory.robots.testing import random_box_scene  # noqa: E402


def solve(world, robot, start, goal, seed: int, config: BiTRRTConfig, kernel: bool) -> tuple:
    checker = CountingChecker(StateValidity(world))
    planner = BiTRRT(robot.lower, robot.upper, checker, 0.05, config, kernel=kernel)
    rng = np.random.default_rng(seed)
    path = planner.solve(start, goal, float("inf"), rng)
    return path, planner.iterations, checker.n_checks, rng.random(2)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenes", type=int, default=6)
    ap.add_argument("--pairs", type=int, default=4)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--cap", type=int, default=1500, help="BiTRRT iteration cap")
    a = ap.parse_args()
    config = BiTRRTConfig(range=0.6, max_iterations=a.cap)
    for name in ("panda", "pr2_right"):
        robot = get_robot(name)
        rng = np.random.default_rng(7)
        queries = []
        for _ in range(a.scenes):
            world = CollisionWorld(robot, random_box_scene(robot, rng, n_boxes=25))
            q = robot.sample_configurations(16 * a.pairs, rng)
            q = q[~world.collides(q)][: 2 * a.pairs]
            queries += [(world, q[i], q[i + 1]) for i in range(0, len(q) - 1, 2)]
        solve(
            queries[0][0], robot, queries[0][1], queries[0][2], 0, config, True
        )  # compile / load the kernel outside the timer
        best = {False: float("inf"), True: float("inf")}
        iterations = solved = 0
        for _ in range(a.reps):
            results = {}
            for kernel in (False, True):
                t = time.process_time()
                results[kernel] = [solve(w, robot, s, g, i, config, kernel) for i, (w, s, g) in enumerate(queries)]
                best[kernel] = min(best[kernel], time.process_time() - t)
            for py, nb in zip(results[False], results[True]):
                same = (py[0] is None) == (nb[0] is None) and (py[0] is None or np.array_equal(py[0], nb[0]))
                if not same or py[1:3] != nb[1:3] or not np.array_equal(py[3], nb[3]):
                    raise SystemExit(f"{name}: the kernel and the Python loop differ")
            iterations = sum(r[1] for r in results[True])
            solved = sum(r[0] is not None for r in results[True])
        print(
            f"{name}: {len(queries)} queries ({solved} solved, {iterations} iterations), identical results; "
            f"CPU s Python loop {best[False]:.3f}, numba kernel {best[True]:.3f}: {best[False] / best[True]:.2f}x"
        )


if __name__ == "__main__":
    main()
