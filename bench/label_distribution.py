"""Label distribution of an annotated dataset, in the form of the paper's Figure 5 (App. B):
(a) feasible vs infeasible actions, (b) feasible vs infeasible per grasp type, (c) the failure
cause per infeasible grasp type (IK / Collision / Motion Planning) derived as the published code
does (formats.md §2.1) from grnfactory's export mapping (labels.md). Writes a PNG next to the labels.

Usage: python bench/label_distribution.py DIR --robot panda
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from grnfactory.dataset.labels_io import iter_annotations  # noqa: E402
from grnfactory.labels import GRASP_TYPES, AnnotationStatus, ObjectAnnotation  # noqa: E402

PUBLISHED_STAGES = ("motion_planning", "approach", "lift")


def published_cause(a: ObjectAnnotation, g: str) -> str:
    """The cause the published utils.py derives for type g (formats.md §2.1), or "None"."""
    t = a.type_labels(g)
    ic = ([("no_ik", t.no_ik_count)] if t.no_ik_count else []) + list(t.obstructors)
    if t.self_collision_count:
        ic.append(("robot", t.self_collision_count))
    cause = "None"
    for name, n in ic:
        if name == "no_ik" and n == t.grasps_tried:
            cause = "IK"
            break
        if name == "no_ik" or name == "robot" or "link" in name:
            continue
        if n / t.grasps_tried == 1 and cause != "IK":
            cause = "Collision"
    if not t.feasible and cause not in ("IK", "Collision"):
        cause = "Motion Planning" if a.failing_stage in PUBLISHED_STAGES else "Collision"
    return cause


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("root", type=Path)
    ap.add_argument("--robot", default="panda")
    args = ap.parse_args()
    rows = [a for a in iter_annotations(args.root, args.robot) if a.status is AnnotationStatus.OK]
    scenes = len({(a.split, a.scene_id) for a in rows})
    n = len(rows)
    feas = sum(a.action_feasible for a in rows)
    und = sum(a.action_undecided for a in rows)
    print(f"{args.root} labels/{args.robot}: {scenes} scenes, {n} objects")
    print(f"(a) actions: feasible {feas} ({100 * feas / n:.1f}%), infeasible {n - feas - und}, undecided {und}")
    causes = {g: Counter(published_cause(a, g) for a in rows if not a.type_labels(g).feasible) for g in GRASP_TYPES}
    print(f"(b)/(c) {'type':<6} {'feasible':>9} {'infeasible':>11}   causes of infeasibility (published derivation)")
    for g in GRASP_TYPES:
        f = sum(a.type_labels(g).feasible for a in rows)
        c = causes[g]
        tot = sum(c.values())
        print(
            f"        {g:<6} {f:>9} {n - f:>11}   " + ", ".join(f"{k} {100 * v / tot:.0f}%" for k, v in c.most_common())
        )
    allc = sum(causes.values(), Counter())
    tot = sum(allc.values())
    print("        all types causes: " + ", ".join(f"{k} {100 * v / tot:.1f}%" for k, v in allc.most_common()))
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 3, figsize=(13, 3.6))
    ax[0].bar(
        ["feasible", "infeasible", "undecided"], [feas, n - feas - und, und], color=["tab:green", "tab:red", "tab:gray"]
    )
    ax[0].set_title("(a) actions")
    fs = [sum(a.type_labels(g).feasible for a in rows) for g in GRASP_TYPES]
    ax[1].bar(GRASP_TYPES, fs, color="tab:green", label="feasible")
    ax[1].bar(GRASP_TYPES, [n - f for f in fs], bottom=fs, color="tab:red", label="infeasible")
    ax[1].set_title("(b) per grasp type")
    ax[1].legend()
    bottom = [0] * len(GRASP_TYPES)
    for k, col in (("IK", "tab:blue"), ("Collision", "tab:orange"), ("Motion Planning", "tab:purple")):
        vals = [causes[g][k] for g in GRASP_TYPES]
        ax[2].bar(GRASP_TYPES, vals, bottom=bottom, color=col, label=k)
        bottom = [b + v for b, v in zip(bottom, vals)]
    ax[2].set_title("(c) failure causes per grasp type")
    ax[2].legend()
    fig.suptitle(f"{args.root.name}: {scenes} scenes, {n} objects, robot {args.robot}")
    fig.tight_layout()
    out = args.root / "labels" / args.robot / "label_distribution.png"
    fig.savefig(out, dpi=110)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
