"""Planner verdicts: an explicit status with the budget it was reached under.

A planner never answers with ``None`` or a bare bool. ``TIMEOUT`` (budget or iteration cap spent)
is *undecided*; only ``INFEASIBLE`` is a proof, and the sampling planners here never claim it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

import numpy as np

#: Joint-limit tolerance shared by every stage (rad or m): a configuration at most this far outside
#: [lower, upper] counts as within limits and is clipped onto them (IK, Cartesian following and
#: the planner all use it, so a rounding error can never turn into an INVALID_START/GOAL "proof").
JOINT_LIMIT_TOL = 1e-9


class PlanStatus(str, Enum):
    FEASIBLE = "feasible"  # a path was found and passed the dense re-check
    TIMEOUT = "timeout"  # time budget or iteration cap ran out: undecided, never a proof
    INVALID_START = "invalid_start"  # start out of bounds or in collision
    INVALID_GOAL = "invalid_goal"  # goal out of bounds or in collision
    INFEASIBLE = "infeasible"  # proven (exhausted finite search); sampling planners never return it
    ERROR = "error"  # the backend failed (e.g. a found path failed the dense re-check)


@dataclass(frozen=True)
class PlanResult:
    """The verdict of one planning query.

    Attributes:
        status: see PlanStatus.
        path: [T, dof] waypoints from start to goal (straight segments between them), only when
            FEASIBLE; every segment was re-checked densely at ``dense_resolution``.
        time_s: wall time spent (s); budget_s: the time budget it ran under (s).
        n_checks: configurations passed to the validity checker (planning + re-check).
        planner: backend name ("bitrrt", "rrtconnect-ompl").
        iterations: planner iterations used; message: a human note (e.g. why ERROR).
        dense_resolution: max per-joint step (rad or m) of the final re-check.
    """

    status: PlanStatus
    path: np.ndarray | None
    time_s: float
    budget_s: float
    n_checks: int
    planner: str
    iterations: int = 0
    message: str = ""
    dense_resolution: float = 0.0
    extra: dict[str, float] = field(default_factory=dict)

    @property
    def feasible(self) -> bool:
        return self.status is PlanStatus.FEASIBLE

    @property
    def undecided(self) -> bool:
        return self.status is PlanStatus.TIMEOUT
