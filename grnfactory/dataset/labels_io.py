"""Label shards: the explicit Arrow schema of :class:`~grnfactory.labels.ObjectAnnotation` rows.

Schema ``grnfactory.labels`` version 1 (documented in ``schemas/labels.schema.json``). Besides the
primary data (outcome counts, no-IK counts, obstructors, trajectory) each row carries the derived
booleans ``action_feasible``, ``action_undecided``, ``<G>_feasible``, ``<G>_ik_feasible`` and
``<G>_undecided`` so that pandas/duckdb users need no grnfactory code; readers recompute them from
the counts and reject a shard where they disagree.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from grnfactory.dataset.shards import read_shard, with_version, write_shard
from grnfactory.errors import DatasetError
from grnfactory.labels import (
    GRASP_TYPES,
    AnnotationStatus,
    GraspTypeLabels,
    ObjectAnnotation,
)

LABELS_SCHEMA_NAME = "grnfactory.labels"
LABELS_SCHEMA_VERSION = 1

_OBSTRUCTOR = pa.struct([("id", pa.string()), ("count", pa.int32())])


def _fields() -> list[pa.Field]:
    fields = [
        pa.field("scene_id", pa.string(), nullable=False),
        pa.field("object_id", pa.string(), nullable=False),
        pa.field("split", pa.string(), nullable=False),
        pa.field("robot", pa.string(), nullable=False),
        pa.field("status", pa.string(), nullable=False),
        pa.field("error", pa.string()),
        pa.field("action_feasible", pa.bool_(), nullable=False),
        pa.field("action_undecided", pa.bool_(), nullable=False),
        pa.field("failing_stage", pa.string(), nullable=False),
        pa.field("planning_time_s", pa.float64(), nullable=False),
        pa.field("planner", pa.string(), nullable=False),
        pa.field("planner_budget_s", pa.float64(), nullable=False),
        pa.field("trajectory", pa.list_(pa.list_(pa.float64()))),
        pa.field("trajectory_grasp_type", pa.string()),
        pa.field("trajectory_grasp_index", pa.int32()),
        pa.field("stage_times_s", pa.map_(pa.string(), pa.float64()), nullable=False),
    ]
    for g in GRASP_TYPES:
        fields += [
            pa.field(f"{g}_grasps_tried", pa.int32(), nullable=False),
            pa.field(f"{g}_no_ik_count", pa.int32(), nullable=False),
            pa.field(f"{g}_outcomes", pa.map_(pa.string(), pa.int32()), nullable=False),
            pa.field(f"{g}_obstructors", pa.list_(_OBSTRUCTOR), nullable=False),
            pa.field(f"{g}_feasible", pa.bool_(), nullable=False),
            pa.field(f"{g}_ik_feasible", pa.bool_(), nullable=False),
            pa.field(f"{g}_undecided", pa.bool_(), nullable=False),
        ]
    return fields


LABELS_SCHEMA: pa.Schema = with_version(pa.schema(_fields()), LABELS_SCHEMA_NAME, LABELS_SCHEMA_VERSION)


def _row(a: ObjectAnnotation) -> dict[str, Any]:
    ok = a.status is AnnotationStatus.OK
    row: dict[str, Any] = {
        "scene_id": a.scene_id,
        "object_id": a.object_id,
        "split": a.split,
        "robot": a.robot,
        "status": a.status.value,
        "error": a.error,
        "action_feasible": bool(ok and a.action_feasible),
        "action_undecided": bool(ok and a.action_undecided),
        "failing_stage": a.failing_stage,
        "planning_time_s": float(a.planning_time_s),
        "planner": a.planner,
        "planner_budget_s": float(a.planner_budget_s),
        "trajectory": None if a.trajectory is None else np.asarray(a.trajectory, dtype=np.float64).tolist(),
        "trajectory_grasp_type": a.trajectory_grasp_type,
        "trajectory_grasp_index": a.trajectory_grasp_index,
        "stage_times_s": [(k, float(v)) for k, v in a.stage_times_s.items()],
    }
    for i, g in enumerate(GRASP_TYPES):
        t = a.types[i] if ok else None
        row[f"{g}_grasps_tried"] = t.grasps_tried if t else 0
        row[f"{g}_no_ik_count"] = t.no_ik_count if t else 0
        row[f"{g}_outcomes"] = [(k, int(v)) for k, v in t.outcomes.items() if v] if t else []
        row[f"{g}_obstructors"] = [{"id": oid, "count": int(n)} for oid, n in t.obstructors] if t else []
        row[f"{g}_feasible"] = bool(t and t.feasible)
        row[f"{g}_ik_feasible"] = bool(t and t.ik_feasible)
        row[f"{g}_undecided"] = bool(t and t.undecided)
    return row


def annotations_to_table(annotations: Iterable[ObjectAnnotation]) -> pa.Table:
    rows = [_row(a) for a in annotations]
    return pa.Table.from_pylist(rows, schema=LABELS_SCHEMA)


def table_to_annotations(table: pa.Table, source: str = "<table>") -> list[ObjectAnnotation]:
    """Rows back into records; DatasetError (naming ``source``) if a column is missing or inconsistent."""
    missing = [f.name for f in LABELS_SCHEMA if f.name not in table.column_names]
    if missing:
        raise DatasetError(f"{source}: missing label columns {missing[:5]}{'…' if len(missing) > 5 else ''}")
    out = []
    for r in table.to_pylist():
        status = AnnotationStatus(r["status"])
        types: tuple[GraspTypeLabels, ...] = ()
        if status is AnnotationStatus.OK:
            types = tuple(
                GraspTypeLabels(
                    grasp_type=g,
                    grasps_tried=int(r[f"{g}_grasps_tried"]),
                    outcomes={k: int(v) for k, v in r[f"{g}_outcomes"]},
                    no_ik_count=int(r[f"{g}_no_ik_count"]),
                    obstructors=tuple((o["id"], int(o["count"])) for o in r[f"{g}_obstructors"]),
                )
                for g in GRASP_TYPES
            )
        traj = r["trajectory"]
        a = ObjectAnnotation(
            scene_id=r["scene_id"],
            object_id=r["object_id"],
            split=r["split"],
            robot=r["robot"],
            status=status,
            error=r["error"],
            types=types,
            failing_stage=r["failing_stage"],
            planning_time_s=float(r["planning_time_s"]),
            planner=r["planner"],
            planner_budget_s=float(r["planner_budget_s"]),
            trajectory=None if traj is None else np.asarray(traj, dtype=np.float64),
            trajectory_grasp_type=r["trajectory_grasp_type"],
            trajectory_grasp_index=r["trajectory_grasp_index"],
            stage_times_s=dict(r["stage_times_s"]),
        )
        a.validate()
        if status is AnnotationStatus.OK:
            derived = _row(a)
            for key in ["action_feasible", "action_undecided"] + [
                f"{g}_{s}" for g in GRASP_TYPES for s in ("feasible", "ik_feasible", "undecided")
            ]:
                if bool(r[key]) != derived[key]:
                    raise DatasetError(f"{source}: {a.scene_id}/{a.object_id}: column {key} disagrees with the counts")
        out.append(a)
    return out


def write_label_shard(path: Path, annotations: Iterable[ObjectAnnotation]) -> dict[str, Any]:
    """Write one label shard atomically; returns the manifest entry (file, rows, sha256, bytes)."""
    return write_shard(path, annotations_to_table(annotations))


def read_label_shard(path: Path) -> list[ObjectAnnotation]:
    table = read_shard(path, LABELS_SCHEMA_NAME, LABELS_SCHEMA_VERSION)
    return table_to_annotations(table, source=str(path))


def label_shard_paths(root: Path, robot: str, split: str | None = None) -> list[Path]:
    """Finished label shards of ``robot`` (and ``split``), in split then shard order."""
    from grnfactory.dataset import layout

    d = layout.labels_dir(Path(root), robot)
    splits = layout.SPLITS if split is None else (split,)
    paths: list[Path] = []
    for s in splits:
        paths += sorted(d.glob(f"labels-{s}-*.parquet"))
    return paths


def iter_annotations(root: Path, robot: str, split: str | None = None):
    """Every annotation record of ``robot`` in a dataset directory (one shard in memory at a time)."""
    paths = label_shard_paths(root, robot, split)
    if not paths:
        raise DatasetError(
            f"{root}: no label shards for robot {robot!r}{'' if split is None else f' and split {split!r}'}"
        )
    for p in paths:
        yield from read_label_shard(p)
