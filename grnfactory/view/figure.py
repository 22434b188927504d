"""The ``predict --png`` picture (GRN Fig. 1 style): a 3D view and a cause panel.

3D view: the robot (its URDF meshes at home), fixed boxes grey/brown (the floor cut to the scene),
movable boxes filled by P(action), one approach arrow per grasp type at the face it enters,
coloured by P(feasible) (dashed: predicted no IK); the obstructors of one focus object filled in a
gradient of their predicted ratio ρ. Obstruction is never drawn as an arrow, so a support surface
(the ``base`` or a shelf) never becomes an arrow from the origin: supports appear in the cause
panel as ``support <id> ρ``. Object labels are placed by :func:`place_labels` (never overlapping;
a label with no free spot is dropped). Right: per object its P(action) and the predicted cause of
each infeasible type, truncated with a count when the panel is full.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from grnfactory.labels import GRASP_TYPES
from grnfactory.scene import ObjectKind, Scene, SceneObject
from grnfactory.view import model as vm
from grnfactory.view.meshes import box_corners

#: characters per cause-panel line (monospace 7.6 pt in the panel's width); longer lines end in "…"
PANEL_CHARS = 72
CAUSE_NAMES = {"no_ik": "no IK", "obstructed": "obstructed", "other": "other (motion)", "unknown": "infeasible"}
_FACES = [(0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5)]


@dataclass(frozen=True)
class Label:
    """A label to place: text, anchor in display pixels, priority (lower is placed first)."""

    text: str
    anchor: tuple[float, float]
    priority: float


def _overlap(a: tuple[float, float, float, float], b: tuple[float, float, float, float], pad: float) -> bool:
    return not (a[2] + pad <= b[0] or b[2] + pad <= a[0] or a[3] + pad <= b[1] or b[3] + pad <= a[1])


def place_labels(
    labels: list[Label],
    size_of: Any,
    bounds: tuple[float, float, float, float],
    offsets: tuple[tuple[float, float], ...] = (
        (6, 6),
        (6, -6),
        (-6, 6),
        (-6, -6),
        (0, 16),
        (0, -16),
        (16, 0),
        (-16, 0),
    ),
    pad: float = 2.0,
    blocked: list[tuple[float, float, float, float]] | None = None,
) -> list[tuple[Label, tuple[float, float, float, float] | None]]:
    """The placement rule: labels in priority order (then text), each at the first offset around its
    anchor (pixels; + right/up; the box extends away from the anchor) whose box lies inside ``bounds``
    (x0, y0, x1, y1) and clears every placed box and ``blocked`` by ``pad``; otherwise dropped
    (None). ``size_of(text) -> (w, h)`` in pixels. Returns (label, box or None) in input order."""
    placed: list[tuple[float, float, float, float]] = list(blocked or [])
    result: dict[int, tuple[float, float, float, float] | None] = {}
    order = sorted(range(len(labels)), key=lambda i: (labels[i].priority, labels[i].text))
    for i in order:
        lab = labels[i]
        w, h = size_of(lab.text)
        result[i] = None
        for dx, dy in offsets:
            x0 = lab.anchor[0] + dx if dx >= 0 else lab.anchor[0] + dx - w
            if dx == 0:
                x0 = lab.anchor[0] - w / 2
            y0 = lab.anchor[1] + dy if dy >= 0 else lab.anchor[1] + dy - h
            if dy == 0:
                y0 = lab.anchor[1] - h / 2
            box = (x0, y0, x0 + w, y0 + h)
            if box[0] < bounds[0] or box[1] < bounds[1] or box[2] > bounds[2] or box[3] > bounds[3]:
                continue
            if any(_overlap(box, p, pad) for p in placed):
                continue
            placed.append(box)
            result[i] = box
            break
    return [(labels[i], result[i]) for i in range(len(labels))]


def _is_support(o: SceneObject) -> bool:
    return o.kind is ObjectKind.BASE or o.support


def choose_focus(pred: dict[str, Any]) -> str | None:
    """The object whose obstructors are shaded: the predicted-infeasible object with the strongest
    predicted obstruction, else the least pickable object."""
    best: tuple[float, str] | None = None
    for p in pred["objects"]:
        rho = max(
            (ob["ratio"] for e in p["grasps"].values() if not e["feasible"] for ob in e.get("obstructors", [])),
            default=0.0,
        )
        key = (-(rho if not p["action_feasible"] else rho / 10), p["id"])
        if best is None or key < best:
            best = key
    return None if best is None else best[1]


def focus_obstructors(scene: Scene, pred: dict[str, Any], focus: str | None) -> dict[str, float]:
    """Obstructor id -> max predicted ρ over the focus object's infeasible types (supports included)."""
    out: dict[str, float] = {}
    for p in pred["objects"]:
        if p["id"] != focus:
            continue
        for e in p["grasps"].values():
            if e["feasible"]:
                continue
            for ob in e.get("obstructors", []):
                out[ob["id"]] = max(out.get(ob["id"], 0.0), float(ob["ratio"]))
    return out


