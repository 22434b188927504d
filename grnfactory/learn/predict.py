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

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from torch import nn

from grnfactory.dataset.scene_file import load_scene_file  # noqa: F401  (re-exported: runner and tests import it here)
from grnfactory.errors import ModelError
from grnfactory.labels import GRASP_TYPES
from grnfactory.learn.fast import Predictor
from grnfactory.learn.graph import EDGE_SELF
from grnfactory.scene import Scene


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


def draw_prediction(scene: Scene, pred: dict[str, Any], path: Path, title: str | None = None) -> Path:
    """The ``--png`` picture (GRN Fig. 1 style, 3D with the robot): see :mod:`grnfactory.view.figure`."""
    from grnfactory.view.figure import draw_prediction as draw

    return draw(scene, pred, path, title)
