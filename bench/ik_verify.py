"""verify's IK re-check on fresh data: annotator stage 2 vs ``verify.exhaustive_ik_solved``.

For every movable object of freshly generated scenes (split and count given; the recipes' seeds),
every grasp candidate is solved by the annotator's ``ik.solve_ik_batch``; each candidate it leaves
unsolved goes through verify's independent exhaustive search with verify's per-object generator.
A disagreement is a candidate the annotator calls no_ik that verify solves (what ``verify``'s IK
check reports). Prints objects, candidates, no_ik count, disagreements and the time per object.

Usage: python bench/ik_verify.py --recipe panda-3d-4 --robot panda --split val --scenes 125
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from grnfactory.annotate import task_rng  # noqa: E402
from grnfactory.annotate.verify import exhaustive_ik_solved  # noqa: E402
from grnfactory.dataset.scenes_io import iter_scenes  # noqa: E402
from grnfactory.generate.dataset import generate_dataset  # noqa: E402
from grnfactory.recipes import load_recipe  # noqa: E402
from grnfactory.robots import get_robot, ik  # noqa: E402
from grnfactory.robots.grasps import sample_grasps  # noqa: E402
from grnfactory.robots.quiet import quiet_stdout  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--recipe", required=True)
    ap.add_argument("--robot", required=True)
    ap.add_argument("--split", default="val")
    ap.add_argument("--scenes", type=int, default=125)
    a = ap.parse_args()
    robot = get_robot(a.robot)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / a.recipe
        generate_dataset(load_recipe(a.recipe), out, splits=[a.split], n_scenes=a.scenes, workers=1, progress=False)
        n_obj = n_cand = n_no = n_dis = 0
        t_ann = t_ver = 0.0
        for s in iter_scenes(out):
            for o in s.movable:
                poses = np.concatenate([g.poses for g in sample_grasps(o, robot).values()])
                t = time.perf_counter()
                solved = np.array([len(x) > 0 for x in ik.solve_ik_batch(robot, poses)])
                t_ann += time.perf_counter() - t
                rng = np.random.default_rng(
                    [7919, *task_rng(robot.name, s.split, s.scene_id, o.id).integers(0, 2**31, 2)]
                )
                t = time.perf_counter()
                with quiet_stdout():
                    found = exhaustive_ik_solved(robot, poses[~solved], rng)
                t_ver += time.perf_counter() - t
                n_obj += 1
                n_cand += len(poses)
                n_no += int((~solved).sum())
                if found.any():
                    n_dis += int(found.sum())
                    print(f"DISAGREEMENT {s.scene_id}/{o.id}: {int(found.sum())} no_ik candidates solved by verify")
                if n_obj % 50 == 0:
                    print(f"  {n_obj} objects, {n_dis} disagreements so far", flush=True)
    print(
        f"{a.robot} on {a.recipe} {a.split} ({a.scenes} scenes): {n_obj} objects, {n_cand} candidates, "
        f"{n_no} no_ik, {n_dis} IK disagreements; annotator IK {1e3 * t_ann / n_obj:.1f} ms/object, "
        f"verify re-check {1e3 * t_ver / n_obj:.0f} ms/object",
        flush=True,
    )


if __name__ == "__main__":
    main()
