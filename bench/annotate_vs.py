"""Annotation cost and labels of this tree against a baseline commit, measured side by side.

Generates panda-3d-4 test scenes, then annotates the same objects with this tree and with the
baseline (``git archive`` of ``--base`` into a temp dir) in two processes running at the same time
(same machine load), and prints per-object CPU and wall time (mean, median, ratio of means), the
undecided counts of both and every object whose label row (failing stage, outcome counts) differs.

Usage: python bench/annotate_vs.py [--base 9042e40] [--first 0] [--last 35]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
UNDECIDED = ("approach_undecided", "lift_undecided")


def worker(scenes_dir: str, first: int, last: int, out: str) -> None:
    from grnfactory.annotate import ObjectAnnotator, default_params, task_rng
    from grnfactory.dataset.scenes_io import iter_scenes
    from grnfactory.robots import get_robot
    from grnfactory.robots.quiet import quiet_stdout

    robot, params = get_robot("panda"), default_params("panda")
    scenes = [s for s in iter_scenes(Path(scenes_dir)) if first <= s.index <= last]
    with quiet_stdout():  # warm-up: numba kernels, IK libraries
        ObjectAnnotator(robot, scenes[0], params).annotate(scenes[0].movable[0].id, np.random.default_rng(0))
    rows = []
    for s in scenes:
        ann = ObjectAnnotator(robot, s, params)
        for o in s.movable:
            t, c = time.perf_counter(), time.process_time()
            with quiet_stdout():
                a = ann.annotate(o.id, task_rng("panda", s.split, s.scene_id, o.id))
            rows.append(
                {
                    "key": f"{s.scene_id}/{o.id}",
                    "ms": 1e3 * (time.perf_counter() - t),
                    "cpu_ms": 1e3 * (time.process_time() - c),
                    "failing_stage": a.failing_stage,
                    "types": {t.grasp_type: t.outcomes for t in a.types},
                }
            )
    Path(out).write_text(json.dumps(rows))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--base", default="9042e40")
    ap.add_argument("--first", type=int, default=0)
    ap.add_argument("--last", type=int, default=35)
    ap.add_argument("--worker", nargs=4, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        worker(args.worker[0], int(args.worker[1]), int(args.worker[2]), args.worker[3])
        return
    with tempfile.TemporaryDirectory() as tmp:
        tmp_p = Path(tmp)
        base_src = tmp_p / "base"
        base_src.mkdir()
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", args.base], check=True, capture_output=True)
        subprocess.run(["tar", "-x", "-C", str(base_src)], input=archive.stdout, check=True)
        sys.path.insert(0, str(ROOT))
        from grnfactory.generate.dataset import generate_dataset
        from grnfactory.recipes import load_recipe

        scenes = tmp_p / "scenes"
        generate_dataset(load_recipe("panda-3d-4"), scenes, ["test"], args.last + 1, workers=1, progress=False)
        procs, outs = [], {}
        for name, src in (("this tree", ROOT), (f"base {args.base}", base_src)):
            outs[name] = tmp_p / f"{len(outs)}.json"
            env = dict(os.environ, PYTHONPATH=str(src))
            cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", str(scenes)]
            procs.append(subprocess.Popen([*cmd, str(args.first), str(args.last), str(outs[name])], env=env))
        for p in procs:
            if p.wait() != 0:
                sys.exit("Error: a worker failed")
        new, old = (json.loads(p.read_text()) for p in outs.values())
    for label, rows in ((f"base {args.base}", old), ("this tree", new)):
        cpu, wall = np.array([r["cpu_ms"] for r in rows]), np.array([r["ms"] for r in rows])
        und = sum(r["failing_stage"] == "undecided" for r in rows)
        cand = sum(n for r in rows for t in r["types"].values() for o, n in t.items() if o in UNDECIDED)
        print(
            f"{label:>16}: {len(rows)} objects, CPU mean {cpu.mean():.0f} ms median {np.median(cpu):.0f} ms; "
            f"wall mean {wall.mean():.0f} ms median {np.median(wall):.0f} ms; undecided objects {und}, "
            f"approach/lift-undecided candidates {cand}"
        )
    print(
        "ratio of CPU means (this / base): %.2f"
        % (np.mean([r["cpu_ms"] for r in new]) / np.mean([r["cpu_ms"] for r in old]))
    )
    changed = 0
    for a, b in zip(old, new):
        if (a["failing_stage"], a["types"]) != (b["failing_stage"], b["types"]):
            changed += 1
            print(f"  {a['key']}: failing_stage {a['failing_stage']} -> {b['failing_stage']}")
            for g in a["types"]:
                if a["types"][g] != b["types"].get(g):
                    print(f"      {g}: {a['types'][g]} -> {b['types'].get(g)}")
    print(f"objects whose label row differs: {changed} of {len(new)}")


if __name__ == "__main__":
    main()
