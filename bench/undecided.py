"""Undecided labels before / after: rates and causes on the same scenes (issue 9, acceptance 6).

Reads two label sets of the same scenes and robot (e.g. ``grnfactory annotate`` run with the
baseline tree into one copy of a dataset and with this tree into another) and prints, per set:
objects, objects whose action is undecided, objects with any undecided grasp type, the candidate
outcomes that make types undecided (planner_timeout, approach_undecided, lift_undecided), the
failing-stage distribution and the mean annotation time per object; then every object whose action
verdict (feasible / infeasible / undecided) or failing stage differs between the sets.

Usage: python bench/undecided.py BEFORE_DIR AFTER_DIR --robot panda
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from grnfactory.dataset.labels_io import iter_annotations  # noqa: E402
from grnfactory.labels import UNDECIDED_OUTCOMES, AnnotationStatus, ObjectAnnotation  # noqa: E402


def verdict(a: ObjectAnnotation) -> str:
    if a.status is not AnnotationStatus.OK:
        return "error"
    return "feasible" if a.action_feasible else "undecided" if a.action_undecided else "infeasible"


def summary(name: str, rows: dict[str, ObjectAnnotation]) -> None:
    n = len(rows)
    ok = [a for a in rows.values() if a.status is AnnotationStatus.OK]
    und_action = [a for a in ok if a.action_undecided]
    und_type = [a for a in ok if any(t.undecided for t in a.types)]
    causes: Counter[str] = Counter()
    for a in ok:
        for t in a.types:
            if t.undecided:
                for o in UNDECIDED_OUTCOMES:
                    causes[o.value] += t.count(o)
    stages = Counter(a.failing_stage for a in rows.values())
    mean_ms = 1e3 * sum(a.planning_time_s for a in ok) / max(len(ok), 1)
    pct = 100.0 / max(n, 1)
    print(
        f"{name}: {n} objects ({n - len(ok)} error rows); undecided action {len(und_action)} "
        f"({pct * len(und_action):.2f}%), any undecided type {len(und_type)} ({pct * len(und_type):.2f}%); "
        f"undecided-type candidate causes {dict(causes)}; failing stage {dict(sorted(stages.items()))}; "
        f"mean {mean_ms:.0f} ms/object (annotation wall time per object, as recorded)"
    )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("before", type=Path)
    ap.add_argument("after", type=Path)
    ap.add_argument("--robot", required=True)
    a = ap.parse_args()
    sets = []
    for d in (a.before, a.after):
        rows = {f"{x.scene_id}/{x.object_id}": x for x in iter_annotations(d, a.robot)}
        if not rows:
            sys.exit(f"error: no {a.robot} labels under {d}")
        sets.append(rows)
    before, after = sets
    if set(before) != set(after):
        sys.exit(f"error: the two label sets cover different objects ({len(before)} vs {len(after)})")
    summary(f"before ({a.before})", before)
    summary(f"after ({a.after})", after)
    moved: Counter[str] = Counter()
    for key in sorted(before):
        b, c = before[key], after[key]
        vb, vc = verdict(b), verdict(c)
        if vb != vc or b.failing_stage != c.failing_stage:
            moved[f"{vb}/{b.failing_stage} -> {vc}/{c.failing_stage}"] += 1
            print(f"  {key}: {vb} ({b.failing_stage}) -> {vc} ({c.failing_stage})")
    print(f"objects whose action verdict or failing stage moved: {sum(moved.values())} {dict(moved)}")


if __name__ == "__main__":
    main()
