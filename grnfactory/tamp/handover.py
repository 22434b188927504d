"""Handover query (paper App. C.3, Fig. 10): where can two Pandas across a wall hand an object over?

Candidate positions are sampled near the wall (half-way between the robots, the intersection of
their workspaces): the object's centre within 0.1 m of the wall's mid-plane, never inside a wall
part — in a window, or just in front of or behind the wall. All candidates are evaluated with ONE
GRN query per robot: one scene holds a copy of the object per candidate (a movable node each), and
the proximity edges between candidate nodes are removed from the graph, so no candidate sees
another. Each robot sees the scene in its own base frame. A candidate is predicted feasible when
both robots' P(action) > 0.5. The geometric check runs the annotator's pick pipeline for each
candidate alone, once per robot (the other robot is not modelled as an obstacle: the handover's two
grasps are checked independently, as the paper's two Pick-Place sub-actions).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from grnfactory.scene import Pose, Scene
from grnfactory.tamp.problems import HANDOVER_DISTANCE, Problem


def in_robot_frame(scene: Scene, base_pose: tuple[float, float, float, float]) -> Scene:
    """``scene`` re-expressed in the frame of a robot whose base is at ``base_pose`` (scene frame).
    Only the root (``base``) moves; every other pose is relative to its support and follows."""
    x, y, z, yaw = base_pose
    robot = Pose(x, y, z, yaw)
    objs = []
    by_id: dict[str, Pose] = {}
    for o in scene.objects:
        if o.frame_id == "world":
            p = robot.relative(o.abs_pose)
            o = replace(o, pose=p, abs_pose=p)
        else:
            o = replace(o, abs_pose=by_id[o.frame_id].compose(o.pose))
        by_id[o.id] = o.abs_pose
        objs.append(o)
    return replace(scene, objects=tuple(objs))


def candidates_scene(problem: Problem, positions: np.ndarray) -> Scene:
    """The problem's fixed objects plus one copy of its object per position [K,3] (object0..K-1)."""
    obj = problem.scene.get(problem.target)
    base = problem.scene.get("base")
    fixed = list(problem.scene.fixed_objects)
    movable = []
    for k, (x, y, z) in enumerate(positions):
        a = Pose(float(x), float(y), float(z), 0.0)
        movable.append(replace(obj, id=f"object{k}", abs_pose=a, pose=base.abs_pose.relative(a), frame_id="base"))
    return replace(problem.scene, objects=tuple(fixed + movable))


#: candidate centres lie within this distance of the wall's mid-plane (m)
WALL_BAND = 0.1


def sample_positions(problem: Problem, n: int, rng: np.random.Generator, max_draws: int = 100_000) -> np.ndarray:
    """[n,3] candidate object centres near the wall: x within :data:`WALL_BAND` of its mid-plane,
    y in [-0.6, 0.6], z in [0.25, 0.7] (m), the object (at yaw 0) never inside a wall part (1 mm
    clearance): in a window or just in front of or behind the wall. Rejection sampling."""
    xw = HANDOVER_DISTANCE / 2
    half = np.asarray(problem.scene.get(problem.target).dimensions) / 2 + 0.001
    walls = [o for o in problem.scene.fixed_objects if o.id != "base"]
    lo = (
        np.array([[o.abs_pose.x, o.abs_pose.y, o.abs_pose.z] for o in walls])
        - np.array([o.dimensions for o in walls]) / 2
    )
    hi = lo + np.array([o.dimensions for o in walls])
    out: list[np.ndarray] = []
    for _ in range(max_draws):
        if len(out) >= n:
            break
        c = np.array([xw + rng.uniform(-WALL_BAND, WALL_BAND), rng.uniform(-0.6, 0.6), rng.uniform(0.25, 0.7)])
        if not np.any(np.all((c + half > lo) & (c - half < hi), axis=1)):
            out.append(c)
    if len(out) < n:
        raise ValueError(f"only {len(out)} of {n} handover positions found outside the wall")
    return np.stack(out)


