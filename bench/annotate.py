"""Annotation speed and planner-backend agreement, all figures measured in this one run.

1. ms per object per core (one process, inline) on panda-3d-4 and pr2-3d-4 test scenes, with the
   share of time per pipeline stage; target <= 150 ms on panda-3d-4 (the paper: ~600 ms);
2. the speed-up of `annotate_dataset` with 2 workers over 1 on the same scenes (pool start-up
   included; it is part of what a user waits for);
3. >= 200 home -> pre-grasp pick queries drawn from generated panda-3d-4 scenes (the first
   candidate of each type passing stages 1-4), solved by BiTRRT and by OMPL RRTConnect with the
   same budget: how often they agree on solvability, which is faster, how many contradictory
   proofs (one finds a path, the other claims a proof of infeasibility: must be 0) and how often one
   is undecided (timeout / error) where the other solves.

Usage: python bench/annotate.py [--panda-scenes 40] [--pr2-scenes 15] [--queries 200] [--speedup-scenes 24]
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from grnfactory.annotate import ObjectAnnotator, annotate_dataset, default_params, task_rng  # noqa: E402
from grnfactory.annotate.pipeline import _bitrrt_config  # noqa: E402
from grnfactory.dataset.scenes_io import iter_scenes  # noqa: E402
from grnfactory.generate.dataset import generate_dataset  # noqa: E402
from grnfactory.planning import PlanStatus, plan  # noqa: E402
from grnfactory.recipes import load_recipe  # noqa: E402
from grnfactory.robots import get_robot  # noqa: E402
from grnfactory.robots.quiet import quiet_stdout  # noqa: E402


def make_scenes(recipe: str, n: int, root: Path) -> Path:
    out = root / recipe
    generate_dataset(load_recipe(recipe), out, splits=["test"], n_scenes=n, workers=1, progress=False)
    return out


def per_core(root: Path, robot_name: str) -> dict:
    robot = get_robot(robot_name)
    params = default_params(robot_name)
    scenes = list(iter_scenes(root))
    with quiet_stdout():  # warm-up: numba kernels, IK libraries
        ObjectAnnotator(robot, scenes[0], params).annotate(scenes[0].movable[0].id, np.random.default_rng(0))
    times, stages = [], defaultdict(float)
    feasible = 0
    t_all = time.perf_counter()
    for s in scenes:
        t0 = time.perf_counter()
        ann = ObjectAnnotator(robot, s, params)
        build = time.perf_counter() - t0
        for k, o in enumerate(s.movable):
            with quiet_stdout():
                a = ann.annotate(o.id, task_rng(robot_name, s.split, s.scene_id, o.id))
            times.append(a.planning_time_s + (build if k == 0 else 0.0))
            feasible += a.action_feasible
            for st, v in a.stage_times_s.items():
                stages[st] += v
            stages["world"] += build if k == 0 else 0.0
    wall = time.perf_counter() - t_all
    return {
        "n": len(times),
        "median_ms": 1e3 * float(np.median(times)),
        "mean_ms": 1e3 * wall / len(times),
        "stages": dict(stages),
        "feasible": feasible,
    }


def speedup(root: Path, robot_name: str, tmp: Path, repeats: int = 2) -> list[tuple[int, float, float]]:
    """(workers, wall s, 1-min load average before) per run; 1 and 2 workers alternate so that a
    load change on the shared machine hits both (the workers are forkserver children, so their CPU
    time is not visible to getrusage here)."""
    import os

    out = []
    for r in range(repeats):
        for w in (1, 2):
            d = tmp / f"speed{w}-{r}"
            shutil.copytree(root, d)
            load = os.getloadavg()[0]
            t = time.perf_counter()
            annotate_dataset(d, robot_name, workers=w, progress=False)
            out.append((w, time.perf_counter() - t, load))
    return out


def backend_comparison(root: Path, n_queries: int, budget_s: float) -> dict:
    robot = get_robot("panda")
    params = default_params("panda")
    queries = []
    for s in iter_scenes(root):
        ann = ObjectAnnotator(robot, s, params)
        if not ann.home_valid():
            continue
        for o in s.movable:
            with quiet_stdout():
                for g, q in ann.pick_queries(o.id, task_rng("panda", s.split, s.scene_id, o.id)):
                    queries.append((ann, g, q))
        if len(queries) >= n_queries:
            break
    res = {"bitrrt": [], "rrtconnect-ompl": []}
    direct = []
    for i, (ann, _g, q) in enumerate(queries):
        from grnfactory.planning.path import CountingChecker

        direct.append(CountingChecker(ann._valid).edge_valid(ann.home, q, params.dense_resolution))
        for backend in res:
            r = plan(
                ann.home,
                q,
                ann.lower,
                ann.upper,
                ann._valid,
                params.plan_resolution,
                budget_s,
                np.random.default_rng(i),
                backend,
                dense_resolution=params.dense_resolution,
                config=_bitrrt_config(params),
            )  # BiTRRT exactly as annotation runs it
            res[backend].append((r.status, r.time_s))
    a = np.array([s is PlanStatus.FEASIBLE for s, _ in res["bitrrt"]])
    b = np.array([s is PlanStatus.FEASIBLE for s, _ in res["rrtconnect-ompl"]])
    ta = np.array([t for _, t in res["bitrrt"]])
    tb = np.array([t for _, t in res["rrtconnect-ompl"]])
    direct_a = np.array(direct)
    hard = ~direct_a
    proof = (PlanStatus.INFEASIBLE, PlanStatus.INVALID_START, PlanStatus.INVALID_GOAL)
    sa = [st for st, _ in res["bitrrt"]]
    sb = [st for st, _ in res["rrtconnect-ompl"]]
    contradictions = sum(
        (x is PlanStatus.FEASIBLE and y in proof) or (y is PlanStatus.FEASIBLE and x in proof) for x, y in zip(sa, sb)
    )
    undecided = (PlanStatus.TIMEOUT, PlanStatus.ERROR)
    a_times_out_b_solves = sum(x in undecided and y is PlanStatus.FEASIBLE for x, y in zip(sa, sb))
    b_times_out_a_solves = sum(y in undecided and x is PlanStatus.FEASIBLE for x, y in zip(sa, sb))
    return {
        "n": len(queries),
        "agree": float(np.mean(a == b)),
        "feasible_bitrrt": int(a.sum()),
        "feasible_ompl": int(b.sum()),
        "median_ms_bitrrt": 1e3 * float(np.median(ta)),
        "median_ms_ompl": 1e3 * float(np.median(tb)),
        "total_s_bitrrt": float(ta.sum()),
        "total_s_ompl": float(tb.sum()),
        "n_hard": int(hard.sum()),
        "hard_median_ms_bitrrt": 1e3 * float(np.median(ta[hard])) if hard.any() else float("nan"),
        "hard_median_ms_ompl": 1e3 * float(np.median(tb[hard])) if hard.any() else float("nan"),
        "hard_agree": float(np.mean(a[hard] == b[hard])) if hard.any() else float("nan"),
        "contradictions": int(contradictions),
        "bitrrt_timeout_ompl_solves": int(a_times_out_b_solves),
        "ompl_timeout_bitrrt_solves": int(b_times_out_a_solves),
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--panda-scenes", type=int, default=40)
    ap.add_argument("--pr2-scenes", type=int, default=15)
    ap.add_argument("--speedup-scenes", type=int, default=24)
    ap.add_argument("--queries", type=int, default=200)
    ap.add_argument(
        "--budget", type=float, default=5.0, help="wall-clock budget per comparison query (s), both backends"
    )
    ap.add_argument("--only-backends", action="store_true", help="run only the backend comparison")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        for recipe, robot, n in (
            ()
            if a.only_backends
            else (("panda-3d-4", "panda", a.panda_scenes), ("pr2-3d-4", "pr2_right", a.pr2_scenes))
        ):
            r = per_core(make_scenes(recipe, n, tmp / "pc"), robot)
            total = sum(r["stages"].values())
            shares = ", ".join(
                f"{k} {100 * v / total:.0f}%" for k, v in sorted(r["stages"].items(), key=lambda kv: -kv[1]) if v > 0
            )
            print(
                f"{recipe} ({robot}), {r['n']} objects, 1 core: median {r['median_ms']:.0f} ms/object, "
                f"mean {r['mean_ms']:.0f} ms/object, {r['feasible']} feasible"
            )
            if recipe == "panda-3d-4":
                print(
                    f"  vs target 150 ms: {150 / r['median_ms']:.2f}x; vs the paper's ~600 ms: {600 / r['median_ms']:.1f}x faster"
                )
            print(f"  time per stage: {shares}")
        if not a.only_backends:
            import os

            runs = speedup(make_scenes("panda-3d-4", a.speedup_scenes, tmp / "sp"), "panda", tmp)
            for w, wall, load in runs:
                print(
                    f"annotate_dataset panda-3d-4, {a.speedup_scenes} scenes, {w} worker(s): wall {wall:.1f} s, "
                    f"load before {load:.1f} on {os.cpu_count()} CPUs"
                )
            best = {w: min(wall for ww, wall, _ in runs if ww == w) for w in (1, 2)}
            print(f"  2-worker speed-up (best wall of each): {best[1] / best[2]:.2f}x")
        c = backend_comparison(make_scenes("panda-3d-4", max(60, a.queries // 3), tmp / "bq"), a.queries, a.budget)
        faster = "BiTRRT" if c["total_s_bitrrt"] < c["total_s_ompl"] else "OMPL RRTConnect"
        ratio = max(c["total_s_bitrrt"], c["total_s_ompl"]) / max(min(c["total_s_bitrrt"], c["total_s_ompl"]), 1e-9)
        print(
            f"backends on {c['n']} pick queries (budget {a.budget} s): agree on solvability {100 * c['agree']:.1f}% "
            f"(target >= 97%); feasible BiTRRT {c['feasible_bitrrt']}, OMPL {c['feasible_ompl']}"
        )
        print(
            f"  median ms/query BiTRRT {c['median_ms_bitrrt']:.1f}, OMPL RRTConnect {c['median_ms_ompl']:.1f}; "
            f"total {c['total_s_bitrrt']:.2f} s vs {c['total_s_ompl']:.2f} s: {faster} {ratio:.1f}x faster"
        )
        print(
            f"  {c['n_hard']} queries not solvable by the straight edge: median ms BiTRRT {c['hard_median_ms_bitrrt']:.1f}, "
            f"OMPL {c['hard_median_ms_ompl']:.1f}, agreement {100 * c['hard_agree']:.1f}%"
        )
        print(
            f"  contradictory proofs (one path found, the other 'proven infeasible'): {c['contradictions']} (must be 0); "
            f"BiTRRT undecided where OMPL solves: {c['bitrrt_timeout_ompl_solves']}, "
            f"OMPL undecided where BiTRRT solves: {c['ompl_timeout_bitrrt_solves']}"
        )


if __name__ == "__main__":
    main()
