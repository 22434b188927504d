"""Scene generation speed: scenes/s on one core for panda-3d-4 and panda-3d-20, and the speed-up of
2 workers over 1 for a whole `generate_dataset` run (both measured in this same run).

Usage: python bench/generate.py [--scenes N]   (target: >= 200 panda-3d-4 scenes/s per core)
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from grnfactory.generate import generate_scene  # noqa: E402
from grnfactory.generate.dataset import generate_dataset  # noqa: E402
from grnfactory.recipes import load_recipe  # noqa: E402


def scenes_per_s(name: str, n: int) -> tuple[float, float]:
    """(scenes per wall second, scenes per CPU second of this process = per core) for one process."""
    recipe = load_recipe(name)
    generate_scene(recipe, "test", 0)  # warm-up (imports fcl)
    t, c = time.perf_counter(), time.process_time()
    for i in range(n):
        generate_scene(recipe, "test", i)
    return n / (time.perf_counter() - t), n / (time.process_time() - c)


def dataset_time(name: str, n: int, workers: int, shard: int) -> float:
    with tempfile.TemporaryDirectory() as d:
        t = time.perf_counter()
        generate_dataset(
            load_recipe(name),
            Path(d) / "out",
            splits=["test"],
            n_scenes=n,
            workers=workers,
            shard_size=shard,
            progress=False,
        )
        return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenes", type=int, default=2000, help="panda-3d-4 scenes per measurement")
    a = ap.parse_args()
    print(
        f"load average before the run: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores "
        "(wall-clock figures and the speed-up are only meaningful on an idle machine)"
    )
    w4, p4 = scenes_per_s("panda-3d-4", a.scenes)
    w20, p20 = scenes_per_s("panda-3d-20", max(50, a.scenes // 10))
    print(
        f"panda-3d-4 : {p4:8.1f} scenes per CPU-second (per core; target 200: {p4 / 200:.2f}x), {w4:.1f} per wall second"
    )
    print(f"panda-3d-20: {p20:8.1f} scenes per CPU-second (per core), {w20:.1f} per wall second")
    n = 4 * a.scenes
    t1 = dataset_time("panda-3d-4", n, 1, 500)
    t2 = dataset_time("panda-3d-4", n, 2, 500)
    print(
        f"generate_dataset panda-3d-4, {n} scenes (shards of 500, files written): "
        f"1 worker {n / t1:.0f} scenes/s, 2 workers {n / t2:.0f} scenes/s, speed-up {t1 / t2:.2f}x"
    )


if __name__ == "__main__":
    main()
