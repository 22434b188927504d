"""PNG figures of :class:`~grnfactory.toolkit.stats.LabelStats` (matplotlib, Agg backend).

One file per figure, written into OUTDIR: ``feasibility.png`` (paper Fig. 5 style), ``causes.png``
(Fig. 6 style), ``go_ratios.png``, ``breakdown.png`` (placement and support), ``pick_maps.png`` and
``planning_time.png``. Colours are fixed per category so figures of different sets compare.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from grnfactory.labels import GRASP_TYPES
from grnfactory.toolkit.stats import GO_BINS, MAP_BIN, MAP_RANGE, TIME_EDGES, VERDICTS, LabelStats

COLOURS = {
    "feasible": "#2e9e4f",
    "infeasible": "#d1443a",
    "undecided": "#9e9e9e",
    "IK": "#6a51a3",
    "Collision": "#e6862e",
    "Motion Planning": "#2b7bba",
    "None": "#bdbdbd",
    "Unknown": "#7f7f7f",
}
CAUSE_ORDER = ("IK", "Collision", "Motion Planning", "None")
CAUSE_LABEL = {
    "IK": "IK",
    "Collision": "Obstruction (Collision)",
    "Motion Planning": "Motion planning",
    "None": "None recorded",
    "Unknown": "Unknown (imported)",
}


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")  # headless: never opens a window
    import matplotlib.pyplot as plt

    return plt


def _stacked(ax, labels, rows: dict[str, list[int]], keys, names=None, percent=True) -> None:
    """Horizontal-less stacked bars: one bar per label, segments per key; annotated with %."""
    n = np.array([sum(rows[k][i] for k in keys) for i in range(len(labels))], dtype=float)
    bottom = np.zeros(len(labels))
    for k in keys:
        vals = np.array(rows[k], dtype=float)
        frac = np.divide(vals, n, out=np.zeros_like(vals), where=n > 0) * (100 if percent else 1)
        shown = frac if percent else vals
        ax.bar(
            labels,
            shown,
            bottom=bottom,
            color=COLOURS.get(k),
            label=(names or {}).get(k, k),
            edgecolor="white",
            linewidth=0.5,
        )
        for i, (b, f) in enumerate(zip(bottom, shown)):
            if percent and f >= 6:
                ax.text(i, b + f / 2, f"{f:.0f}%", ha="center", va="center", fontsize=8, color="white")
        bottom += shown
    for i, tot in enumerate(n):
        ax.text(i, (100 if percent else bottom[i]) * 1.01, f"n={int(tot)}", ha="center", va="bottom", fontsize=7)
    if percent:
        ax.set_ylim(0, 110)
        ax.set_ylabel("share (%)")


def plot_feasibility(st: LabelStats, path: Path, title: str) -> None:
    plt = _pyplot()
    labels = ["Action"] + list(GRASP_TYPES)
    rows = {v: [st.action[v]] + [st.types[g][v] for g in GRASP_TYPES] for v in VERDICTS}
    fig, ax = plt.subplots(figsize=(8, 4.5))
    _stacked(ax, labels, rows, VERDICTS)
    ax.set_title(f"{title}: feasible vs infeasible picks ({st.ok} objects, {st.error} error rows)")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.08), ncol=3, frameon=False)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_causes(st: LabelStats, path: Path, title: str) -> None:
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(14, 4.8), sharey=True)
    panels = (
        (st.causes, CAUSE_ORDER, "published derivation of the exported rows (formats.md §2.1)"),
        (
            st.stage_causes,
            ("IK", "Collision", "Motion Planning", "Unknown"),
            "grnfactory outcomes: furthest stage reached",
        ),
    )
    for ax, (table, order, sub) in zip(axes, panels):
        rows = {c: [table[g].get(c, 0) for g in GRASP_TYPES] for c in order}
        _stacked(ax, list(GRASP_TYPES), rows, order, CAUSE_LABEL)
        ax.set_title(sub, fontsize=10)
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.08), ncol=4, frameon=False, fontsize=9)
    fig.suptitle(f"{title}: failure causes of infeasible grasp types")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_go_ratios(st: LabelStats, path: Path, title: str) -> None:
    plt = _pyplot()
    fig, axes = plt.subplots(1, 5, figsize=(15, 3.4), sharey=True)
    edges = np.arange(GO_BINS + 1) / GO_BINS
    for ax, g in zip(axes, GRASP_TYPES):
        h = st.go_hist[g]
        ax.bar(edges[:-1], h, width=1 / GO_BINS, align="edge", color=COLOURS["Collision"], edgecolor="white")
        ax.set_title(f"{g} (n={int(h.sum())})")
        ax.set_xlim(0, 1)
        ax.set_xlabel("grasp-obstruction ratio ρ")
    axes[0].set_ylabel("(object, obstructor) pairs")
    fig.suptitle(f"{title}: grasp-obstruction ratios of obstructing objects")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_breakdown(st: LabelStats, path: Path, title: str) -> None:
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    for ax, (name, table) in zip(axes, (("placement mode", st.by_placement), ("support kind", st.by_support))):
        labels = list(table) or ["(none)"]
        rows = {v: [table[k][v] for k in table] or [0] for v in VERDICTS}
        _stacked(ax, labels, rows, VERDICTS)
        ax.set_title(f"action feasibility by {name}")
        ax.tick_params(axis="x", rotation=20)
    handles, names = axes[0].get_legend_handles_labels()
    fig.legend(handles, names, loc="lower center", ncol=3, frameon=False)
    fig.suptitle(title)
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_maps(st: LabelStats, path: Path, title: str) -> None:
    from matplotlib.colors import ListedColormap, Normalize
    from matplotlib.ticker import MaxNLocator

    plt = _pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(10, 9.2), sharex=True, sharey=True)
    edges = -MAP_RANGE + MAP_BIN * np.arange(st.maps["ground/feasible"].shape[0] + 1)
    vmax = max(2, max(int(m.max()) for m in st.maps.values()))
    norm = Normalize(vmin=1, vmax=vmax)  # empty cells are blank (NaN); one object is already visible
    for r, grp in enumerate(("ground", "elevated")):
        for c, v in enumerate(("feasible", "infeasible")):
            ax = axes[r, c]
            base = plt.get_cmap("Greens" if v == "feasible" else "Reds")
            cmap = ListedColormap(base(np.linspace(0.35, 1.0, 256)))
            m = st.maps[f"{grp}/{v}"].astype(float)
            m[m == 0] = np.nan
            im = ax.pcolormesh(edges, edges, m.T, cmap=cmap, norm=norm, shading="flat")
            ax.plot(0, 0, marker="^", color="black", markersize=9)
            ax.annotate("robot", (0, 0), xytext=(4, -12), textcoords="offset points", fontsize=8)
            ax.set_aspect("equal")
            ax.set_title(
                f"{v} picks, {'on the ground' if grp == 'ground' else 'on other supports'} "
                f"(n={int(st.maps[f'{grp}/{v}'].sum())})",
                fontsize=10,
            )
            ax.grid(True, alpha=0.3)
            if r == 1:
                ax.set_xlabel("x (m, robot base frame)")
            if c == 0:
                ax.set_ylabel("y (m)")
            cb = fig.colorbar(im, ax=ax, shrink=0.8, label="objects per cell")
            cb.locator = MaxNLocator(integer=True)
            cb.update_ticks()
    lim = max(0.5, _extent(st))
    axes[0, 0].set_xlim(-lim, lim)
    axes[0, 0].set_ylim(-lim, lim)
    fig.suptitle(f"{title}: pick positions ({MAP_BIN * 100:.0f} cm cells)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _extent(st: LabelStats) -> float:
    """Half-width (m) of the square that holds every mapped cell, plus a margin."""
    total = sum(st.maps.values())
    ij = np.argwhere(total > 0)
    if ij.size == 0:
        return MAP_RANGE
    lo = -MAP_RANGE + MAP_BIN * ij.min()
    hi = -MAP_RANGE + MAP_BIN * (ij.max() + 1)
    return float(min(MAP_RANGE, max(abs(lo), abs(hi)) + 0.1))


def plot_planning_time(st: LabelStats, path: Path, title: str) -> None:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 4.5))
    edges = np.concatenate([[TIME_EDGES[0] / 10**0.1], TIME_EDGES, [TIME_EDGES[-1] * 10**0.1]])
    used = [int(i) for v in VERDICTS for i in np.nonzero(st.time_hist[v])[0]]
    for v in VERDICTS:
        h = st.time_hist[v]
        if h.sum():
            ax.stairs(
                h,
                edges,
                label=f"{v} (n={int(h.sum())}, median ≤ {st.time_quantile(0.5, [v]):.3g} s)",
                color=COLOURS[v],
                linewidth=1.8,
            )
    if used:
        ax.set_xlim(edges[max(0, min(used) - 1)], edges[min(len(edges) - 1, max(used) + 2)])
    ax.set_xscale("log")
    ax.set_xlabel("planning time per object (s, log scale)")
    ax.set_ylabel("objects")
    ax.set_title(f"{title}: planning time distribution")
    ax.legend(frameon=False, fontsize=9, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_plots(st: LabelStats, outdir: Path, title: str) -> list[Path]:
    """Write every figure into ``outdir`` (created); returns the paths written."""
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    out = []
    for name, fn in (
        ("feasibility", plot_feasibility),
        ("causes", plot_causes),
        ("go_ratios", plot_go_ratios),
        ("breakdown", plot_breakdown),
        ("pick_maps", plot_maps),
        ("planning_time", plot_planning_time),
    ):
        p = outdir / f"{name}.png"
        fn(st, p, title)
        out.append(p)
    return out
