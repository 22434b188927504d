"""Scale-out figures of the executor layer, all measured in this one run (issue 11).

1. ``annotate`` objects/s on the same scenes with the local pool and a local Ray, at 1 and 2 CPUs:
   end to end (start-up included) and after start-up (start-up = pool or actors up with their robot
   loaded), and Ray's overhead per object against the local pool at the same CPU count;
2. the driver's own cost: CPU seconds of the driver process per object in the real Ray run (submit,
   receive, order, write shards and manifest), so its ceiling in objects/s is 1 / that;
3. a simulated larger cluster: Ray with ``--logical-cpus`` actors on this machine answering units
   at once with real label rows (two objects per unit, as a demo scene), so that the driver alone is
   the bottleneck: its CPU per result and the objects/s it can absorb.

Usage: python bench/scale.py [--scenes 16] [--robot panda] [--logical-cpus 8] [--units 3000]
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from grnfactory.annotate import annotate_dataset  # noqa: E402
from grnfactory.annotate.params import default_params  # noqa: E402
from grnfactory.annotate.worker import init_worker  # noqa: E402
from grnfactory.dataset.labels_io import iter_annotations  # noqa: E402
from grnfactory.executor import ExecutorSpec, Unit, WorkerInit, make_executor, run_units  # noqa: E402
from grnfactory.generate.dataset import generate_dataset  # noqa: E402
from grnfactory.recipes import load_recipe  # noqa: E402

_ROWS: list = []


def _keep_rows(rows: list) -> None:
    _ROWS[:] = rows


def rows_unit(i: int) -> list:
    """A unit that costs its worker nothing: the rows of a real scene, from the worker's state."""
    return _ROWS


def startup(kind: str, cpus: int, robot: str) -> float:
    """Seconds until ``cpus`` workers are up with the robot loaded (then ended)."""
    t0 = time.perf_counter()
    ex = make_executor(ExecutorSpec(kind, cpus), WorkerInit(init_worker, (robot, default_params(robot), True, "")))
    if kind == "ray":
        ex.worker_pids()  # returns once every actor has run its init
    dt = time.perf_counter() - t0
    ex.close()
    return dt


def annotate(scenes: Path, tmp: Path, kind: str, cpus: int, robot: str) -> dict:
    root = tmp / f"{kind}-{cpus}"
    shutil.copytree(scenes, root)
    c0, t0 = time.process_time(), time.perf_counter()
    m = annotate_dataset(root, robot, workers=cpus, progress=False, executor=kind)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    assert m["errors"] == 0
    return {"objects": m["objects"], "wall": wall, "driver_cpu": cpu, "root": root}


def simulated_cluster(n_cpus: int, units: int, rows: list) -> dict:
    os.environ["PYTHONPATH"] = os.pathsep.join(filter(None, [str(HERE), os.environ.get("PYTHONPATH")]))
    with make_executor(ExecutorSpec("ray", n_cpus), WorkerInit(_keep_rows, (rows,))) as ex:
        ex.worker_pids()  # type: ignore[attr-defined]
        for _ in run_units(ex, (Unit(i, rows_unit, (i,)) for i in range(200))):  # warm-up
            pass
        c0, t0 = time.process_time(), time.perf_counter()
        n = 0
        for o in run_units(ex, (Unit(i, rows_unit, (i,)) for i in range(units))):
            n += len(o.value)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return {"units": units, "objects": n, "wall": wall, "cpu": cpu}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=16)
    ap.add_argument("--robot", default="panda")
    ap.add_argument("--logical-cpus", type=int, default=8)
    ap.add_argument("--units", type=int, default=3000)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        scenes = tmp / "scenes"
        generate_dataset(load_recipe("demo"), scenes, splits=["train"], n_scenes=a.scenes, workers=0, progress=False)
        print(f"# {a.scenes} demo scenes, robot {a.robot}, {os.cpu_count()} cores on this machine")
        print(f"{'backend':<8} {'cpus':>4} {'start-up s':>10} {'wall s':>8} {'obj/s':>7} {'obj/s after start-up':>21}")
        res = {}
        for kind in ("local", "ray"):
            for cpus in (1, 2):
                s = startup(kind, cpus, a.robot)
                r = annotate(scenes, tmp, kind, cpus, a.robot)
                r["startup"] = s
                res[(kind, cpus)] = r
                steady = r["objects"] / max(1e-9, r["wall"] - s)
                print(
                    f"{kind:<8} {cpus:>4} {s:>10.2f} {r['wall']:>8.2f} {r['objects'] / r['wall']:>7.2f} {steady:>21.2f}"
                )
        for cpus in (1, 2):
            lo, ra = res[("local", cpus)], res[("ray", cpus)]
            per = (ra["wall"] - ra["startup"] - (lo["wall"] - lo["startup"])) / lo["objects"] * 1e3
            print(
                f"ray overhead at {cpus} cpu(s): {per:+.1f} ms per object after start-up "
                f"(start-up {ra['startup'] - lo['startup']:+.2f} s); "
                f"ray/local objects/s end to end {lo['wall'] / ra['wall']:.2f}"
            )
        r2 = res[("ray", 2)]
        per_obj = r2["driver_cpu"] / r2["objects"]
        print(
            f"driver CPU in the real 2-cpu Ray run: {per_obj * 1e3:.1f} ms per object (includes Ray start-up "
            f"and the driver's share of it) -> ceiling {1 / per_obj:.0f} objects/s"
        )
        rows = list(iter_annotations(r2["root"], a.robot))[:2]
        sim = simulated_cluster(a.logical_cpus, a.units, rows)
        per = sim["cpu"] / sim["objects"]
        print(
            f"simulated cluster, Ray with {a.logical_cpus} logical CPUs, {sim['units']} units of 2 real label rows: "
            f"driver {sim['cpu'] / sim['units'] * 1e3:.2f} ms CPU per result, {per * 1e3:.2f} ms per object -> "
            f"ceiling {1 / per:.0f} objects/s of driver CPU ({sim['objects'] / sim['wall']:.0f} objects/s measured "
            "wall, the actors sharing these cores)"
        )


if __name__ == "__main__":
    main()
