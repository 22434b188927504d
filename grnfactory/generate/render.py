"""Draw one scene as a 3D PNG (matplotlib, Agg): fixed parts in muted colours, movable boxes bright."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from grnfactory.errors import DatasetError
from grnfactory.scene import ObjectKind, Scene

#: fixed objects: greys (base, obstacles) and browns (structure parts; support surfaces lighter)
_FIXED = {ObjectKind.BASE: "#d9d4c7", ObjectKind.STRUCTURE: "#b08a5a", ObjectKind.OBSTACLE: "#5b6770"}
_SUPPORT = "#caa472"
#: movable boxes: saturated colours, none grey or brown, so they never read as fixed objects
#: (tab10 without its brown and grey, and further saturated hues; 16 colours, then repeated)
MOVABLE_PALETTE: tuple[str, ...] = (
    "#1f77b4",
    "#d62728",
    "#2ca02c",
    "#9467bd",
    "#e377c2",
    "#17becf",
    "#ff7f0e",
    "#bcbd22",
    "#e7298a",
    "#66a61e",
    "#1b9e77",
    "#ffd92f",
    "#00ced1",
    "#4169e1",
    "#8a2be2",
    "#dc143c",
)


def fixed_colours() -> tuple[str, ...]:
    """Every colour a fixed object may be drawn in."""
    return (*_FIXED.values(), _SUPPORT)


def movable_colour(k: int) -> str:
    """The colour of the k-th movable box (0-based)."""
    return MOVABLE_PALETTE[k % len(MOVABLE_PALETTE)]


#: approximate base footprint of each robot family (m), drawn as the robot marker
_ROBOT_BASE = {"panda": (0.2, 0.2, 0.3), "pr2": (0.66, 0.66, 0.35)}


def box_faces(x: float, y: float, z: float, yaw: float, dims: tuple[float, float, float]) -> list[np.ndarray]:
    """The 6 faces of an upright box, each [4,3] (m)."""
    hx, hy, hz = (d / 2 for d in dims)
    c, s = math.cos(yaw), math.sin(yaw)
    local = np.array([[sx * hx, sy * hy, sz * hz] for sz in (-1, 1) for sy in (-1, 1) for sx in (-1, 1)])
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    v = local @ rot.T + (x, y, z)
    idx = [(0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5)]
    return [v[list(f)] for f in idx]


def render_scene(
    scene: Scene, out: Path, view: tuple[float, float] = (28.0, -62.0), extent: float | None = None
) -> Path:
    """Write a PNG of ``scene`` to ``out``; ``view`` is (elevation, azimuth) in degrees."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    fig = plt.figure(figsize=(9, 7.5), dpi=120)
    ax = fig.add_subplot(projection="3d")
    movable = [o for o in scene.objects if not o.fixed]
    if extent is None:
        pts = np.array([(o.abs_pose.x, o.abs_pose.y) for o in scene.objects[1:]] or [(1.0, 1.0)])
        extent = float(max(0.6, np.abs(pts).max() + 0.2))
    for o in scene.objects:
        p = o.abs_pose
        if o.kind is ObjectKind.BASE:  # the floor pane shows it (a polygon would hide what stands on it)
            ax.zaxis.set_pane_color((0.85, 0.83, 0.78, 0.6))
            ax.xaxis.set_pane_color((0.97, 0.97, 0.97, 0.3))
            ax.yaxis.set_pane_color((0.97, 0.97, 0.97, 0.3))
            continue
        if o.fixed:
            colour = _SUPPORT if (o.support and o.kind is ObjectKind.STRUCTURE) else _FIXED[o.kind]
            alpha = 0.35 if o.kind is ObjectKind.STRUCTURE else 0.85
        else:
            colour, alpha = movable_colour(movable.index(o)), 1.0
        faces = box_faces(p.x, p.y, p.z, p.yaw, o.dimensions)
        ax.add_collection3d(Poly3DCollection(faces, facecolor=colour, edgecolor="#333333", linewidths=0.3, alpha=alpha))
        if not o.fixed:
            ax.text(p.x, p.y, p.z + o.dimensions[2] / 2 + 0.03, o.id.replace("object", "o"), fontsize=7, ha="center")
    # the robot base: a vertical marker at the origin and an arrow along +x (the way it faces)
    bl, bw, bh = _ROBOT_BASE.get(scene.robot.split("_")[0], (0.2, 0.2, 0.3))
    ax.add_collection3d(
        Poly3DCollection(
            box_faces(-0.02, 0.0, bh / 2, 0.0, (bl, bw, bh)),
            facecolor="#111111",
            edgecolor="black",
            linewidths=0.5,
            alpha=0.7,
        )
    )
    ax.quiver(bl / 2, 0, 0.02, 0.25, 0, 0, color="red", arrow_length_ratio=0.3, linewidth=2.5)
    ax.text(
        0, 0, bh + 0.06, f"robot base ({scene.robot}), facing +x", fontsize=8, ha="center", color="black", zorder=10
    )
    ax.set_xlim(-extent, extent)
    ax.set_ylim(-extent, extent)
    zmax = max(0.8, max(o.abs_pose.z + o.dimensions[2] / 2 for o in scene.objects[1:]) if len(scene) > 1 else 0.8)
    ax.set_zlim(0, zmax)
    ax.set_box_aspect((2 * extent, 2 * extent, zmax), zoom=1.12)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.view_init(*view)
    n_fixed = len(scene) - len(movable)
    ax.set_title(
        f"{scene.recipe} · {scene.split} · {scene.scene_id}\n{len(movable)} movable (colours), "
        f"{n_fixed} fixed (brown: support surfaces, grey: obstacles)",
        fontsize=10,
    )
    out = Path(out)
    fig.subplots_adjust(left=0.0, right=1.0, bottom=0.02, top=0.92)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(out, format="png")
    except OSError as exc:
        raise DatasetError(f"{out}: cannot write the picture ({exc.strerror or exc})") from None
    finally:
        plt.close(fig)
    return out
