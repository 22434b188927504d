"""The plan file (format ``grnfactory.plan`` v1, fields in README "Planning with GRN") and the rollout picture.

Fields added to the fixed format: per step ``grasp_index`` (candidate index within its type),
``support`` (the object's support after the step) and ``segments`` (``[name, start, end]`` index
ranges of the trajectory: transit/approach/lift for a pick, carry/lower/retreat/transit for a place);
top level ``message`` (why there is no plan) and ``thresholds``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from grnfactory.errors import GrnFactoryError
from grnfactory.scene import Pose, Scene
from grnfactory.tamp.geometry import Step, move_object
from grnfactory.tamp.planner import PlanResult
from grnfactory.tamp.problems import Problem

FORMAT, VERSION = "grnfactory.plan", 1


def plan_to_dict(problem: Problem, result: PlanResult, planner: str, extra: dict[str, Any] | None = None) -> dict:
    from grnfactory.robots import get_robot

    steps = []
    for st in result.steps:
        steps.append(
            {
                "action": st.action,
                "object": st.object,
                "robot": st.robot,
                "grasp_type": st.grasp_type,
                "grasp_index": int(st.grasp_index),
                "object_pose": [float(v) for v in st.object_pose],
                "support": st.support,
                "joint_names": list(get_robot(st.robot).joint_names),
                "trajectory": np.asarray(st.trajectory, dtype=np.float64).round(6).tolist(),
                "segments": [[n, int(a), int(b)] for n, a, b in st.segments],
            }
        )
    return {
        "format": FORMAT,
        "version": VERSION,
        "problem": problem.family,
        "seed": int(problem.seed),
        "planner": planner,
        "status": result.status,
        "robots": {r: {"base_pose": [float(v) for v in p]} for r, p in zip(problem.robots, problem.base_poses)},
        "scene": problem.scene.to_dict(),
        "target": problem.target,
        "steps": steps,
        "stats": {
            "time_s": round(float(result.time_s), 3),
            "grn_queries": int(result.grn_queries),
            "geometric_calls": int(result.geometric_calls),
        },
        "message": result.message,
        **(extra or {}),
    }


def steps_from_dict(d: dict) -> list[Step]:
    """The steps of a plan dict (for replay)."""
    if d.get("format") != FORMAT or d.get("version") != VERSION:
        raise GrnFactoryError(f"not a {FORMAT} v{VERSION} file")
    return [
        Step(
            s["action"],
            s["object"],
            s["robot"],
            s["grasp_type"],
            int(s["grasp_index"]),
            tuple(s["object_pose"]),
            s["support"],
            np.asarray(s["trajectory"], dtype=np.float64),
            [tuple(x) for x in s["segments"]],
        )  # fmt: skip
        for s in d["steps"]
    ]


def write_plan(d: dict, path: Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(d) + "\n")
    return path


def _draw_scene(ax, scene: Scene, target: str, moving: str | None, dest: Pose | None) -> None:
    from matplotlib.patches import Polygon

    from grnfactory.tamp.placement import corners as _corners

    for o in sorted(scene.objects[1:], key=lambda o: o.abs_pose.z + o.dimensions[2] / 2):
        fc = "0.8" if o.fixed else ("tab:pink" if o.id == target else "tab:blue")
        if o.id == moving:
            fc = "tab:orange"
        ax.add_patch(Polygon(_corners(o), closed=True, fc=fc, ec="k", lw=0.5, alpha=0.45 if o.fixed else 0.8))
    if moving is not None and dest is not None:
        o = scene.get(moving)
        ax.add_patch(Polygon(_corners(o, dest), closed=True, fc="none", ec="tab:orange", lw=1.5, ls="--"))
        ax.annotate("", xy=(dest.x, dest.y), xytext=(o.abs_pose.x, o.abs_pose.y),
                    arrowprops={"arrowstyle": "->", "color": "tab:orange"})  # fmt: skip


def draw_rollout(problem: Problem, steps: list[Step], path: Path, title: str = "") -> Path:
    """Paper Fig. 7/8 style: one top-view panel per pick-place action (plus the initial state):
    the moved box in orange with its destination dashed, the target in pink, fixed boxes grey."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    moves = [(steps[k], steps[k + 1]) for k in range(0, len(steps) - 1, 2)]
    n = len(moves) + 1
    cols = min(n, 4)
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(3.4 * cols, 3.4 * rows), squeeze=False)
    state = problem.scene
    from grnfactory.tamp.placement import corners as _corners

    pts = np.concatenate([_corners(o) for o in problem.scene.objects[1:]] + [np.zeros((1, 2))])
    lo, hi = pts.min(axis=0) - 0.08, pts.max(axis=0) + 0.08
    for i in range(rows * cols):
        ax = axes[i // cols][i % cols]
        ax.set_axis_off()
        if i >= n:
            continue
        if i == 0:
            _draw_scene(ax, state, problem.target, None, None)
            ax.set_title("initial state", fontsize=9)
        else:
            pick, place = moves[i - 1]
            dest = Pose(*place.object_pose)
            _draw_scene(ax, state, problem.target, pick.object, dest)
            ax.set_title(f"{i}: {pick.object} ({pick.robot}, {pick.grasp_type})", fontsize=9)
            state = move_object(state, pick.object, dest, place.support)
        for bp in problem.base_poses:
            ax.scatter([bp[0]], [bp[1]], marker=">" if abs(bp[3]) < 1 else "<", s=80, color="k")
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
    fig.suptitle(title or f"{problem.family} seed {problem.seed}", fontsize=10)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
