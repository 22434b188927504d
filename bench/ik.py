"""Stage-2 IK on real grasp candidates: the old fixed-grid library path vs the exhaustive search.

Generates test scenes of panda-3d-4 and pr2-3d-4 (seeded by the recipes), samples every grasp
candidate of every movable object, and solves them (one process, warm) with
- old: ``ik.solve_ik_library`` (geofikpy / pr2-ikfast at the fixed 48 / 6x16 free-parameter grid,
  one call per candidate), the annotator's stage 2 before annotator v2;
- new: ``ik.solve_ik_batch`` (closed-form numba IK, reach proof, adaptive refinement), one call
  per object, as the pipeline calls it.
Prints ms per candidate and per object for both, the ratio, and how many candidates changed label
(no_ik -> solved, and the reverse, which must be 0).

Usage: python bench/ik.py [--panda-scenes 30] [--pr2-scenes 30]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from grnfactory.dataset.scenes_io import iter_scenes  # noqa: E402
from grnfactory.generate.dataset import generate_dataset  # noqa: E402
from grnfactory.recipes import load_recipe  # noqa: E402
from grnfactory.robots import get_robot, ik  # noqa: E402
from grnfactory.robots.grasps import sample_grasps  # noqa: E402
from grnfactory.robots.quiet import quiet_stdout  # noqa: E402


def candidates(recipe: str, robot_name: str, n: int, root: Path) -> list[np.ndarray]:
    """Per object: its candidate TCP poses [N,4,4] (all grasp types)."""
    out = root / recipe
    generate_dataset(load_recipe(recipe), out, splits=["test"], n_scenes=n, workers=1, progress=False)
    robot = get_robot(robot_name)
    objs = []
    for s in iter_scenes(out):
        for o in s.movable:
            objs.append(np.concatenate([g.poses for g in sample_grasps(o, robot).values()]))
    return objs


def compare(robot_name: str, objs: list[np.ndarray]) -> None:
    robot = get_robot(robot_name)
    with quiet_stdout():  # warm-up: every numba kernel compiled (or loaded from cache), library imports
        for o in objs[:5]:
            ik.solve_ik_batch(robot, o)
        ik.solve_ik_library(robot, objs[0][0])
    n_c = sum(len(o) for o in objs)
    t = time.perf_counter()
    with quiet_stdout():
        old = [np.array([len(ik.solve_ik_library(robot, T)) > 0 for T in o]) for o in objs]
    t_old = time.perf_counter() - t
    per_obj = []
    new = []
    for o in objs:
        t = time.perf_counter()
        new.append(np.array([len(s) > 0 for s in ik.solve_ik_batch(robot, o)]))
        per_obj.append(time.perf_counter() - t)
    t_new = float(np.sum(per_obj))
    o_, n_ = np.concatenate(old), np.concatenate(new)
    print(
        f"{robot_name}: {len(objs)} objects, {n_c} candidates; old {1e3 * t_old / n_c:.3f} ms/cand "
        f"({1e3 * t_old / len(objs):.1f} ms/object), new {1e3 * t_new / n_c:.3f} ms/cand "
        f"({1e3 * t_new / len(objs):.1f} ms/object mean, max {1e3 * max(per_obj):.0f}); old/new {t_old / t_new:.2f}x"
    )
    print(
        f"  solved: old {int(o_.sum())}, new {int(n_.sum())}; no_ik -> solved {int((~o_ & n_).sum())}, "
        f"solved -> no_ik {int((o_ & ~n_).sum())} (must be 0); reach-proven {int(ik.reach_excluded(robot, np.concatenate(objs)).sum())}"
    )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--panda-scenes", type=int, default=30)
    ap.add_argument("--pr2-scenes", type=int, default=30)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        if a.panda_scenes:
            compare("panda", candidates("panda-3d-4", "panda", a.panda_scenes, root))
        if a.pr2_scenes:
            objs = candidates("pr2-3d-4", "pr2_right", a.pr2_scenes, root)
            compare("pr2_right", objs)


if __name__ == "__main__":
    main()
