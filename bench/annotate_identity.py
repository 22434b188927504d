"""Labels of this tree against a baseline commit, row by row, with the annotation cost of both.

Generates panda-3d-4 and pr2-3d-4 test scenes, extracts ``--base`` (``git archive``) into a
directory, and annotates the same objects with this tree and with the baseline in two processes
running at the same time (same machine load). Each process first warms up (every numba kernel
compiled, robots.warmup, then one pass over ``--warm`` scenes, untimed), then annotates the
scenes one object at a time, inline (``ObjectAnnotator``, one process).

Printed per robot: CPU mean / median ms per object of both trees and the ratio of means; then
every object whose row differs in any column but the timing columns (``planning_time_s``,
``stage_times_s``): status, failing stage, per-type outcome counts, no-IK counts, obstructors,
planner fields, error text and the trajectory, compared float by float (same shape, every entry
equal), and the count of such rows (it must be 0: the speed work changes no label). With
``--traj-tol TOL`` the trajectory only has to be within TOL (max norm, rad or m) of the base's, same
shape (for kernels that round differently from the numpy code they replace); every other column
stays exact. Also printed: how many trajectories are bit-identical and their largest deviation.

Usage: python bench/annotate_identity.py [--base 22fa6e1] [--panda-scenes 8] [--pr2-scenes 4]
       [--base-dir DIR]  (keep the extracted baseline, and its numba cache, between runs)
       [--traj-tol 1e-9]  (trajectories within this distance; every other column exact)
"""

from __future__ import annotations

import argparse
import os
import pickle
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
RECIPES = (("panda-3d-4", "panda"), ("pr2-3d-4", "pr2_right"))
TIMING = ("planning_time_s", "stage_times_s")


def _plain(a) -> dict:
    """An ObjectAnnotation as plain data (enums as their values), timing columns left out."""
    import dataclasses
    import enum

    def conv(x):
        if isinstance(x, enum.Enum):
            return x.value
        if dataclasses.is_dataclass(x) and not isinstance(x, type):
            return {f.name: conv(getattr(x, f.name)) for f in dataclasses.fields(x)}
        if isinstance(x, (list, tuple)):
            return type(x)(conv(v) for v in x)
        if isinstance(x, dict):
            return {k: conv(v) for k, v in x.items()}
        return x

    d = conv(a)
    for k in TIMING:
        d.pop(k, None)
    return d


def worker(scene_dir: str, robot_name: str, n: int, n_warm: int, out: str) -> None:
    from grnfactory.annotate import ObjectAnnotator, default_params, task_rng
    from grnfactory.dataset.scenes_io import iter_scenes
    from grnfactory.robots import get_robot
    from grnfactory.robots.quiet import quiet_stdout
    from grnfactory.robots.warmup import warm_up

    with quiet_stdout():
        warm_up(robot_name)
    robot, params = get_robot(robot_name), default_params(robot_name)
    scenes = [s for s in iter_scenes(Path(scene_dir)) if s.index < n]
    for s in scenes[:n_warm]:  # untimed: kernels that warm_up does not reach compile here
        ann = ObjectAnnotator(robot, s, params)
        for o in s.movable:
            with quiet_stdout():
                ann.annotate(o.id, task_rng(robot_name, s.split, s.scene_id, o.id))
    rows = []
    for s in scenes:
        c = time.process_time()
        ann = ObjectAnnotator(robot, s, params)
        build = time.process_time() - c
        for k, o in enumerate(s.movable):
            c = time.process_time()
            with quiet_stdout():
                a = ann.annotate(o.id, task_rng(robot_name, s.split, s.scene_id, o.id))
            cpu = time.process_time() - c + (build if k == 0 else 0.0)
            rows.append({"key": f"{s.scene_id}/{o.id}", "cpu_ms": 1e3 * cpu, "row": _plain(a)})
    Path(out).write_bytes(pickle.dumps(rows))


def _same(x, y) -> bool:
    if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
        if not (isinstance(x, np.ndarray) and isinstance(y, np.ndarray)):
            return False
        return x.shape == y.shape and x.dtype == y.dtype and bool(np.array_equal(x, y))
    if isinstance(x, dict) and isinstance(y, dict):
        return x.keys() == y.keys() and all(_same(x[k], y[k]) for k in x)
    if isinstance(x, (list, tuple)) and isinstance(y, (list, tuple)):
        return len(x) == len(y) and all(_same(a, b) for a, b in zip(x, y))
    return bool(x == y)


