"""Scale-out figures of the executor layer, all measured in this one run (issue 11).

1. annotation objects/s on the same scenes, one scene per unit (annotate's own unit function), with
   the local pool and a local Ray at 1 and 2 CPUs: start-up (workers up, robot loaded), the run after
   it, and Ray's overhead per object against the local pool at the same CPU count (the labels of all
   four runs are checked equal);
2. a simulated larger cluster: Ray with ``--logical-cpus`` actors on this machine answering units
   at once with real label rows (two objects per unit, as a demo scene), so that the driver alone is
   the bottleneck: its CPU per result, plus the CPU it spends writing label shards and the manifest,
   give the driver's ceiling in objects/s.

Usage: python bench/scale.py [--scenes 24] [--robot panda] [--logical-cpus 8] [--units 3000]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from grnfactory.annotate.params import default_params  # noqa: E402
from grnfactory.annotate.runner import _scene_unit  # noqa: E402
from grnfactory.annotate.worker import init_worker  # noqa: E402
from grnfactory.dataset.scenes_io import iter_scenes  # noqa: E402
from grnfactory.executor import ExecutorSpec, Unit, WorkerInit, make_executor, run_units  # noqa: E402
from grnfactory.generate.dataset import generate_dataset  # noqa: E402
from grnfactory.labels import annotation_to_dict  # noqa: E402
from grnfactory.recipes import load_recipe  # noqa: E402


def _keep_rows(rows: list) -> None:
    # in an importable module's state: this script's own globals are copied with each pickled function
    from grnfactory.annotate import worker

    worker._STATE["bench_rows"] = rows


def rows_unit(i: int) -> list:
    """A unit that costs its worker nothing: the rows of a real scene, from the worker's state."""
    from grnfactory.annotate import worker

    return worker._STATE["bench_rows"]  # type: ignore[return-value]


def measure(kind: str, cpus: int, robot: str, scenes: list) -> dict:
    """Start-up (workers up, robot loaded) and the steady phase: every scene as one annotate unit
    through the executor, the driver's CPU time counted."""
    init = WorkerInit(init_worker, (robot, default_params(robot), True, ""))
    t0 = time.perf_counter()
    ex = make_executor(ExecutorSpec(kind, cpus), init)
    try:
        if kind == "ray":
            ex.worker_pids()  # type: ignore[attr-defined]  # returns once every actor has run its init
        up = time.perf_counter() - t0
        # warm-up (numba kernels, first-call caches), not timed: a couple of units per worker
        for _ in run_units(ex, (Unit(i, _scene_unit, (scenes[0].to_dict(), None)) for i in range(2 * cpus))):
            pass
        c0, t1 = time.process_time(), time.perf_counter()
        rows = []
        for o in run_units(ex, (Unit(i, _scene_unit, (s.to_dict(), None)) for i, s in enumerate(scenes))):
            assert o.error is None, o.error
            rows += o.value
        wall, cpu = time.perf_counter() - t1, time.process_time() - c0
    finally:
        ex.close()
    return {"startup": up, "wall": wall, "driver_cpu": cpu, "objects": len(rows), "rows": rows}


def write_cost(rows: list, tmp: Path) -> float:
    """Driver seconds per object to write label shards (32 scenes each) and rewrite the manifest."""
    from grnfactory.dataset.labels_io import write_label_shard
    from grnfactory.dataset.shards import write_atomic_json

    rows = (rows * (1 + 640 // max(1, len(rows))))[:640]
    t0 = time.process_time()
    for k in range(0, len(rows), 64):
        write_label_shard(tmp / f"labels-train-{k:05d}.parquet", rows[k : k + 64])
        write_atomic_json(tmp / "manifest.json", {"shards": {str(i): {"sha256": "0" * 64} for i in range(k // 64 + 1)}})
    return (time.process_time() - t0) / len(rows)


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
    ap.add_argument("--scenes", type=int, default=24)
    ap.add_argument("--robot", default="panda")
    ap.add_argument("--logical-cpus", type=int, default=8)
    ap.add_argument("--units", type=int, default=3000)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        root = tmp / "scenes"
        generate_dataset(load_recipe("demo"), root, splits=["train"], n_scenes=a.scenes, workers=0, progress=False)
        scenes = list(iter_scenes(root))
        print(f"# {a.scenes} demo scenes, robot {a.robot}, {os.cpu_count()} cores on this machine (shared)")
        print(f"{'backend':<8} {'cpus':>4} {'start-up s':>10} {'run s':>7} {'obj/s':>7} {'obj/s incl. start-up':>21}")
        res = {}
        for cpus in (1, 2):
            for kind in ("local", "ray"):
                r = res[(kind, cpus)] = measure(kind, cpus, a.robot, scenes)
                total = r["objects"] / (r["wall"] + r["startup"])
                print(
                    f"{kind:<8} {cpus:>4} {r['startup']:>10.2f} {r['wall']:>7.2f} "
                    f"{r['objects'] / r['wall']:>7.2f} {total:>21.2f}"
                )

        def stripped(rows: list) -> list[str]:
            out = []
            for x in map(annotation_to_dict, rows):
                x.pop("planning_time_s"), x.pop("stage_times_s")
                out.append(str(x))
            return sorted(out)

        ref = stripped(res[("local", 1)]["rows"])
        for k, r in res.items():
            assert stripped(r["rows"]) == ref, f"{k}: labels differ"
        for cpus in (1, 2):
            lo, ra = res[("local", cpus)], res[("ray", cpus)]
            per = (ra["wall"] - lo["wall"]) / lo["objects"] * 1e3
            print(
                f"ray overhead at {cpus} cpu(s): {per:+.1f} ms per object ({per / (lo['wall'] / lo['objects'] * 1e3):+.1%}), "
                f"start-up {ra['startup'] - lo['startup']:+.2f} s; driver CPU {ra['driver_cpu'] / ra['objects'] * 1e3:.2f} "
                f"ms/object on ray, {lo['driver_cpu'] / lo['objects'] * 1e3:.2f} on the local pool"
            )
        rows = res[("ray", 2)]["rows"][:2]
        w = write_cost(res[("ray", 2)]["rows"], tmp)
        sim = simulated_cluster(a.logical_cpus, a.units, rows)
        per = sim["cpu"] / sim["objects"]
        print(
            f"simulated cluster, Ray with {a.logical_cpus} logical CPUs, {sim['units']} units of 2 real label rows "
            f"answered at once: driver {sim['cpu'] / sim['units'] * 1e3:.2f} ms CPU per result "
            f"({sim['objects'] / sim['wall']:.0f} objects/s wall, the actors sharing these cores); "
            f"shard + manifest writing {w * 1e3:.2f} ms per object"
        )
        print(
            f"driver ceiling: {1 / (per + w):.0f} objects/s (= 1 / {(per + w) * 1e3:.2f} ms driver CPU per object); "
            f"at the measured {res[('ray', 1)]['objects'] / res[('ray', 1)]['wall']:.2f} objects/s per Ray CPU "
            f"that is ~{(1 / (per + w)) / (res[('ray', 1)]['objects'] / res[('ray', 1)]['wall']):.0f} CPUs of workers"
        )


if __name__ == "__main__":
    main()
