"""Label shards: the explicit Arrow schema of :class:`~grnfactory.labels.ObjectAnnotation` rows.

Schema ``grnfactory.labels`` version 2 (documented in ``schemas/labels.schema.json``). Besides the
primary data (outcome counts, no-IK counts, obstructors, trajectory) each row carries the derived
booleans ``action_feasible``, ``action_undecided``, ``<G>_feasible``, ``<G>_ik_feasible`` and
``<G>_undecided`` so that pandas/duckdb users need no grnfactory code; readers recompute them from
the counts and reject a shard where they disagree.

Version 2 (from version 1): per-outcome counts and stage times are ``list<struct<key, value>>``
instead of Arrow maps (HuggingFace ``datasets`` has no map dtype); outcome keys are the values of
:class:`~grnfactory.labels.Outcome`, so a new outcome needs no schema change; fields carry units in
their Arrow metadata, the trajectory its joint names; each shard's metadata names the scene shards
(and their sha256) it was made from. Version-1 shards are refused (re-annotate).
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from grnfactory.dataset.shards import read_shard, with_version, write_shard
from grnfactory.errors import DatasetError, GrnFactoryError
from grnfactory.labels import (
    GRASP_TYPES,
    AnnotationStatus,
    GraspTypeLabels,
    ObjectAnnotation,
)

LABELS_SCHEMA_NAME = "grnfactory.labels"
LABELS_SCHEMA_VERSION = 2
#: Arrow schema metadata key of a label shard: JSON list of {"file", "sha256"} of its scene shards
SCENE_SOURCES_KEY = b"grnfactory.scene_shards"

_OBSTRUCTOR = pa.struct([("id", pa.string()), ("count", pa.int32())])
_COUNTS = pa.list_(pa.struct([pa.field("key", pa.string(), nullable=False), pa.field("value", pa.int32())]))
_SECONDS = pa.list_(pa.struct([pa.field("key", pa.string(), nullable=False), pa.field("value", pa.float64())]))


def _meta(**kv: str) -> dict[bytes, bytes]:
    return {k.encode(): v.encode() for k, v in kv.items()}


def outdated_labels_hint(robot: str | None = None) -> str:
    """What to do about a label set of an older schema (appended to the one-line error)."""
    r = robot or "R"
    return f"re-annotate with `grnfactory annotate DIR --robot {r} --fresh`, or annotate a copy of the scenes"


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
        pa.field("planning_time_s", pa.float64(), nullable=False, metadata=_meta(unit="s")),
        pa.field("planner", pa.string(), nullable=False),
        pa.field("planner_budget_s", pa.float64(), nullable=False, metadata=_meta(unit="s")),
        pa.field(
            "trajectory",
            pa.list_(pa.list_(pa.float64())),
            metadata=_meta(
                unit="rad (prismatic joints: m)",
                shape="[T, dof] waypoints, joint order = joint_names; replay by linear interpolation",
            ),
        ),
        pa.field("trajectory_grasp_type", pa.string()),
        pa.field("trajectory_grasp_index", pa.int32()),
        pa.field("stage_times_s", _SECONDS, nullable=False, metadata=_meta(unit="s", key="stage name")),
    ]
    for g in GRASP_TYPES:
        fields += [
            pa.field(f"{g}_grasps_tried", pa.int32(), nullable=False),
            pa.field(f"{g}_no_ik_count", pa.int32(), nullable=False),
            pa.field(f"{g}_outcomes", _COUNTS, nullable=False, metadata=_meta(key="grnfactory.labels.Outcome value")),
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
        "stage_times_s": [{"key": k, "value": float(v)} for k, v in a.stage_times_s.items()],
    }
    for i, g in enumerate(GRASP_TYPES):
        t = a.types[i] if ok else None
        row[f"{g}_grasps_tried"] = t.grasps_tried if t else 0
        row[f"{g}_no_ik_count"] = t.no_ik_count if t else 0
        row[f"{g}_outcomes"] = [{"key": k, "value": int(v)} for k, v in t.outcomes.items() if v] if t else []
        row[f"{g}_obstructors"] = [{"id": oid, "count": int(n)} for oid, n in t.obstructors] if t else []
        row[f"{g}_feasible"] = bool(t and t.feasible)
        row[f"{g}_ik_feasible"] = bool(t and t.ik_feasible)
        row[f"{g}_undecided"] = bool(t and t.undecided)
    return row


def _joint_names(robot: str) -> list[str] | None:
    """The planning joints of ``robot`` (the trajectory's column order), None if it is not a known robot."""
    try:
        from grnfactory.robots import get_robot, robot_names

        return list(get_robot(robot).joint_names) if robot in robot_names() else None
    except (ImportError, GrnFactoryError):
        return None


def annotations_to_table(
    annotations: Iterable[ObjectAnnotation], scene_sources: list[dict[str, str]] | None = None
) -> pa.Table:
    """Rows of ``annotations``; ``scene_sources`` ({"file", "sha256"} of the scene shards they were made
    from) go into the schema metadata, and the trajectory field gets its robot's joint names."""
    rows = [_row(a) for a in annotations]
    schema = LABELS_SCHEMA
    robots = {r["robot"] for r in rows}
    joints = _joint_names(next(iter(robots))) if len(robots) == 1 else None
    if joints is not None:
        i = schema.get_field_index("trajectory")
        f = schema.field(i)
        schema = schema.set(i, f.with_metadata({**(f.metadata or {}), b"joint_names": json.dumps(joints).encode()}))
    if scene_sources is not None:
        schema = schema.with_metadata(
            {**(schema.metadata or {}), SCENE_SOURCES_KEY: json.dumps(scene_sources).encode()}
        )
    return pa.Table.from_pylist(rows, schema=schema)


def scene_sources_of(table_or_schema: pa.Table | pa.Schema) -> list[dict[str, str]] | None:
    """The scene shards a label shard records it was made from (None if it records none)."""
    schema = table_or_schema.schema if isinstance(table_or_schema, pa.Table) else table_or_schema
    raw = (schema.metadata or {}).get(SCENE_SOURCES_KEY)
    if raw is None:
        return None
    try:
        data = json.loads(raw)
    except ValueError:
        return None
    return data if isinstance(data, list) else None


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
                    outcomes={kv["key"]: int(kv["value"]) for kv in r[f"{g}_outcomes"]},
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
            stage_times_s={kv["key"]: float(kv["value"]) for kv in r["stage_times_s"]},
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


def write_label_shard(
    path: Path, annotations: Iterable[ObjectAnnotation], scene_sources: list[dict[str, str]] | None = None
) -> dict[str, Any]:
    """Write one label shard atomically; returns the manifest entry (file, rows, sha256, bytes).

    ``scene_sources``: {"file", "sha256"} of the scene shard(s) the rows were made from (recorded in
    the shard; readers refuse the labels when those scene shards have changed)."""
    return write_shard(path, annotations_to_table(annotations, scene_sources))


def read_label_table(path: Path) -> pa.Table:
    """The Arrow table of one label shard of the current schema version (DatasetError otherwise)."""
    return read_shard(path, LABELS_SCHEMA_NAME, LABELS_SCHEMA_VERSION, outdated=outdated_labels_hint())


def read_label_shard(path: Path) -> list[ObjectAnnotation]:
    """Records of one label shard, unchecked against its dataset (see :mod:`grnfactory.dataset.reader`)."""
    return table_to_annotations(read_label_table(path), source=str(path))


# --- dataset-level conveniences: all go through the checked reader -------------------------------
def label_shard_paths(root: Path, robot: str, split: str | None = None) -> list[Path]:
    """The label shards of ``robot`` its labels manifest lists (of ``split``, or all), in split then shard order."""
    from grnfactory.dataset import layout
    from grnfactory.dataset.reader import Dataset

    return [layout.labels_dir(Path(root), robot) / e.file for e in Dataset(root).label_entries(robot, split)]


def iter_annotations(root: Path, robot: str, split: str | None = None) -> Iterator[ObjectAnnotation]:
    """Every annotation record of ``robot`` in a dataset directory, checked (one shard in memory at a time)."""
    from grnfactory.dataset.reader import Dataset

    return Dataset(root).iter_annotations(robot, split)
