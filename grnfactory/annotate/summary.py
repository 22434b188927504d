"""A short text table of a label set: feasibility rates per type, failing stages, candidate outcomes."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

from grnfactory.labels import GRASP_TYPES, AnnotationStatus, ObjectAnnotation, Outcome


def summarize(rows: list[ObjectAnnotation]) -> str:
    """The table for annotation records (ok rows counted; error rows reported)."""
    ok = [a for a in rows if a.status is AnnotationStatus.OK]
    n = len(ok)
    lines = [f"{len(rows)} objects ({len(rows) - n} error rows)"]
    if not n:
        return "\n".join(lines)

    def pct(k: int, d: int = n) -> str:
        return f"{k:6d} {100.0 * k / max(d, 1):5.1f}%"

    lines.append(
        f"action feasible    {pct(sum(a.action_feasible for a in ok))}   undecided {sum(a.action_undecided for a in ok)}"
    )
    lines.append(f"{'type':<8}{'feasible':>15}{'IK feasible':>16}{'obstructed':>16}{'undecided':>11}")
    for g in GRASP_TYPES:
        ts = [a.type_labels(g) for a in ok]
        obstructed = sum(1 for t in ts if t.obstructors)
        lines.append(
            f"{g:<8}{pct(sum(t.feasible for t in ts)):>15}{pct(sum(t.ik_feasible for t in ts)):>16}"
            f"{pct(obstructed):>16}{sum(t.undecided for t in ts):>11}"
        )
    stages = Counter(a.failing_stage for a in ok)
    lines.append("failing stage      " + ", ".join(f"{k} {v}" for k, v in stages.most_common()))
    outcomes: Counter[str] = Counter()
    for a in ok:
        for t in a.types:
            outcomes.update(t.outcomes)
    total = sum(outcomes.values())
    lines.append(
        "candidate outcomes "
        + ", ".join(f"{o.value} {100.0 * outcomes[o.value] / total:.1f}%" for o in Outcome if outcomes[o.value])
    )
    times = sorted(a.planning_time_s for a in ok)
    lines.append(f"time per object    median {1e3 * times[n // 2]:.0f} ms, mean {1e3 * sum(times) / n:.0f} ms")
    return "\n".join(lines)


def label_summary(root: Path, robot: str) -> str:
    from grnfactory.dataset.reader import Dataset

    return f"labels/{robot}: " + summarize(list(Dataset(Path(root)).iter_annotations(robot)))