def _traj_dev(x, y) -> float:
    """Max |x - y| of two trajectories of the same shape (inf: shapes or presence differ)."""
    if x is None and y is None:
        return 0.0
    if not (isinstance(x, np.ndarray) and isinstance(y, np.ndarray)) or x.shape != y.shape:
        return np.inf
    return float(np.abs(x - y).max(initial=0.0))


def _diff(a: dict, b: dict, traj_tol: float | None = None) -> list[str]:
    """Columns of rows a, b that differ: every column exactly, or with ``traj_tol`` the trajectory
    within that max-norm distance (rad or m) and the others exactly."""
    out = []
    for k in sorted(set(a) | set(b)):
        if k not in a or k not in b:
            out.append(k)
        elif k == "trajectory" and traj_tol is not None:
            if not _traj_dev(a[k], b[k]) <= traj_tol:
                out.append(k)
        elif not _same(a[k], b[k]):
            out.append(k)
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--base", default="22fa6e1")
    ap.add_argument("--panda-scenes", type=int, default=8)
    ap.add_argument("--pr2-scenes", type=int, default=4)
    ap.add_argument("--warm", type=int, default=1, help="scenes annotated untimed first, in each process")
    ap.add_argument("--base-dir", type=Path, help="extract the baseline here (kept, with its numba cache)")
    ap.add_argument(
        "--traj-tol",
        type=float,
        help="trajectories equal within this max-norm distance (rad or m) instead of float by float",
    )
    ap.add_argument("--worker", nargs=5, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        w = args.worker
        worker(w[0], w[1], int(w[2]), int(w[3]), w[4])
        return
    with tempfile.TemporaryDirectory() as tmp:
        tmp_p = Path(tmp)
        base_src = args.base_dir if args.base_dir is not None else tmp_p / "base"
        if not (base_src / "grnfactory").is_dir():
            base_src.mkdir(parents=True, exist_ok=True)
            archive = subprocess.run(["git", "-C", str(ROOT), "archive", args.base], check=True, capture_output=True)
            subprocess.run(["tar", "-x", "-C", str(base_src)], input=archive.stdout, check=True)
        sys.path.insert(0, str(ROOT))
        from grnfactory.generate.dataset import generate_dataset
        from grnfactory.recipes import load_recipe

        total = 0
        for (recipe, robot_name), n in zip(RECIPES, (args.panda_scenes, args.pr2_scenes)):
            if n <= 0:
                continue
            scenes = tmp_p / recipe
            generate_dataset(load_recipe(recipe), scenes, ["test"], n, workers=1, progress=False)
            procs, outs = [], []
            for i, src in enumerate((ROOT, base_src)):
                outs.append(tmp_p / f"{recipe}-{i}.pkl")
                env = dict(os.environ, PYTHONPATH=str(src))
                cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", str(scenes), robot_name]
                procs.append(subprocess.Popen([*cmd, str(n), str(args.warm), str(outs[-1])], env=env))
            for p in procs:
                if p.wait() != 0:
                    sys.exit("Error: a worker failed")
            new, old = (pickle.loads(p.read_bytes()) for p in outs)
            cpu_new = np.array([r["cpu_ms"] for r in new])
            cpu_old = np.array([r["cpu_ms"] for r in old])
            print(f"{recipe} ({robot_name}), {n} scenes, {len(new)} objects, CPU ms per object (one process, warm):")
            print(f"  this tree      mean {cpu_new.mean():7.1f}  median {np.median(cpu_new):7.1f}")
            print(f"  base {args.base:<9} mean {cpu_old.mean():7.1f}  median {np.median(cpu_old):7.1f}")
            print(f"  ratio of means (base / this): {cpu_old.mean() / cpu_new.mean():.2f}x")
            changed = 0
            if [r["key"] for r in new] != [r["key"] for r in old]:
                sys.exit("Error: the two trees annotated different objects")
            devs = []
            for a, b in zip(old, new):
                cols = _diff(a["row"], b["row"], args.traj_tol)
                if cols:
                    changed += 1
                    print(f"    {a['key']}: differs in {', '.join(cols)}")
                if a["row"].get("trajectory") is not None and b["row"].get("trajectory") is not None:
                    devs.append(_traj_dev(a["row"]["trajectory"], b["row"]["trajectory"]))
            how = "float by float" if args.traj_tol is None else f"within {args.traj_tol:g} rad"
            print(f"  rows differing in any non-timing column (trajectories {how}): {changed} of {len(new)}")
            if devs:
                n_exact = sum(d == 0.0 for d in devs)
                print(f"  trajectories in both: {len(devs)}, bit-identical {n_exact}, max deviation {max(devs):.3g}")
            total += changed
        print(f"total differing rows: {total}")
        if total:
            sys.exit(1)


if __name__ == "__main__":
    main()