def grn_candidate_probs(model, scene: Scene, robot: str) -> np.ndarray:
    """[K] P(action) of the K movable nodes of ``scene`` from ONE forward pass, with no proximity
    edges between movable nodes (the candidates)."""
    import torch

    from grnfactory.learn.graph import EDGE_PROXIMITY, build_graph, planning_frame
    from grnfactory.learn.models import GRN
    from grnfactory.learn.store import GraphStore

    g = build_graph(scene, None, planning_frame(robot))
    src, dst = g.edge_index
    keep = ~((g.edge_kind == EDGE_PROXIMITY) & g.movable[src] & g.movable[dst])
    g = replace(
        g, edge_index=g.edge_index[:, keep], edge_kind=g.edge_kind[keep], go=g.go[keep], go_mask=g.go_mask[keep]
    )
    b = GraphStore.from_graphs([g], robot).batch(np.array([0]))
    model.eval()
    with torch.no_grad():
        out = model(b, mode="predict") if isinstance(model, GRN) else model(b)
    return torch.sigmoid(out.f).numpy()[:, 0]


def handover_query(
    problem: Problem, checkpoint: Path, n: int = 40, seed: int = 0, check: bool = True
) -> dict[str, Any]:
    """Predicted and (``check``) geometric feasibility of ``n`` sampled handover positions; one GRN
    query per robot. Returns positions, probabilities, verdicts, precision/recall and timings."""
    import time

    from grnfactory.annotate.params import default_params
    from grnfactory.annotate.pipeline import ObjectAnnotator
    from grnfactory.learn.checkpoint import load_checkpoint
    from grnfactory.robots import get_robot

    rng = np.random.default_rng([41, seed])
    model, _ = load_checkpoint(Path(checkpoint))
    pos = sample_positions(problem, n, rng)
    scene = candidates_scene(problem, pos)
    t = time.perf_counter()
    probs = np.stack([grn_candidate_probs(model, in_robot_frame(scene, bp), "panda") for bp in problem.base_poses])
    t_grn = time.perf_counter() - t
    pred = (probs > 0.5).all(axis=0)
    out: dict[str, Any] = {"positions": pos.tolist(), "p_action": probs.tolist(), "predicted": pred.tolist(),
                           "grn_queries": len(problem.base_poses), "grn_time_s": t_grn}  # fmt: skip
    if check:
        robot, params = get_robot("panda"), default_params("panda")
        truth = np.ones(n, dtype=bool)
        t = time.perf_counter()
        for bp in problem.base_poses:
            for k in range(n):
                if not truth[k]:
                    continue
                one = candidates_scene(problem, pos[k : k + 1])
                a = ObjectAnnotator(robot, in_robot_frame(one, bp), params).annotate("object0", rng)
                truth[k] &= a.action_feasible
        tp = int((pred & truth).sum())
        out.update(
            truth=truth.tolist(),
            geometric_time_s=time.perf_counter() - t,
            precision=tp / max(int(pred.sum()), 1),
            recall=tp / max(int(truth.sum()), 1),
            fraction_predicted=float(pred.mean()),
            fraction_feasible=float(truth.mean()),
        )
    return out


def draw_handover(problem: Problem, res: dict[str, Any], path: Path) -> Path:
    """Fig. 10 style: the wall seen from panda_a (y right-to-left, z up), windows white; candidates
    coloured by min over robots of P(action); a ring marks the geometrically feasible ones."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    fig, ax = plt.subplots(figsize=(7, 4))
    for o in problem.scene.fixed_objects:
        if o.id == "base":
            continue
        p, (_, w, h) = o.abs_pose, o.dimensions
        ax.add_patch(Rectangle((p.y - w / 2, p.z - h / 2), w, h, fc="0.75", ec="0.5"))
    pos, p = np.asarray(res["positions"]), np.asarray(res["p_action"]).min(axis=0)
    sc = ax.scatter(pos[:, 1], pos[:, 2], c=p, cmap="RdYlGn", vmin=0, vmax=1, s=40, ec="k", zorder=3)
    if "truth" in res:
        t = np.asarray(res["truth"], bool)
        ax.scatter(
            pos[t, 1], pos[t, 2], s=140, facecolors="none", edgecolors="b", zorder=4, label="geometric: feasible"
        )
        ax.legend(loc="upper right", fontsize=7)
    fig.colorbar(sc, ax=ax, label="GRN: min over robots of P(action)")
    ax.set_xlim(0.7, -0.7)
    ax.set_ylim(0, 1.0)
    ax.set_aspect("equal")
    ax.set_xlabel("y (m, panda_a frame)")
    ax.set_ylabel("z (m)")
    title = f"handover seed {problem.seed}: {int(np.sum(res['predicted']))}/{len(pos)} predicted feasible"
    if "precision" in res:
        title += f", precision {res['precision']:.2f}, recall {res['recall']:.2f}"
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


__all__ = ["draw_handover", "handover_query", "in_robot_frame"]
