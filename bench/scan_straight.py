"""Consistency of the complete straight-path search with the fast follower (development scan).

For generated scenes of a recipe and every candidate past stage 3, runs BOTH the fast follower
(approach + lift, certified) and the complete search without seeds, and counts:
- search proves approach/lift while the follower has a certified straight motion: a FALSE proof
  (must be 0);
- follower fails, search finds a path (the cases the old annotator labelled infeasible).
Usage: python bench/scan_straight.py RECIPE ROBOT N_SCENES [SPLIT]
"""

from __future__ import annotations

import sys
import time
from collections import Counter

import numpy as np


def main() -> None:
    from grnfactory.annotate import ObjectAnnotator, default_params
    from grnfactory.annotate.pipeline import STAGES
    from grnfactory.generate import generate_scene
    from grnfactory.labels import Outcome
    from grnfactory.recipes import load_recipe
    from grnfactory.robots import get_robot

    recipe, robot_name, n = sys.argv[1], sys.argv[2], int(sys.argv[3])
    split = sys.argv[4] if len(sys.argv) > 4 else "val"
    rec, robot = load_recipe(recipe), get_robot(robot_name)
    tally: Counter[str] = Counter()
    t0 = time.perf_counter()
    for i in range(n):
        scene = generate_scene(rec, split, i)
        ann = ObjectAnnotator(robot, scene, default_params(robot_name))
        for obj in scene.movable:
            cands = ann._stages_1_to_3(obj, np.random.default_rng(0), dict.fromkeys(STAGES, 0.0))
            for c in (c for c in cands if c.outcome is None):
                ann._approach(obj.id, [(c, s) for s in c.free])
                ok = [s for s in c.free if c.approach[s] is not None]
                ann._lift(obj, [(c, s) for s in ok])
                follower = any(c.lift[s] is not None for s in ok)
                verdict = ann.straight.search(obj, c.pose, c.pregrasp).outcome
                tally[f"follower {'ok' if follower else 'failed'} / search {verdict.value}"] += 1
                if follower and verdict in (Outcome.APPROACH, Outcome.LIFT):
                    print(f"FALSE PROOF {split} scene {i} {obj.id} {c.grasp_type} {c.index}: {verdict.value}")
                if not follower and verdict is Outcome.FEASIBLE:
                    print(f"{split} scene {i} {obj.id} {c.grasp_type} {c.index}: follower failed, search feasible")
    for k, v in sorted(tally.items()):
        print(f"{k}: {v}")
    print(f"{time.perf_counter() - t0:.1f} s for {n} scenes")


if __name__ == "__main__":
    main()