def cause_lines(scene: Scene, pred: dict[str, Any], max_lines: int, focus: str | None) -> list[str]:
    """The cause panel, at most ``max_lines`` lines: per object a header and one line per infeasible
    type; when full, the last line counts the objects left out."""
    ids = [o["id"] for o in pred["objects"]]
    ids.sort(key=lambda i: (i != focus, int(i[6:]) if i[6:].isdigit() else 0, i))
    by_id = {o["id"]: o for o in pred["objects"]}
    blocks = []
    for oid in ids:
        p = by_id[oid]
        mark = "pickable" if p["action_feasible"] else "NOT pickable"
        lines = [f"{oid}{' (focus)' if oid == focus else ''}: P(pick) {p['p_action']:.2f}, {mark}"]
        ok = [g for g in GRASP_TYPES if p["grasps"][g]["feasible"]]
        if ok:
            lines.append("   feasible: " + ", ".join(f"{g} {p['grasps'][g]['p_feasible']:.2f}" for g in ok))
        for g in GRASP_TYPES:
            e = p["grasps"][g]
            if e["feasible"]:
                continue
            cause = e.get("cause") or "infeasible"
            s = f"   {g} {e['p_feasible']:.2f}: {CAUSE_NAMES.get(cause, cause)}"
            obs = []
            for ob in e.get("obstructors", [])[:2]:
                sup = ob["id"] in scene._by_id and _is_support(scene.get(ob["id"]))
                obs.append(f"{'support ' if sup else ''}{ob['id']} {ob['ratio']:.2f}")
            if cause == "obstructed" and obs:
                s += " by " + ", ".join(obs)
            elif cause == "no_ik" and e.get("p_ik") is not None:
                s += f" (P(IK) {e['p_ik']:.2f})"
            lines.append(s)
        blocks.append(lines)
    out: list[str] = []
    for k, lines in enumerate(blocks):
        rest = len(blocks) - k - 1
        need = len(lines) + (1 if rest else 0)
        if len(out) + need > max_lines:
            out.append(f"… {len(blocks) - k} more objects (see the prediction JSON)")
            break
        out += lines
    return out


def draw_prediction(
    scene: Scene, pred: dict[str, Any], path: Path, title: str | None = None, focus: str | None = None
) -> Path:
    """Write the picture to ``path`` (PNG); ``focus`` defaults to :func:`choose_focus`. Returns the path."""
    import matplotlib.pyplot as plt

    fig, _ = prediction_figure(scene, pred, title, focus)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path


