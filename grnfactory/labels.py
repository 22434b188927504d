"""Pick-feasibility labels: the annotation record of one movable object (../shared/design/labels.md).

Each grasp candidate of a type gets exactly one :class:`Outcome`, the first pipeline stage it fails
or ``feasible``. Per type we keep the outcome counts, the IK label (computed for every candidate),
the obstructing objects with counts, and whether the type is feasible or undecided (only planner
timeouts). This module is pure data: no robot, planner or IO imports.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum
from typing import Any

import numpy as np

from grnfactory.errors import DatasetError

#: Grasp types in the published order (formats.md §1.2); used for every per-type vector.
GRASP_TYPES: tuple[str, ...] = ("Top", "Front", "Rear", "Right", "Left")


class Outcome(str, Enum):
    """The one outcome of a grasp candidate, in pipeline order (labels.md)."""

    EEF_OBSTRUCTED = "eef_obstructed"  # 1. gripper alone at grasp / along approach collides
    NO_IK = "no_ik"  # 2. no in-limit, FK-verified IK solution
    ARM_COLLISION = "arm_collision"  # 3. every IK solution puts the arm in collision with the scene
    SELF_COLLISION = "self_collision"  # 3. ... or in self-collision only
    APPROACH = "approach"  # 4. proven: no straight approach pre-grasp -> grasp (complete straight-path search)
    APPROACH_UNDECIDED = "approach_undecided"  # 4. the straight-path search could not decide: undecided
    MOTION_PLANNING = "motion_planning"  # 5. planner proved no path within its search (exhausted)
    PLANNER_TIMEOUT = "planner_timeout"  # 5. planner budget ran out: undecided, never infeasible
    LIFT = "lift"  # 6. proven: approach possible, but no straight lift continues it (object attached)
    LIFT_UNDECIDED = "lift_undecided"  # 6. the straight-path search could not decide the lift: undecided
    FEASIBLE = "feasible"
    NOT_PLANNED = "not_planned"  # passed 1-3, stage 4 passed or not needed; the type had stopped planning
    # Kept last: candidates whose outcome the source does not record (data imported from the
    # published GRN layout, which keeps only per-type counts). It belongs to no pipeline stage.
    UNKNOWN = "unknown"


#: Pipeline stage reached by each outcome; ``failing_stage`` of an action is the furthest one.
OUTCOME_STAGE: dict[Outcome, tuple[int, str]] = {
    Outcome.EEF_OBSTRUCTED: (1, "collision"),
    Outcome.NO_IK: (2, "ik"),
    Outcome.ARM_COLLISION: (3, "collision"),
    Outcome.SELF_COLLISION: (3, "collision"),
    Outcome.APPROACH: (4, "approach"),
    Outcome.MOTION_PLANNING: (5, "motion_planning"),
    Outcome.PLANNER_TIMEOUT: (5, "motion_planning"),
    Outcome.LIFT: (6, "lift"),
    Outcome.APPROACH_UNDECIDED: (4, "approach"),
    Outcome.LIFT_UNDECIDED: (6, "lift"),
}

#: Outcomes that decide nothing: a type whose candidates failed only with these (and no feasible
#: one) is undecided, never infeasible (labels.md: infeasible means proven).
UNDECIDED_OUTCOMES: tuple[Outcome, ...] = (
    Outcome.PLANNER_TIMEOUT,
    Outcome.APPROACH_UNDECIDED,
    Outcome.LIFT_UNDECIDED,
)

#: ``ObjectAnnotation.planner`` of records read from another layout (``grnfactory import``): no
#: planner ran here, so a feasible record carries no trajectory.
IMPORTED_PLANNER = "imported"

#: Values of ``failing_stage``. ``none`` = the action is feasible; ``undecided`` = only timeouts.
FAILING_STAGES: tuple[str, ...] = (
    "none",
    "ik",
    "collision",
    "approach",
    "motion_planning",
    "lift",
    "undecided",
    "error",
)


@dataclass(frozen=True)
class GraspTypeLabels:
    """Labels of one grasp type of one object.

    Attributes:
        grasp_type: one of GRASP_TYPES.
        grasps_tried: number of candidates |C_g| (>= 1).
        outcomes: count per Outcome value (absent = 0); the counts sum to grasps_tried.
        no_ik_count: candidates without any IK solution, whatever their outcome (IK is computed
            for all candidates); ik_feasible == (no_ik_count < grasps_tried).
        obstructors: (object id, count) pairs, count = candidates of this type whose stage-1 or
            stage-3 failure names that object; sorted by count descending then id.
    """

    grasp_type: str
    grasps_tried: int
    outcomes: dict[str, int]
    no_ik_count: int
    obstructors: tuple[tuple[str, int], ...] = ()

    def count(self, outcome: Outcome) -> int:
        return int(self.outcomes.get(outcome.value, 0))

    @property
    def ik_feasible(self) -> bool:
        return self.no_ik_count < self.grasps_tried

    @property
    def feasible(self) -> bool:
        return self.count(Outcome.FEASIBLE) > 0

    @property
    def undecided(self) -> bool:
        """The type's verdict is open: no candidate is ``feasible`` and at least one candidate's
        planning timed out (``planner_timeout``) or its straight approach / lift could not be decided
        (``approach_undecided``, ``lift_undecided``), so its failures are not a proof. Candidates left
        ``not_planned`` after the timeout cap belong to such a type (see :meth:`validate`)."""
        return not self.feasible and any(self.count(o) > 0 for o in UNDECIDED_OUTCOMES)

    @property
    def self_collision_count(self) -> int:
        return self.count(Outcome.SELF_COLLISION)

    def obstruction_ratio(self, object_id: str) -> float:
        """Grasp-obstruction ratio rho_g(O, O') = count / grasps_tried (0 if not an obstructor)."""
        for oid, n in self.obstructors:
            if oid == object_id:
                return n / self.grasps_tried
        return 0.0

    def validate(self) -> None:
        if self.grasp_type not in GRASP_TYPES:
            raise DatasetError(f"unknown grasp type {self.grasp_type!r}")
        if self.grasps_tried < 1:
            raise DatasetError(f"{self.grasp_type}: grasps_tried must be >= 1")
        unknown = set(self.outcomes) - {o.value for o in Outcome}
        if unknown:
            raise DatasetError(f"{self.grasp_type}: unknown outcomes {sorted(unknown)}")
        if sum(self.outcomes.values()) != self.grasps_tried:
            raise DatasetError(f"{self.grasp_type}: outcome counts do not sum to grasps_tried")
        if not 0 <= self.no_ik_count <= self.grasps_tried:
            raise DatasetError(f"{self.grasp_type}: no_ik_count out of range")
        if self.count(Outcome.NO_IK) > self.no_ik_count:
            raise DatasetError(f"{self.grasp_type}: more no_ik outcomes than candidates without IK")
        with_ik = sum(self.count(o) for o in _PAST_IK)
        if self.no_ik_count > self.grasps_tried - with_ik:
            # a candidate that reached stage 3 or later (feasible included) had an IK solution
            raise DatasetError(
                f"{self.grasp_type}: {with_ik} candidates passed IK but no_ik_count is {self.no_ik_count} "
                f"of {self.grasps_tried}"
            )
        if self.count(Outcome.NOT_PLANNED) and not (self.feasible or self.undecided):
            # not_planned only follows a feasible candidate or the timeout cap of the type
            raise DatasetError(
                f"{self.grasp_type}: not_planned candidates in a type that is neither feasible nor undecided"
            )
        for oid, n in self.obstructors:
            if not 1 <= n <= self.grasps_tried:
                raise DatasetError(f"{self.grasp_type}: obstructor {oid!r} count {n} out of range")


#: Outcomes only a candidate with an IK solution can have (it reached stage 3 or later).
_PAST_IK: tuple[Outcome, ...] = (
    Outcome.ARM_COLLISION,
    Outcome.SELF_COLLISION,
    Outcome.APPROACH,
    Outcome.APPROACH_UNDECIDED,
    Outcome.MOTION_PLANNING,
    Outcome.PLANNER_TIMEOUT,
    Outcome.LIFT,
    Outcome.LIFT_UNDECIDED,
    Outcome.FEASIBLE,
    Outcome.NOT_PLANNED,
)


class AnnotationStatus(str, Enum):
    OK = "ok"
    ERROR = "error"  # annotation raised; message kept, object retried once before this is stored


@dataclass(frozen=True)
class ObjectAnnotation:
    """The annotation record of one movable object for one robot (one Parquet row).

    Attributes:
        scene_id, object_id, split: which object.
        robot: robot registry name the labels are for.
        status: ok, or error (then ``error`` holds the message and the labels are empty).
        types: one GraspTypeLabels per GRASP_TYPES entry, in that order.
        failing_stage: furthest stage reached by any candidate of an infeasible action; ``none``
            when feasible; ``undecided`` when only timeouts stand between it and a verdict.
        planning_time_s: wall time spent on the object (s).
        planner: planner backend name; planner_budget_s: its time budget per query (s).
        trajectory: joint trajectory [T, dof] of one feasible plan (home -> pre-grasp -> grasp ->
            lift), or None; trajectory_grasp_type / trajectory_grasp_index say which candidate.
        stage_times_s: wall time per stage name (s), for benchmarks.
    """

    scene_id: str
    object_id: str
    split: str
    robot: str
    status: AnnotationStatus
    types: tuple[GraspTypeLabels, ...] = ()
    failing_stage: str = "error"
    planning_time_s: float = 0.0
    planner: str = ""
    planner_budget_s: float = 0.0
    trajectory: np.ndarray | None = None
    trajectory_grasp_type: str | None = None
    trajectory_grasp_index: int | None = None
    stage_times_s: dict[str, float] = field(default_factory=dict)
    error: str | None = None

    # --- derived labels -----------------------------------------------------------------------
    def type_labels(self, grasp_type: str) -> GraspTypeLabels:
        return self.types[GRASP_TYPES.index(grasp_type)]

    @property
    def action_feasible(self) -> bool:
        return any(t.feasible for t in self.types)

    @property
    def action_undecided(self) -> bool:
        return not self.action_feasible and any(t.undecided for t in self.types)

    def feasible_vector(self) -> np.ndarray:
        """[F_a, Top, Front, Rear, Right, Left] as 0/1 (the published F_labels order)."""
        return np.array([self.action_feasible] + [t.feasible for t in self.types], dtype=np.int8)

    def ik_vector(self) -> np.ndarray:
        return np.array([t.ik_feasible for t in self.types], dtype=np.int8)

    def validate(self) -> None:
        if self.status is AnnotationStatus.ERROR:
            if not self.error:
                raise DatasetError(f"{self.scene_id}/{self.object_id}: error row without a message")
            return
        if tuple(t.grasp_type for t in self.types) != GRASP_TYPES:
            raise DatasetError(f"{self.scene_id}/{self.object_id}: types must be {GRASP_TYPES}")
        for t in self.types:
            t.validate()
        if self.failing_stage not in FAILING_STAGES:
            raise DatasetError(f"{self.scene_id}/{self.object_id}: unknown failing_stage {self.failing_stage!r}")
        if self.action_feasible != (self.failing_stage == "none"):
            raise DatasetError(f"{self.scene_id}/{self.object_id}: failing_stage inconsistent with feasibility")
        if self.action_undecided != (self.failing_stage == "undecided"):
            raise DatasetError(
                f"{self.scene_id}/{self.object_id}: failing_stage {self.failing_stage!r} inconsistent with "
                f"action_undecided={self.action_undecided}"
            )
        if self.action_feasible and self.trajectory is None and self.planner != IMPORTED_PLANNER:
            raise DatasetError(f"{self.scene_id}/{self.object_id}: feasible without a trajectory")


def failing_stage_of(types: tuple[GraspTypeLabels, ...]) -> str:
    """The action's failing_stage from its per-type outcome counts (labels.md). The rule:

    - ``none`` when some type is feasible;
    - else ``undecided`` when some type is undecided (no feasible candidate and at least one
      UNDECIDED_OUTCOMES candidate): the undecided candidates might have succeeded, so no decided stage,
      however far another candidate got (even ``lift``), is a proof of where the action fails;
    - else the furthest stage that any candidate reached (OUTCOME_STAGE order: collision < ik <
      collision (arm) < approach < motion_planning < lift); ``collision`` when nothing got further.
    ``ObjectAnnotation.validate`` rejects rows whose failing_stage breaks this rule's
    action_undecided <=> failing_stage == "undecided".
    """
    if any(t.feasible for t in types):
        return "none"
    if any(t.undecided for t in types):
        return "undecided"
    best = (0, "collision")
    for t in types:
        for name, n in t.outcomes.items():
            stage = OUTCOME_STAGE.get(Outcome(name)) if n > 0 else None
            if stage is not None and stage[0] > best[0]:
                best = stage
    return best[1]


def annotation_to_dict(a: ObjectAnnotation) -> dict[str, Any]:
    """Plain-Python form (JSON-able except that the trajectory becomes nested lists)."""
    return {
        "scene_id": a.scene_id,
        "object_id": a.object_id,
        "split": a.split,
        "robot": a.robot,
        "status": a.status.value,
        "error": a.error,
        "failing_stage": a.failing_stage,
        "planning_time_s": float(a.planning_time_s),
        "planner": a.planner,
        "planner_budget_s": float(a.planner_budget_s),
        "trajectory": None if a.trajectory is None else np.asarray(a.trajectory, dtype=np.float64).tolist(),
        "trajectory_grasp_type": a.trajectory_grasp_type,
        "trajectory_grasp_index": a.trajectory_grasp_index,
        "stage_times_s": {k: float(v) for k, v in a.stage_times_s.items()},
        "types": [
            {
                "grasp_type": t.grasp_type,
                "grasps_tried": int(t.grasps_tried),
                "outcomes": {k: int(v) for k, v in t.outcomes.items() if v},
                "no_ik_count": int(t.no_ik_count),
                "obstructors": [[oid, int(n)] for oid, n in t.obstructors],
            }
            for t in a.types
        ],
    }


def annotation_from_dict(d: dict[str, Any]) -> ObjectAnnotation:
    try:
        traj = d.get("trajectory")
        return ObjectAnnotation(
            scene_id=str(d["scene_id"]),
            object_id=str(d["object_id"]),
            split=str(d["split"]),
            robot=str(d["robot"]),
            status=AnnotationStatus(d["status"]),
            error=d.get("error"),
            failing_stage=str(d["failing_stage"]),
            planning_time_s=float(d["planning_time_s"]),
            planner=str(d.get("planner") or ""),
            planner_budget_s=float(d.get("planner_budget_s") or 0.0),
            trajectory=None if traj is None else np.asarray(traj, dtype=np.float64),
            trajectory_grasp_type=d.get("trajectory_grasp_type"),
            trajectory_grasp_index=d.get("trajectory_grasp_index"),
            stage_times_s=dict(d.get("stage_times_s") or {}),
            types=tuple(
                GraspTypeLabels(
                    grasp_type=str(t["grasp_type"]),
                    grasps_tried=int(t["grasps_tried"]),
                    outcomes={str(k): int(v) for k, v in dict(t["outcomes"]).items()},
                    no_ik_count=int(t["no_ik_count"]),
                    obstructors=tuple((str(o), int(n)) for o, n in t["obstructors"]),
                )
                for t in d["types"]
            ),
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise DatasetError(
            f"malformed annotation record {d.get('scene_id', '?')}/{d.get('object_id', '?')}: {exc}"
        ) from None
