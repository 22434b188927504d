"""The published GRN annotation format: grnfactory labels onto its 26 columns, and its derivation.

Mapping (../shared/design/labels.md, "Export to the published GRN format"), per grasp type G:

- ``<G>_IC`` = ``[["no_ik", no_ik_count], [obstructor, count]…, ["robot", self_collision_count]]``,
  zero counts omitted. ``no_ik_count`` counts every candidate without an IK solution (IK is computed
  for all), so the published rule "IK = 0 iff the no_ik count equals Nb_G" gives ``ik_feasible``.
  Obstructors keep grnfactory's order (count descending, then id).
- ``Nb_<G>_grasps`` = ``grasps_tried``; ``<G>_F`` = ``feasible``; ``feasibility`` = ``action_feasible``.
- ``failing_stage``: grnfactory's own stage names, which already are the published ones for the
  stages the published code tests (``motion_planning``, ``approach``, ``lift``); ``none`` for a
  feasible action (the column must never be null), ``ik`` / ``collision`` otherwise. An undecided
  action exported as infeasible gets ``motion_planning`` (its furthest decided stage is planning).
- ``generation_type`` = the object's placement mode; ``frame_id`` = its support's id.

:func:`derive_type` re-implements the published per-type derivation (formats.md §2.1) so that
statistics report the causes exactly as the paper's figures count them.
"""

from __future__ import annotations

from typing import Any

from grnfactory.labels import GRASP_TYPES, GraspTypeLabels, ObjectAnnotation
from grnfactory.scene import SceneObject

#: The 26 columns the published code keeps (formats.md §1.2), in this order.
GRN_COLUMNS: tuple[str, ...] = (
    (
        "scene_id",
        "object_id",
        "generation_type",
        "frame_id",
        "abs_x",
        "abs_y",
        "abs_z",
        "abs_yaw",
        "feasibility",
        "failing_stage",
    )
    + tuple(f"{g}_F" for g in GRASP_TYPES)
    + tuple(f"{g}_IC" for g in GRASP_TYPES)
    + tuple(f"Nb_{g}_grasps" for g in GRASP_TYPES)
    + ("planning_time",)
)
assert len(GRN_COLUMNS) == 26

#: failing_stage values the published derivation reads as "Motion Planning" (utils.py:144).
MP_STAGES: frozenset[str] = frozenset({"motion_planning", "approach", "lift"})
#: Causes the published code reads as robot self-collision (utils.py:132): "robot" or containing "link".
SELF_CAUSE = "robot"
NO_IK_CAUSE = "no_ik"
#: generation_type written for an object without a placement mode.
UNKNOWN_PLACEMENT = "unknown"

#: Cause categories of :func:`derive_type`; ``"0"`` stands for the published integer 0 (a feasible
#: type with partial failures).
CAUSES: tuple[str, ...] = ("None", "IK", "Collision", "Motion Planning", "0")


def type_ic(t: GraspTypeLabels) -> list[list[Any]]:
    """``<G>_IC`` of one type: [[cause, count], …] in the order no_ik, obstructors, robot."""
    ic: list[list[Any]] = []
    if t.no_ik_count:
        ic.append([NO_IK_CAUSE, int(t.no_ik_count)])
    ic += [[oid, int(n)] for oid, n in t.obstructors if n]
    if t.self_collision_count:
        ic.append([SELF_CAUSE, int(t.self_collision_count)])
    return ic


def export_failing_stage(a: ObjectAnnotation) -> str:
    """The non-null published ``failing_stage`` of an ok annotation (undecided -> motion_planning)."""
    if a.failing_stage == "undecided":
        return "motion_planning"
    return a.failing_stage


def annotation_row(
    a: ObjectAnnotation, obj: SceneObject, abs_pose: tuple[float, float, float, float]
) -> dict[str, Any]:
    """The 26-column row of one ok annotation; ``abs_pose`` = (x, y, z, yaw) in the export frame.

    An undecided type is written F = 0 (F counts only feasible candidates): callers decide whether
    undecided labels are exported at all (``export --undecided``).
    """
    row: dict[str, Any] = {
        "scene_id": a.scene_id,
        "object_id": a.object_id,
        "generation_type": obj.placement.value if obj.placement is not None else UNKNOWN_PLACEMENT,
        "frame_id": obj.frame_id,
        "abs_x": float(abs_pose[0]),
        "abs_y": float(abs_pose[1]),
        "abs_z": float(abs_pose[2]),
        "abs_yaw": float(abs_pose[3]),
        "feasibility": int(a.action_feasible),
        "failing_stage": export_failing_stage(a),
    }
    for t in a.types:
        row[f"{t.grasp_type}_F"] = int(t.feasible)
    for t in a.types:
        row[f"{t.grasp_type}_IC"] = type_ic(t)
    for t in a.types:
        row[f"Nb_{t.grasp_type}_grasps"] = int(t.grasps_tried)
    row["planning_time"] = float(a.planning_time_s)
    return {c: row[c] for c in GRN_COLUMNS}


def derive_type(
    ic: list[list[Any]], n_grasps: int, feasible: int, failing_stage: str
) -> tuple[int, list[str], list[float], str]:
    """The published per-type derivation (formats.md §2.1): (IK, obstructors, GO ratios, cause).

    ``cause`` is one of :data:`CAUSES` (``"0"`` for the published integer 0 of a feasible type that
    has some failures).
    """
    if not ic:
        return 1, [], [], "None"
    ik, cause = 1, "0"
    obstructors: list[str] = []
    ratios: list[float] = []
    for name, count in ic:
        if name == NO_IK_CAUSE:
            if count == n_grasps:
                ik, cause = 0, "IK"
                break
            continue
        if name == SELF_CAUSE or "link" in name:
            continue
        ratio = count / n_grasps
        obstructors.append(name)
        ratios.append(ratio)
        if ratio == 1 and cause != "IK":
            cause = "Collision"
    if feasible == 0 and cause not in ("IK", "Collision"):
        cause = "Motion Planning" if failing_stage in MP_STAGES else "Collision"
    return ik, obstructors, ratios, cause
