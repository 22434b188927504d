"""One scene in, per-object feasibility and infeasibility causes out (JSON), and a Fig.-1-style PNG.

Scene files: a grnfactory Scene JSON (``Scene.to_dict``: ``scene_id`` + an ``objects`` list) or the
published GRN scene JSON (``{"objects": {id: {frame_id, pose, abs_pose?, dimensions, fixed, support?}}}``,
formats.md §1.1; ``abs_pose`` is composed from the support chain when absent; root frames ``world``
and ``odom_combined`` both mean the robot frame).

Causes of an infeasible grasp type (predicted F < 0.5): ``no_ik`` when predicted IK < 0.5, else
``obstructed`` by the neighbours whose predicted ratio ρ ≥ ``obstruction_threshold`` (listed with
their ratios), else ``other`` (e.g. motion planning). Baselines predict F only, so their causes are
``unknown``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from torch import nn

from grnfactory.errors import ModelError, SceneError
from grnfactory.labels import GRASP_TYPES
from grnfactory.learn.fast import Predictor
from grnfactory.learn.graph import EDGE_SELF
from grnfactory.scene import BASE_ID, SCENE_ID, WORLD_FRAME, ObjectKind, Pose, Scene, SceneObject

ROOT_FRAMES = (WORLD_FRAME, "odom_combined")


def _published_scene(d: dict[str, Any], scene_id: str) -> Scene:
    raw = d["objects"]
    ids = list(raw)
    abs_cache: dict[str, Pose] = {}

    def abs_of(oid: str, depth: int = 0) -> Pose:
        if oid in abs_cache:
            return abs_cache[oid]
        o = raw[oid]
        if o.get("abs_pose") is not None:
            a = o["abs_pose"]
            p = Pose(float(a[0]), float(a[1]), float(a[2]), float(a[-1]))
        else:
            r = o["pose"]
            rel = Pose(float(r[0]), float(r[1]), float(r[2]), float(r[-1]))
            parent = o["frame_id"]
            if parent in ROOT_FRAMES:
                p = rel
            elif parent in raw and depth < len(raw):
                p = abs_of(parent, depth + 1).compose(rel)
            else:
                raise SceneError(f"{scene_id}: object {oid!r} has unknown frame {parent!r}")
        abs_cache[oid] = p
        return p

    objects = []
    for oid in ids:
        o = raw[oid]
        r = o["pose"]
        frame = WORLD_FRAME if o["frame_id"] in ROOT_FRAMES else str(o["frame_id"])
        fixed = bool(o["fixed"])
        support = bool(o.get("support", False))
        kind = (
            ObjectKind.BASE
            if oid == BASE_ID
            else (ObjectKind.MOVABLE if not fixed else (ObjectKind.STRUCTURE if support else ObjectKind.OBSTACLE))
        )
        objects.append(
            SceneObject(
                oid,
                kind,
                tuple(float(v) for v in o["dimensions"]),  # type: ignore[arg-type]
                Pose(float(r[0]), float(r[1]), float(r[2]), float(r[-1])),
                abs_of(oid),
                frame,
                fixed,
                support,
            )
        )
    return Scene(scene_id, "published", "unknown", "test", 0, 0, tuple(objects))


def load_scene_file(path: Path) -> Scene:
    """A Scene from a grnfactory or published-GRN scene JSON file (SceneError if neither)."""
    path = Path(path)
    try:
        d = json.loads(path.read_text())
    except FileNotFoundError:
        raise SceneError(f"{path}: no such scene file") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise SceneError(f"{path}: not a JSON file ({exc})") from None
    if not isinstance(d, dict) or "objects" not in d:
        raise SceneError(f"{path}: not a scene (no 'objects')")
    try:
        if isinstance(d["objects"], list):
            scene = Scene.from_dict(d)
        elif isinstance(d["objects"], dict):
            sid = path.stem if SCENE_ID.match(path.stem) else "scene_0"
            scene = _published_scene(d, sid)
        else:
            raise SceneError("'objects' must be a list or a dict")
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise SceneError(f"{path}: malformed scene ({type(exc).__name__}: {exc})") from None
    except SceneError as exc:
        raise SceneError(f"{path}: {exc}") from None
    if not scene.objects or scene.objects[0].id != BASE_ID:
        raise SceneError(f"{path}: the first object must be {BASE_ID!r} (the published format requires it)")
    if not scene.movable:
        raise SceneError(f"{path}: the scene has no movable object to predict")
    return scene


def predict_scene(
    model: nn.Module,
    scene: Scene,
    robot: str | None = None,
    obstruction_threshold: float = 0.1,
    report_threshold: float = 0.02,
) -> dict[str, Any]:
    """Per movable object: action and per-type probabilities, IK and obstruction predictions, causes."""
    return predict_scenes(model, [scene], robot, obstruction_threshold, report_threshold)[0]


def predict_scenes(
    model: nn.Module | Predictor,
    scenes: Sequence[Scene],
    robot: str | None = None,
    obstruction_threshold: float = 0.1,
    report_threshold: float = 0.02,
) -> list[dict[str, Any]]:
    """:func:`predict_scene` for many scenes in one batched forward (the fast path for GRN).

    ``model`` may be a :class:`~grnfactory.learn.fast.Predictor` (reuse one across calls: it holds
    the fused weights). Raises ModelError when an output is not finite (never NaN in the result).
    """
    pred = model if isinstance(model, Predictor) else Predictor(model, robot)
    g, f, ik, go = pred.run(scenes)
    for name, arr in (("F", f), ("IK", ik), ("GO", go)):
        if arr is not None and not np.isfinite(arr).all():
            # never write NaN into a prediction: a non-finite output is an error, not a number
            bad = scenes[0].scene_id if len(scenes) == 1 else f"{len(scenes)} scenes"
            raise ModelError(f"{bad}: the model's {name} output is not finite (NaN/inf weights or scene values)")
    results = []
    for k, scene in enumerate(scenes):
        ids = g.object_ids[k]
        base = int(g.node_ptr[k])
        e0, e1 = int(g.edge_ptr[k]), int(g.edge_ptr[k + 1])
        src, dst, kind = g.src[e0:e1], g.dst[e0:e1], g.kind[e0:e1]
        objects = []
        for row in range(int(g.move_ptr[k]), int(g.move_ptr[k + 1])):
            node = int(g.movable_index[row])
            types: dict[str, Any] = {}
            edges = np.flatnonzero((dst == node) & (kind != EDGE_SELF))
            for i, gt in enumerate(GRASP_TYPES):
                entry: dict[str, Any] = {"p_feasible": float(f[row, 1 + i]), "feasible": bool(f[row, 1 + i] >= 0.5)}
                if ik is not None and go is not None:
                    entry["p_ik"] = float(ik[row, i])
                    obs = sorted(
                        (
                            (ids[src[e] - base], float(go[e0 + e, i]))
                            for e in edges
                            if go[e0 + e, i] >= report_threshold
                        ),
                        key=lambda t: (-t[1], t[0]),
                    )
                    entry["obstructors"] = [{"id": oid, "ratio": round(r, 4)} for oid, r in obs]
                    if entry["feasible"]:
                        entry["cause"] = None
                    elif entry["p_ik"] < 0.5:
                        entry["cause"] = "no_ik"
                    elif any(r >= obstruction_threshold for _, r in obs):
                        entry["cause"] = "obstructed"
                    else:
                        entry["cause"] = "other"
                else:
                    entry["cause"] = None if entry["feasible"] else "unknown"
                types[gt] = entry
            objects.append(
                {
                    "id": ids[node - base],
                    "p_action": float(f[row, 0]),
                    "action_feasible": bool(f[row, 0] >= 0.5),
                    "grasps": types,
                }
            )
        results.append(
            {
                "scene_id": scene.scene_id,
                "robot": robot,
                "threshold": 0.5,
                "obstruction_threshold": obstruction_threshold,
                "objects": objects,
            }
        )
    return results


def _corners(o: SceneObject) -> np.ndarray:
    l, w = o.dimensions[0] / 2, o.dimensions[1] / 2
    c, s = math.cos(o.abs_pose.yaw), math.sin(o.abs_pose.yaw)
    local = np.array([[l, w], [-l, w], [-l, -w], [l, -w]])
    return local @ np.array([[c, s], [-s, c]]) + [o.abs_pose.x, o.abs_pose.y]


def draw_prediction(scene: Scene, pred: dict[str, Any], path: Path, title: str | None = None) -> Path:
    """Top view: fixed boxes grey, movable boxes filled by P(action); each side face drawn in the colour
    of its grasp type's P(feasible) (Top as the centre dot); arrows from obstructors of infeasible
    types, labelled with the type and ratio. Robot base at the origin (black triangle, facing +x)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon

    cmap = plt.get_cmap("RdYlGn")
    by_id = {o["id"]: o for o in pred["objects"]}
    fig, ax = plt.subplots(figsize=(7.5, 7))
    for o in sorted(scene.objects[1:], key=lambda o: o.abs_pose.z + o.dimensions[2] / 2):
        corners = _corners(o)
        if o.fixed:
            ax.add_patch(Polygon(corners, closed=True, fc="0.85", ec="0.5", lw=0.8, zorder=1))
            continue
        p = by_id[o.id]
        ax.add_patch(Polygon(corners, closed=True, fc=cmap(p["p_action"]), ec="k", lw=0.6, alpha=0.6, zorder=3))
        # faces in local order: Front (+x) = corners 3→0, Left (+y) 0→1, Rear (−x) 1→2, Right (−y) 2→3
        for gt, (a, b) in {"Front": (3, 0), "Left": (0, 1), "Rear": (1, 2), "Right": (2, 3)}.items():
            ax.plot(
                *zip(corners[a], corners[b]),
                color=cmap(p["grasps"][gt]["p_feasible"]),
                lw=3.5,
                zorder=4,
                solid_capstyle="butt",
            )
        ax.scatter([o.abs_pose.x], [o.abs_pose.y], s=40, color=cmap(p["grasps"]["Top"]["p_feasible"]), ec="k", zorder=5)
        ax.annotate(o.id, (o.abs_pose.x, o.abs_pose.y), textcoords="offset points", xytext=(6, 6), fontsize=7, zorder=6)
        for gt, e in p["grasps"].items():
            if e.get("cause") != "obstructed":
                continue
            for ob in e["obstructors"][:2]:
                q = scene.get(ob["id"]).abs_pose
                ax.annotate(
                    "",
                    xy=(o.abs_pose.x, o.abs_pose.y),
                    xytext=(q.x, q.y),
                    zorder=5,
                    arrowprops={"arrowstyle": "->", "color": "tab:red", "lw": 1.0, "alpha": 0.7},
                )
                ax.text(
                    (q.x + o.abs_pose.x) / 2,
                    (q.y + o.abs_pose.y) / 2,
                    f"{gt} {ob['ratio']:.2f}",
                    fontsize=6,
                    color="tab:red",
                    zorder=6,
                )
    ax.scatter([0], [0], marker=">", s=160, color="k", zorder=6)
    pts = np.concatenate([_corners(o) for o in scene.objects[1:]] + [np.zeros((1, 2))])
    lo, hi = pts.min(axis=0) - 0.1, pts.max(axis=0) + 0.1
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x (m, robot frame)")
    ax.set_ylabel("y (m)")
    sm = plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(0, 1))
    fig.colorbar(sm, ax=ax, shrink=0.7, label="predicted feasibility (box: action; sides/dot: grasp type)")
    ax.set_title(title or f"{scene.scene_id}: predicted pick feasibility")
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