def prediction_figure(
    scene: Scene, pred: dict[str, Any], title: str | None = None, focus: str | None = None
) -> tuple[Any, dict[str, Any]]:
    """The figure and what was drawn: ``labels`` [(Label, box px or None)], ``arrows`` [(object,
    type, tail xyz)], ``focus``, ``shaded`` (obstructor id -> ρ), ``lines`` (cause panel)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LinearSegmentedColormap
    from matplotlib.lines import Line2D
    from mpl_toolkits.mplot3d import proj3d
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    # saturated at every value: the usual RdYlGn is pale yellow near 0.5, invisible on the floor
    cmap = LinearSegmentedColormap.from_list("pfeas", ["#b2182b", "#e08214", "#1b7837"])
    focus = focus or choose_focus(pred)
    rho = focus_obstructors(scene, pred, focus)
    by_id = {o["id"]: o for o in pred["objects"]}
    fig = plt.figure(figsize=(14, 7.6), dpi=110)
    ax: Any = fig.add_axes((0.0, 0.13, 0.64, 0.80), projection="3d")
    # layers by zorder (floor, fixed, robot, movable, arrows): matplotlib's depth sort between
    # collections is unreliable, and a movable box must never vanish behind a shelf
    ax.computed_zorder = False
    floor = vm.clipped_base(scene)
    fc_top = box_corners(floor)[[4, 5, 7, 6]]
    ax.add_collection3d(
        Poly3DCollection(
            [fc_top],
            facecolors=vm.fixed_colour(scene.objects[0]),
            edgecolors="0.5",
            linewidths=0.6,
            alpha=0.6,
            zorder=0,
        )
    )
    layers: dict[bool, list[Any]] = {True: [[], [], [], []], False: [[], [], [], []]}
    for o in scene.objects:
        if o.kind is ObjectKind.BASE:
            continue
        c = box_corners(o)
        if o.fixed:
            fc = vm.rho_colour(rho[o.id]) if o.id in rho else vm.fixed_colour(o)
            ec, lw = "0.3", 0.5
        else:
            p = by_id.get(o.id)
            fc = vm.rho_colour(rho[o.id]) if o.id in rho else (cmap(p["p_action"]) if p else "0.6")
            ec, lw = ("#e7298a", 2.4) if o.id == focus else ("k", 0.7)
        L = layers[o.fixed]
        for f in _FACES:
            L[0].append(c[list(f)])
            L[1].append(fc)
            L[2].append(ec)
            L[3].append(lw)
    for fixed, (polys, colours, edges, widths) in layers.items():
        if polys:
            ax.add_collection3d(
                Poly3DCollection(
                    polys,
                    facecolors=colours,
                    edgecolors=edges,
                    linewidths=widths,
                    alpha=0.45 if fixed else 0.95,
                    zorder=1 if fixed else 3,
                )
            )
    robot = pred.get("robot")
    if robot:
        from grnfactory.view.meshes import robot_joint_values, robot_mesh_at

        v, tri = robot_mesh_at(robot, robot_joint_values(robot))
        rc = vm.ROBOT_COLOUR
        if (
            focus is not None
            and all(
                by_id[focus]["grasps"][g].get("cause") == "no_ik"
                for g in GRASP_TYPES
                if not by_id[focus]["grasps"][g]["feasible"]
            )
            and not by_id[focus]["action_feasible"]
        ):
            rc = vm.NO_IK_ROBOT_COLOUR  # Fig. 1: the robot in red where no IK exists
        ax.add_collection3d(
            Poly3DCollection(v[tri], facecolors=rc, edgecolors=rc, linewidths=0.0, alpha=1.0, shade=True, zorder=2)
        )
    arrows = []
    for o in scene.movable:
        p = by_id.get(o.id)
        if p is None:
            continue
        for g in GRASP_TYPES:
            e = p["grasps"][g]
            c, d = vm.face_centre_and_approach(o, g)
            length = vm.arrow_length(o)
            s0 = c - d * length
            style = "--" if e.get("cause") == "no_ik" else "-"
            ax.quiver(
                *s0,
                *(d * length),
                color=cmap(e["p_feasible"]),
                linewidth=2.6,
                arrow_length_ratio=0.35,
                linestyles=style,
                zorder=4,
            )
            arrows.append((o.id, g, s0))
    lo, hi = vm.drawn_extent(scene, 0.1)
    top = max(o.abs_pose.z + o.dimensions[2] / 2 for o in scene.objects)
    zlo = min(0.0, scene.objects[0].abs_pose.z + scene.objects[0].dimensions[2] / 2)
    if robot:
        top = max(top, float(v[:, 2].max()))
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(zlo, top + 0.05)
    ax.set_box_aspect((hi[0] - lo[0], hi[1] - lo[1], top + 0.05 - zlo))
    ax.view_init(elev=30, azim=-62)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]
    probe = fig.text(0, 0, "", fontsize=8)

    def size_of(text: str) -> tuple[float, float]:
        probe.set_text(text)
        bb = probe.get_window_extent(renderer)
        return bb.width + 4, bb.height + 2

    labels = []
    for o in scene.movable:
        p = by_id.get(o.id)
        x, y, _ = proj3d.proj_transform(o.abs_pose.x, o.abs_pose.y, o.abs_pose.z + o.dimensions[2] / 2, ax.get_proj())
        anchor = ax.transData.transform((x, y))
        prio = -1.0 if o.id == focus else (p["p_action"] if p else 1.0)
        labels.append(Label(f"{o.id} {p['p_action']:.2f}" if p else o.id, (float(anchor[0]), float(anchor[1])), prio))
    bb = ax.get_window_extent(renderer)
    placed = place_labels(labels, size_of, (bb.x0, bb.y0, bb.x1, bb.y1))
    probe.remove()
    W, H = fig.bbox.width, fig.bbox.height
    for lab, box in placed:
        if box is None:
            continue
        fig.text(
            (box[0] + 2) / W,
            (box[1] + 1) / H,
            lab.text,
            fontsize=8,
            ha="left",
            va="bottom",
            bbox={"boxstyle": "square,pad=0.1", "fc": "white", "ec": "none", "alpha": 0.8},
        )
        cx, cy = min(max(lab.anchor[0], box[0]), box[2]), min(max(lab.anchor[1], box[1]), box[3])
        fig.add_artist(Line2D([lab.anchor[0] / W, cx / W], [lab.anchor[1] / H, cy / H], color="0.3", lw=0.6))
    # cause panel
    tax = fig.add_axes((0.655, 0.04, 0.34, 0.88))
    tax.axis("off")
    line_h = 0.0205
    lines = cause_lines(scene, pred, int(0.97 / line_h), focus)
    for k, s in enumerate(lines):
        s = s if len(s) <= PANEL_CHARS else s[: PANEL_CHARS - 1] + "…"
        tax.text(
            0.0,
            1.0 - k * line_h,
            s,
            fontsize=7.6,
            family="monospace",
            va="top",
            transform=tax.transAxes,
            color="#b2182b" if "NOT pickable" in s else "#222",
        )
    sm = plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(0, 1))
    cax = fig.add_axes((0.03, 0.07, 0.18, 0.018))
    fig.colorbar(sm, cax=cax, orientation="horizontal", label="P(feasible): boxes (action), arrows (type)")
    rc_map = LinearSegmentedColormap.from_list("rho", [(t, c) for t, c in vm.RHO_STOPS])
    rax = fig.add_axes((0.25, 0.07, 0.18, 0.018))
    fig.colorbar(
        plt.cm.ScalarMappable(cmap=rc_map, norm=plt.Normalize(0, 1)),
        cax=rax,
        orientation="horizontal",
        label=f"predicted ρ: obstructors of {focus}" if focus else "predicted ρ",
    )
    fig.legend(
        handles=[
            Line2D([], [], color="0.3", lw=2, ls="-", label="approach arrow (one per grasp type)"),
            Line2D([], [], color="0.3", lw=2, ls="--", label="dashed: predicted no IK"),
            Line2D([], [], color="#e7298a", lw=2.2, label="focus object"),
        ],
        loc="lower left",
        bbox_to_anchor=(0.45, 0.02),
        fontsize=7.5,
        frameon=False,
    )
    fig.suptitle(title or f"{scene.scene_id}: predicted pick feasibility", x=0.33, y=0.975, fontsize=12)
    shaded = {k: v for k, v in rho.items() if scene.get(k).kind is not ObjectKind.BASE} if rho else {}
    return fig, {"labels": placed, "arrows": arrows, "focus": focus, "shaded": shaded, "lines": lines}
