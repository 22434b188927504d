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

from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from grnfactory.dataset.scene_file import load_scene_file  # noqa: F401  (re-exported: runner and tests import it here)
from grnfactory.labels import GRASP_TYPES
from grnfactory.learn.graph import EDGE_SELF, build_graph, planning_frame
from grnfactory.learn.models import GRN
from grnfactory.learn.store import GraphStore
from grnfactory.scene import Scene


@torch.no_grad()
def predict_scene(
    model: nn.Module,
    scene: Scene,
    robot: str | None = None,
    obstruction_threshold: float = 0.1,
    report_threshold: float = 0.02,
) -> dict[str, Any]:
    """Per movable object: action and per-type probabilities, IK and obstruction predictions, causes."""
    transform = planning_frame(robot) if robot else None
    g = build_graph(scene, None, transform)
    b = GraphStore.from_graphs([g], robot or "unknown").batch(np.array([0]))
    model.eval()
    out = model(b, mode="predict") if isinstance(model, GRN) else model(b)
    f = torch.sigmoid(out.f).numpy()
    ik = torch.sigmoid(out.ik).numpy() if out.ik is not None else None
    go = out.go.numpy() if out.go is not None else None
    src, dst = g.edge_index
    movable = np.flatnonzero(g.movable)
    objects = []
    for row, node in enumerate(movable):
        types: dict[str, Any] = {}
        edges = np.flatnonzero((dst == node) & (g.edge_kind != EDGE_SELF))
        for i, gt in enumerate(GRASP_TYPES):
            entry: dict[str, Any] = {"p_feasible": float(f[row, 1 + i]), "feasible": bool(f[row, 1 + i] >= 0.5)}
            if ik is not None and go is not None:
                entry["p_ik"] = float(ik[row, i])
                obs = sorted(
                    ((g.object_ids[src[e]], float(go[e, i])) for e in edges if go[e, i] >= report_threshold),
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
                "id": g.object_ids[node],
                "p_action": float(f[row, 0]),
                "action_feasible": bool(f[row, 0] >= 0.5),
                "grasps": types,
            }
        )
    return {
        "scene_id": scene.scene_id,
        "robot": robot,
        "threshold": 0.5,
        "obstruction_threshold": obstruction_threshold,
        "objects": objects,
    }


def draw_prediction(scene: Scene, pred: dict[str, Any], path: Path, title: str | None = None) -> Path:
    """The ``--png`` picture (GRN Fig. 1 style, 3D with the robot): see :mod:`grnfactory.view.figure`."""
    from grnfactory.view.figure import draw_prediction as draw

    return draw(scene, pred, path, title)
