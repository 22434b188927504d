"""The terminal table of :class:`~grnfactory.toolkit.stats.LabelStats` (plain text, fixed widths)."""

from __future__ import annotations

from grnfactory.labels import GRASP_TYPES
from grnfactory.toolkit.stats import VERDICTS, LabelStats

_CAUSES = ("IK", "Collision", "Motion Planning", "None")
_STAGE_CAUSES = ("IK", "Collision", "Motion Planning", "Unknown")


def _pct(n: int, d: int) -> str:
    return f"{n:>6} ({100.0 * n / d:5.1f}%)" if d else f"{n:>6} (    -)"


def _row(label: str, counts: dict[str, int], keys: tuple[str, ...]) -> str:
    tot = sum(counts.get(k, 0) for k in keys)
    return f"  {label:<16}" + "".join(f"{_pct(counts.get(k, 0), tot):>18}" for k in keys) + f"{tot:>9}"


def _header(first: str, keys: tuple[str, ...]) -> str:
    return f"  {first:<16}" + "".join(f"{k:>18}" for k in keys) + f"{'total':>9}"


def format_table(st: LabelStats, title: str) -> str:
    """Every section of the statistics as aligned text."""
    lines = [
        title,
        f"  rows {st.rows}: ok {st.ok}, error {st.error}"
        + (f", without scene {st.missing_scene}" if st.missing_scene else ""),
        "",
    ]
    lines.append("Feasibility (undecided = planner timeouts, undecided approach or lift)")
    lines.append(_header("", VERDICTS))
    lines.append(_row("action", dict(st.action), VERDICTS))
    for g in GRASP_TYPES:
        lines.append(_row(g, dict(st.types[g]), VERDICTS))
    lines += ["", "IK feasibility per grasp type (some candidate has an IK solution)"]
    lines.append(_header("", ("ik_feasible", "ik_infeasible")))
    for g in GRASP_TYPES:
        lines.append(_row(g, dict(st.types[g]), ("ik_feasible", "ik_infeasible")))
    lines += ["", "Failure causes of infeasible grasp types (published derivation, formats.md §2.1)"]
    lines.append(_header("", _CAUSES))
    for g in GRASP_TYPES:
        lines.append(_row(g, dict(st.causes[g]), _CAUSES))
    lines += ["", "Failure causes of infeasible grasp types (grnfactory outcomes: furthest stage reached)"]
    lines.append(_header("", _STAGE_CAUSES))
    for g in GRASP_TYPES:
        lines.append(_row(g, dict(st.stage_causes[g]), _STAGE_CAUSES))
    if st.failing_stage:
        stages = tuple(sorted(st.failing_stage))
        lines += ["", "failing_stage of infeasible actions"]
        lines.append(_header("", stages))
        lines.append(_row("action", dict(st.failing_stage), stages))
    for name, table in (("placement mode", st.by_placement), ("support kind", st.by_support)):
        if table:
            lines += ["", f"Action feasibility by {name}", _header("", VERDICTS)]
            lines += [_row(k, dict(c), VERDICTS) for k, c in table.items()]
    lines += ["", "Grasp-obstruction ratios (obstructor pairs; median bin)"]
    for g in GRASP_TYPES:
        h = st.go_hist[g]
        n = int(h.sum())
        med = (
            ""
            if n == 0
            else f", median in ({(int((h.cumsum() >= (n + 1) // 2).argmax())) / 20:.2f}, "
            f"{(int((h.cumsum() >= (n + 1) // 2).argmax()) + 1) / 20:.2f}]"
        )
        lines.append(f"  {g:<16}{n:>6} pairs{med}, ratio 1: {int(h[-1])}")
    lines += ["", "Planning time per object (s; quantiles are upper bin edges)"]
    for v in VERDICTS:
        n = st.time_count(v)
        if n:
            mean = float(st.time_sum[v] / n)
            lines.append(
                f"  {v:<16}{n:>6} objects, mean {mean:.3g}, median ≤ {st.time_quantile(0.5, [v]):.3g}, "
                f"p90 ≤ {st.time_quantile(0.9, [v]):.3g}, max {st.time_max[v]:.3g}"
            )
    return "\n".join(lines)
