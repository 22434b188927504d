"""Acceptance 2 of issue 9: does a 10x planning budget flip action labels?

Generates ``--scenes`` test scenes of a recipe, annotates every object with the default
parameters, then re-annotates every object whose action is infeasible or undecided with the
planning budget (CPU-time backstop and BiTRRT iteration cap) multiplied by ``--factor``, and
reports how many action labels flip (feasible / infeasible / undecided), per robot, plus the
undecided rate of the first run.

Usage: python bench/rebudget.py --recipe panda-3d-4 --robot panda --scenes 75 [--factor 10] [--seed N]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from grnfactory.annotate import ObjectAnnotator, default_params, task_rng  # noqa: E402
from grnfactory.dataset.scenes_io import iter_scenes  # noqa: E402
from grnfactory.generate.dataset import generate_dataset  # noqa: E402
from grnfactory.recipes import load_recipe  # noqa: E402
from grnfactory.robots import get_robot  # noqa: E402
from grnfactory.robots.quiet import quiet_stdout  # noqa: E402


def verdict(a) -> str:
    return "feasible" if a.action_feasible else "undecided" if a.action_undecided else "infeasible"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--recipe", default="panda-3d-4")
    ap.add_argument("--robot", default="panda")
    ap.add_argument("--scenes", type=int, default=75)
    ap.add_argument("--factor", type=float, default=10.0)
    ap.add_argument("--split", default="test")
    ap.add_argument("--seed", type=int, default=None, help="override the recipe's split seed (fresh scenes)")
    a = ap.parse_args()
    robot = get_robot(a.robot)
    base = default_params(a.robot)
    big = replace(
        base,
        plan_budget_s=base.plan_budget_s * a.factor,
        plan_max_iterations=int(base.plan_max_iterations * a.factor),
    )
    t0 = time.perf_counter()
    n = flips = undecided = redone = 0
    changes: dict[str, int] = {}
    with tempfile.TemporaryDirectory() as d:
        root = Path(d) / a.recipe
        generate_dataset(
            load_recipe(a.recipe), root, splits=[a.split], n_scenes=a.scenes, workers=1, seed=a.seed, progress=False
        )
        for s in iter_scenes(root):
            ann, ann_big = ObjectAnnotator(robot, s, base), None
            for o in s.movable:
                with quiet_stdout():
                    first = ann.annotate(o.id, task_rng(a.robot, s.split, s.scene_id, o.id))
                n += 1
                v1 = verdict(first)
                undecided += v1 == "undecided"
                if v1 == "feasible":
                    continue
                ann_big = ann_big or ObjectAnnotator(robot, s, big, world=ann.world)
                with quiet_stdout():
                    second = ann_big.annotate(o.id, task_rng(a.robot, s.split, s.scene_id, o.id))
                redone += 1
                v2 = verdict(second)
                if v2 != v1:
                    flips += 1
                    key = f"{v1} -> {v2}"
                    changes[key] = changes.get(key, 0) + 1
                    print(f"flip {s.scene_id}/{o.id}: {key} ({first.failing_stage} -> {second.failing_stage})")
    print(
        f"{a.recipe} ({a.robot}), {n} objects of {a.scenes} {a.split} scenes: undecided {undecided} "
        f"({100 * undecided / max(n, 1):.2f}%); re-annotated {redone} infeasible/undecided with {a.factor:g}x "
        f"planning budget: {flips} action labels flip ({100 * flips / max(n, 1):.2f}% of objects; target <= 0.5%) "
        f"{changes}; {time.perf_counter() - t0:.0f} s"
    )


if __name__ == "__main__":
    main()
