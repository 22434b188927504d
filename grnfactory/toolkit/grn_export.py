"""Write a grnfactory dataset in the published GRN layout (formats.md §1).

::

    OUT/{train,val,test}_set/scenes/scene_<i>.json      Scene.to_grn_json (abs_pose present)
    OUT/{train,val,test}_set/data/data_annotated.json   26 columns, column-oriented, no nulls

Which scenes are exported: the published code needs a complete row for every movable object of a
scene (a missing one crashes ``GRNDataset.process``), so a scene is exported only when each of its
movable objects has an ``ok`` annotation; otherwise the whole scene is dropped and counted:

- error rows (the annotator failed on an object): the scene is dropped (``dropped_error``);
- undecided labels (planner timeouts, undecided approach or lift; any undecided grasp type counts): with
  ``undecided="drop"`` (default) the scene is dropped (``dropped_undecided``); with
  ``"infeasible"`` they are exported as infeasible (F = 0, failing_stage ``motion_planning``);
- objects without any label row (a partial ``annotate --limit`` run): dropped (``dropped_unlabelled``).

Frames: for a robot whose ``scene_to_planning_frame`` is not the identity (PR2 arms), every pose is
re-expressed in that frame (a rotation about z plus a translation) before writing; the root frame
stays ``world`` because the published GRNDataset handles no other root.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from grnfactory.dataset import layout
from grnfactory.dataset.reader import Dataset
from grnfactory.errors import DatasetError
from grnfactory.labels import ObjectAnnotation
from grnfactory.scene import Pose, Scene, SceneObject
from grnfactory.toolkit.grn_format import GRN_COLUMNS, annotation_row
from grnfactory.toolkit.io import progress as progress_bar
from grnfactory.toolkit.io import resolve_robot, staged_output

UNDECIDED_POLICIES = ("drop", "infeasible")


def set_dir(out: Path, split: str) -> Path:
    return Path(out) / f"{split}_set"


# --- frames ------------------------------------------------------------------------------------
def planning_frame_transform(robot: str) -> np.ndarray:
    """The 4x4 ``scene_to_planning_frame`` of ``robot`` (identity for panda).

    Hook: it comes from ``grnfactory.robots.get_robot(robot)`` when that package is present. Without
    it only ``panda`` (whose planning frame is the scene frame by definition) can be exported, and
    any other robot is refused rather than silently written in the wrong frame.
    """
    import importlib.util

    if importlib.util.find_spec("grnfactory.robots") is None:
        if robot == "panda":
            return np.eye(4)
        raise DatasetError(
            f"cannot export for robot {robot!r}: its planning frame needs grnfactory.robots, "
            "which is not installed in this checkout"
        )
    from grnfactory.robots import get_robot

    return np.asarray(get_robot(robot).scene_to_planning_frame, dtype=np.float64)


def _planar(T: np.ndarray) -> tuple[float, float, float, float]:
    """(tx, ty, tz, yaw) of a transform that must be a rotation about z plus a translation."""
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4):
        raise DatasetError(f"planning-frame transform must be 4x4, got {T.shape}")
    yaw = math.atan2(T[1, 0], T[0, 0])
    c, s = math.cos(yaw), math.sin(yaw)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    if not np.allclose(T[:3, :3], R, atol=1e-9) or not np.allclose(T[3], [0, 0, 0, 1]):
        raise DatasetError("planning-frame transform is not a rotation about z plus a translation")
    return float(T[0, 3]), float(T[1, 3]), float(T[2, 3]), yaw


def transform_scene(scene: Scene, T: np.ndarray) -> Scene:
    """``scene`` with every pose re-expressed by the planar transform T (new = T · old).

    Only the base's relative pose (its parent is the root) and every absolute pose change; the other
    relative poses are frame-independent. The identity returns ``scene`` itself, so panda exports
    are bit-exact.
    """
    if np.array_equal(np.asarray(T), np.eye(4)):
        return scene
    tx, ty, tz, yaw = _planar(T)
    frame = Pose(tx, ty, tz, yaw)
    objs = []
    for o in scene.objects:
        abs_new = frame.compose(o.abs_pose)
        pose_new = abs_new if o.frame_id == "world" else o.pose
        objs.append(
            SceneObject(
                o.id, o.kind, o.dimensions, pose_new, abs_new, o.frame_id, o.fixed, o.support, o.structure, o.placement
            )
        )
    return Scene(scene.scene_id, scene.recipe, scene.robot, scene.split, scene.index, scene.seed, tuple(objs))


# --- export ------------------------------------------------------------------------------------
@dataclass
class ExportReport:
    """Counts per split of what was written and what was dropped (and why)."""

    robot: str
    splits: dict[str, dict[str, int]] = field(default_factory=dict)

    def total(self, key: str) -> int:
        return sum(c.get(key, 0) for c in self.splits.values())

    def summary(self) -> str:
        parts = [f"{s}: {c['scenes']} scenes, {c['rows']} rows" for s, c in self.splits.items()]
        dropped = {k: self.total(k) for k in ("dropped_error", "dropped_undecided", "dropped_unlabelled")}
        why = ", ".join(f"{n} {k.removeprefix('dropped_')}" for k, n in dropped.items() if n)
        return "; ".join(parts) + (f". Dropped scenes: {why}" if why else ". Dropped scenes: none")


def _has_undecided(a: ObjectAnnotation) -> bool:
    return a.action_undecided or any(t.undecided for t in a.types)


def rows_to_column_json(rows: list[dict[str, Any]]) -> bytes:
    """The column-oriented JSON pandas writes by default: ``{"col": {"<row>": value}}``."""
    cols = {c: {str(i): r[c] for i, r in enumerate(rows)} for c in GRN_COLUMNS}
    return (json.dumps(cols, separators=(",", ":"), allow_nan=False) + "\n").encode()


def export_grn(
    root: Path,
    out: Path,
    robot: str | None = None,
    undecided: str = "drop",
    transform: np.ndarray | None = None,
    show_progress: bool = False,
) -> ExportReport:
    """Export dataset ``root`` (labels of ``robot``) into the published layout under ``out``.

    ``transform`` overrides the robot's planning-frame transform (tests). Refuses to write into a
    non-empty ``out``. Returns the per-split counts.
    """
    if undecided not in UNDECIDED_POLICIES:
        raise DatasetError(f"--undecided must be one of {', '.join(UNDECIDED_POLICIES)}, not {undecided!r}")
    root = Path(root)
    robot = resolve_robot(root, robot)
    T = planning_frame_transform(robot) if transform is None else np.asarray(transform, dtype=np.float64)
    with staged_output(Path(out)) as tmp:
        return _export_into(root, tmp, robot, undecided, T, show_progress)


def _export_into(root: Path, out: Path, robot: str, undecided: str, T: np.ndarray, show_progress: bool) -> ExportReport:
    report = ExportReport(robot)
    ds = Dataset(root)
    for split in layout.SPLITS:
        if not ds.scene_entries(split):
            continue
        # labels of one split in memory, without trajectories (the export never needs them)
        labels: dict[tuple[str, str], ObjectAnnotation] = {}
        for _, shard_rows in ds.iter_label_shards(robot, split):
            for a in shard_rows:
                labels[(a.scene_id, a.object_id)] = replace(a, trajectory=None)
        counts = {"scenes": 0, "rows": 0, "dropped_error": 0, "dropped_undecided": 0, "dropped_unlabelled": 0}
        rows: list[dict[str, Any]] = []
        sdir = layout.inside(out, f"{split}_set", "scenes")
        sdir.mkdir(parents=True, exist_ok=True)
        seen: set[str] = set()
        for _, scenes in progress_bar(
            ds.iter_scene_shards(split),
            f"export {split}",
            "shard",
            show_progress,
            total=len(ds.scene_entries(split)),
        ):
            for scene in scenes:
                if scene.scene_id in seen:
                    raise DatasetError(f"{root}: scene id {scene.scene_id} appears twice in split {split!r}")
                seen.add(scene.scene_id)
                found = [labels.get((scene.scene_id, o.id)) for o in scene.movable]
                if not found:
                    continue
                anns = [a for a in found if a is not None]
                if len(anns) < len(found):
                    counts["dropped_unlabelled"] += 1
                    continue
                if any(a.status.value != "ok" for a in anns):
                    counts["dropped_error"] += 1
                    continue
                if undecided == "drop" and any(_has_undecided(a) for a in anns):
                    counts["dropped_undecided"] += 1
                    continue
                ts = transform_scene(scene, T)
                # plain writes: the whole output is staged and renamed into place when complete; the
                # reader proved scene_id a safe name, and inside() proves the file stays under --out
                target = layout.inside(sdir, f"{layout.check_component(scene.scene_id, 'scene id')}.json")
                target.write_text(json.dumps(ts.to_grn_json(), separators=(",", ":"), allow_nan=False) + "\n")
                for o, ann in zip(ts.movable, anns):
                    rows.append(annotation_row(ann, o, o.abs_pose.as_tuple()))
                counts["scenes"] += 1
        data = layout.inside(out, f"{split}_set", "data")
        data.mkdir(parents=True, exist_ok=True)
        (data / "data_annotated.json").write_bytes(rows_to_column_json(rows))
        counts["rows"] = len(rows)
        report.splits[split] = counts
    if not report.splits:
        raise DatasetError(f"{root}: no scene shards to export")
    return report
