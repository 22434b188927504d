"""Annotation parameters: distances, resolutions and budgets of the pick pipeline.

They are robot parameters (defaults per robot in :func:`default_params`) and are recorded verbatim
in the labels manifest, so a label set says exactly how it was made.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from typing import Any

from grnfactory.errors import PlanningError
from grnfactory.planning import BACKENDS


@dataclass(frozen=True)
class AnnotateParams:
    """Pick-pipeline settings (metres, radians, seconds).

    planner: "bitrrt" (default) or "rrtconnect-ompl".
    plan_budget_s: budget of one home -> pre-grasp query in CPU seconds of the worker thread (a
        backstop that the load of other processes does not move; see plan_max_iterations).
    plan_max_iterations: BiTRRT iteration cap per query. Labels are reproducible whatever the load
        as long as this cap, not the wall clock, ends unsuccessful searches.
    plan_resolution: max per-joint step of edge checks while planning (rad).
    plan_range: BiTRRT extension step (Euclidean in joint space, rad); measured best of 0.3-2.6 on
        panda-3d-4 pick queries (bench/annotate.py).
    dense_resolution: max per-joint step of every re-check of a path that is kept (rad).
    cartesian_step: TCP step of straight-line approach / lift following (m).
    line_corrections: damped-least-squares iterations per Cartesian step (+2 at the end).
    gripper_approach_step: TCP spacing of the stage-1 gripper poses along the approach (m).
    lift_height: straight-up lift distance with the object attached (m).
    lift_support_allowance: the attached object may touch its own support while it has risen less
        than this (m): at the start it rests on it.
    max_ik: IK solutions per candidate (<= 8).
    max_plans_per_candidate: home -> pre-grasp queries tried per grasp candidate (one per IK
        solution, nearest to home first).
    plan_escalation: when no candidate of a grasp type was feasible at the base budget, the
        candidates every query of which timed out are asked once more, in order until one is
        feasible, with ``plan_budget_s`` and ``plan_max_iterations`` times this factor (1: never).
    max_timeouts_per_type: after this many candidates of a type ended in planner_timeout, its
        remaining candidates are not planned (``not_planned``: undecided, never infeasible).
    line_pos_tol, line_rot_tol: max TCP deviation from the straight line while following it (m, rad).
    """

    planner: str = "bitrrt"
    plan_budget_s: float = 5.0
    plan_max_iterations: int = 1500
    plan_resolution: float = 0.05
    plan_range: float = 1.0
    dense_resolution: float = 0.01
    cartesian_step: float = 0.02
    line_corrections: int = 1
    gripper_approach_step: float = 0.02
    lift_height: float = 0.10
    lift_support_allowance: float = 0.01
    max_ik: int = 8
    max_plans_per_candidate: int = 2
    plan_escalation: float = 10.0
    max_timeouts_per_type: int = 2
    line_pos_tol: float = 0.003
    line_rot_tol: float = 0.02

    def __post_init__(self) -> None:
        if self.planner not in BACKENDS:
            raise PlanningError(f"unknown planner backend {self.planner!r}; known: {', '.join(BACKENDS)}")
        if not 1 <= self.max_ik <= 8:
            raise PlanningError("max_ik must be in 1..8")
        if not self.plan_escalation >= 1.0:
            raise PlanningError("plan_escalation must be >= 1 (1: no escalation)")
        if self.dense_resolution > 0.01 + 1e-12:
            raise PlanningError("dense_resolution must be <= 0.01 rad")
        for name in ("plan_budget_s", "plan_resolution", "dense_resolution", "cartesian_step", "lift_height"):
            if getattr(self, name) <= 0:
                raise PlanningError(f"{name} must be positive")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def with_planner(self, planner: str | None) -> AnnotateParams:
        return self if planner is None else replace(self, planner=planner)


def default_params(robot_name: str) -> AnnotateParams:
    """Per-robot defaults. The PR2 arm has 8 planning joints (torso first) and a longer reach."""
    if robot_name.startswith("pr2"):
        return AnnotateParams(lift_height=0.10, plan_max_iterations=1500)
    return AnnotateParams()
