"""Toolkit speed on a panda-3d-4 set with synthetic labels: `stats` (1 and 2 workers), `export` and
`import` against the baseline of merely decoding the label shards (``labels_io.iter_annotations``),
all measured in this run.

Scenes come from the real generator; labels are drawn like the test fixtures (tests/toolkit_fixtures.py,
every labels.md invariant held) because the ratio, not the label values, is what is measured.

Usage: python bench/stats.py [--scenes N]      (prints seconds and ratios to the baseline)
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from toolkit_fixtures import make_dataset  # noqa: E402

from grnfactory.dataset.labels_io import iter_annotations  # noqa: E402
from grnfactory.toolkit.grn_export import export_grn  # noqa: E402
from grnfactory.toolkit.grn_import import import_grn  # noqa: E402
from grnfactory.toolkit.stats import dataset_stats  # noqa: E402


def timed(fn) -> float:  # noqa: ANN001
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenes", type=int, default=500)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        root = Path(d) / "p4"
        n_test = args.scenes
        make_dataset(
            root,
            seed=0,
            n_scenes={"test": n_test},
            shard_size=50,
            recipe="panda-3d-4-bench",
            recipe_changes={"movable": {**_movable4()}},
        )
        n_rows = sum(1 for _ in iter_annotations(root, "panda"))
        base = min(timed(lambda: sum(1 for _ in iter_annotations(root, "panda"))) for _ in range(3))
        st = min(timed(lambda: dataset_stats(root)) for _ in range(3))
        st2 = min(timed(lambda: dataset_stats(root, workers=2)) for _ in range(2))
        ex = timed(lambda: export_grn(root, Path(d) / "grn", undecided="infeasible"))
        im = timed(lambda: import_grn(Path(d) / "grn", Path(d) / "imp", "panda"))
        print(f"{n_test} scenes, {n_rows} label rows")
        print(f"baseline decode label shards : {base:7.3f} s")
        print(f"stats (checked read + stats) : {st:7.3f} s  ratio {st / base:5.2f}x  ({n_rows / st:,.0f} rows/s)")
        print(f"stats --workers 2            : {st2:7.3f} s  speed-up over 1 worker {st / st2:4.2f}x")
        print(f"export --format grn          : {ex:7.3f} s  ratio {ex / base:5.2f}x")
        print(f"import                       : {im:7.3f} s  ratio {im / base:5.2f}x")


def _movable4() -> dict:
    from grnfactory.recipes import load_recipe

    return load_recipe("panda-3d-4").to_dict()["movable"]


if __name__ == "__main__":
    main()
