"""Read the published GRN layout (formats.md §1) back into grnfactory scene and label shards.

What the published format records, and how it is represented here:

- Scenes: ids, order, frames, poses, dimensions, fixed/support flags are kept as they are. The object
  kind is inferred from the id: ``base``; a fixed ``<structure>_<part>`` id is a STRUCTURE part of
  ``<structure>``; another fixed support is a one-part STRUCTURE; any other fixed box an OBSTACLE.
  ``generation_type`` becomes the movable object's placement when it names a grnfactory placement
  mode (else none, exported back as ``unknown``). A scene's recipe is ``--recipe`` (default
  ``imported``) and its seed -1 (unknown).
- Labels: per type, ``Nb_<G>_grasps`` -> ``grasps_tried``; ``no_ik`` -> ``no_ik_count``; other causes
  -> obstructors, in file order; ``robot`` and ``*link*`` causes -> ``self_collision`` outcomes (summed).
  The per-candidate outcomes are not in the source: a type with ``<G>_F`` = 1 records one ``feasible``
  candidate, and every candidate not accounted for is ``unknown`` (Outcome.UNKNOWN). ``failing_stage``
  keeps grnfactory's names; a feasible action gets ``none``; another string becomes ``collision``
  (which is how the published code reads it). Records carry ``planner = "imported"`` and no trajectory.

Every malformed input is reported as one line naming the file and the field.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from grnfactory.dataset import layout
from grnfactory.dataset.labels_io import write_label_shard
from grnfactory.dataset.reader import MAX_COORDINATE_M, MAX_TIME_S
from grnfactory.dataset.scenes_io import write_scene_shard
from grnfactory.errors import DatasetError, SceneError
from grnfactory.labels import (
    FAILING_STAGES,
    GRASP_TYPES,
    IMPORTED_PLANNER,
    AnnotationStatus,
    GraspTypeLabels,
    ObjectAnnotation,
    Outcome,
)
from grnfactory.scene import BASE_ID, SCENE_ID, WORLD_FRAME, ObjectKind, Placement, Pose, Scene, SceneObject
from grnfactory.toolkit.grn_export import planning_frame_transform, set_dir, transform_scene
from grnfactory.toolkit.grn_format import GRN_COLUMNS, NO_IK_CAUSE, SELF_CAUSE
from grnfactory.toolkit.io import progress, staged_output
from grnfactory.toolkit.manifest import write_dataset_manifests

ROOT_FRAMES = (WORLD_FRAME, "odom_combined")  # PR2 data uses odom_combined as its root
_PLACEMENTS = {p.value for p in Placement}
_DECIDED_STAGES = set(FAILING_STAGES) - {"none", "undecided", "error"}


# --- JSON reading with exact error messages ------------------------------------------------------
def _load_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise DatasetError(f"{path}: file is missing") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise DatasetError(f"{path}: not valid JSON ({exc})") from None
    except RecursionError:
        raise DatasetError(f"{path}: not usable JSON (nested too deeply)") from None
    except IsADirectoryError:
        raise DatasetError(f"{path}: is a directory, expected a JSON file") from None
    except OSError as exc:
        raise DatasetError(f"{path}: cannot read ({exc.strerror or exc})") from None


def _scene_files(scenes: Path) -> list[Path]:
    """The ``scene_<int>.json`` files of ``scenes/`` in id order.

    Rule: every ``scene_*.json`` there must be named exactly ``scene_<int>.json`` (no sign, no leading
    zero); any other such name (``scene_x.json``, ``scene_1.bak.json``, ``scene_.json``, ``scene_01.json``)
    is refused with an error naming it, since it may be a misnamed scene. Other files are ignored.
    """
    files = []
    for f in scenes.glob("scene_*.json"):
        m = SCENE_ID.match(f.stem)
        if m is None or f.stem != f"scene_{int(m.group(1))}" or not f.is_file():
            raise DatasetError(f"{f}: not a scene file name (expected scene_<int>.json); move it out of {scenes}")
        files.append((int(m.group(1)), f))
    return [f for _, f in sorted(files)]


#: bounds of plausible values (the dataset reader enforces the same on every shard)
MAX_GRASPS = 1_000_000
MIN_DIMENSION_M, MAX_DIMENSION_M = 1e-6, 1e3
_BOUNDED_POSE = f"a list of 6 numbers in [-{MAX_COORDINATE_M:g}, {MAX_COORDINATE_M:g}]"
_BOUNDED_DIMENSIONS = f"a list of 3 numbers of metres in [{MIN_DIMENSION_M:g}, {MAX_DIMENSION_M:g}]"


def _is_num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _is_int(v: Any) -> bool:
    return (isinstance(v, int) and not isinstance(v, bool)) or (isinstance(v, float) and v.is_integer())


def read_table_rows(path: Path) -> list[dict[str, Any]]:
    """The rows of ``data_annotated.json`` (column-oriented or list of records), type-checked."""
    data = _load_json(path)
    if isinstance(data, dict):
        for c in GRN_COLUMNS:
            if c not in data:
                raise DatasetError(f"{path}: column {c!r} is missing")
            if not isinstance(data[c], dict):
                raise DatasetError(f"{path}: column {c!r} is not an object of rows")
        keys = list(data["scene_id"])
        for c in GRN_COLUMNS:
            if set(data[c]) != set(keys):
                extra = sorted(set(data[c]) ^ set(keys))[0]
                raise DatasetError(f"{path}: column {c!r} and column 'scene_id' disagree on row {extra}")
        rows = [{c: data[c].get(k) for c in GRN_COLUMNS} for k in keys]
        labels = keys
    elif isinstance(data, list):
        rows, labels = [], []
        for i, r in enumerate(data):
            if not isinstance(r, dict):
                raise DatasetError(f"{path}: row {i} is not an object")
            missing = [c for c in GRN_COLUMNS if c not in r]
            if missing:
                raise DatasetError(f"{path}: column {missing[0]!r} is missing (row {i})")
            rows.append(r)
            labels.append(str(i))
    else:
        raise DatasetError(f"{path}: expected a JSON object of columns or a list of rows")
    for key, r in zip(labels, rows):
        _check_row(path, key, r)
    return rows


def _check_row(path: Path, key: str, r: dict[str, Any]) -> None:
    def bad(col: str, what: str) -> DatasetError:
        v = r.get(col)
        got = "null" if v is None else json.dumps(v)[:40]
        return DatasetError(f"{path}: row {key}: column {col!r} must be {what}, got {got}")

    for c in ("scene_id", "object_id", "generation_type", "frame_id", "failing_stage"):
        if not isinstance(r[c], str):
            raise bad(c, "a string")
    if not SCENE_ID.match(r["scene_id"]):
        raise bad("scene_id", "of the form scene_<int>")
    for c in ("abs_x", "abs_y", "abs_z", "abs_yaw"):
        if not _is_num(r[c]) or abs(r[c]) > MAX_COORDINATE_M:
            raise bad(c, f"a number in [-{MAX_COORDINATE_M:g}, {MAX_COORDINATE_M:g}]")
    if not _is_num(r["planning_time"]) or not 0 <= r["planning_time"] <= MAX_TIME_S:
        raise bad("planning_time", f"a number of seconds in [0, {MAX_TIME_S:g}]")
    for c in ["feasibility"] + [f"{g}_F" for g in GRASP_TYPES]:
        if r[c] not in (0, 1):  # also accepts true/false
            raise bad(c, "0 or 1")
    for g in GRASP_TYPES:
        n = r[f"Nb_{g}_grasps"]
        if not _is_int(n) or not 1 <= n <= MAX_GRASPS:
            raise bad(f"Nb_{g}_grasps", f"an integer in [1, {MAX_GRASPS}]")
        ic = r[f"{g}_IC"]
        if not isinstance(ic, list) or not all(
            isinstance(p, list) and len(p) == 2 and isinstance(p[0], str) and _is_int(p[1]) and 0 < p[1] <= n
            for p in ic
        ):
            raise bad(f"{g}_IC", f"a list of [cause, count] with 0 < count <= Nb_{g}_grasps")


def _obj_field(path: Path, oid: str, o: dict[str, Any], key: str, check, what: str) -> Any:
    if key not in o:
        raise DatasetError(f"{path}: object {oid!r}: field {key!r} is missing")
    v = o[key]
    if not check(v):
        got = "null" if v is None else json.dumps(v)[:60]
        raise DatasetError(f"{path}: object {oid!r}: field {key!r} must be {what}, got {got}")
    return v


def _numlist(n: int, low: float = -MAX_COORDINATE_M, high: float = MAX_COORDINATE_M):
    return lambda v: isinstance(v, list) and len(v) == n and all(_is_num(x) and low <= x <= high for x in v)


def read_grn_scene(path: Path, split: str, recipe: str, robot: str, placements: dict[str, str]) -> Scene:
    """One published scene file as a grnfactory Scene (in the file's frame)."""
    data = _load_json(path)
    if not isinstance(data, dict) or not isinstance(data.get("objects"), dict):
        raise DatasetError(f"{path}: field 'objects' is missing or not an object")
    objs = []
    for oid, o in data["objects"].items():
        if not isinstance(o, dict):
            raise DatasetError(f"{path}: object {oid!r} is not an object")
        frame = _obj_field(path, oid, o, "frame_id", lambda v: isinstance(v, str), "a string")
        pose = _obj_field(path, oid, o, "pose", _numlist(6), _BOUNDED_POSE)
        abs_pose = _obj_field(path, oid, o, "abs_pose", _numlist(6), _BOUNDED_POSE)
        dims = _obj_field(
            path, oid, o, "dimensions", _numlist(3, MIN_DIMENSION_M, MAX_DIMENSION_M), _BOUNDED_DIMENSIONS
        )
        fixed = _obj_field(path, oid, o, "fixed", lambda v: isinstance(v, bool), "true or false")
        support = _obj_field(path, oid, o, "support", lambda v: isinstance(v, bool), "true or false")
        structure = None
        if oid == BASE_ID:
            kind = ObjectKind.BASE
        elif not fixed:
            kind = ObjectKind.MOVABLE
        elif "_" in oid:
            kind, structure = ObjectKind.STRUCTURE, oid.split("_")[0]
        elif support:
            kind, structure = ObjectKind.STRUCTURE, oid
        else:
            kind = ObjectKind.OBSTACLE
        placement = placements.get(oid)
        objs.append(
            SceneObject(
                oid,
                kind,
                tuple(float(v) for v in dims),  # type: ignore[arg-type]
                Pose(float(pose[0]), float(pose[1]), float(pose[2]), float(pose[5])),
                Pose(float(abs_pose[0]), float(abs_pose[1]), float(abs_pose[2]), float(abs_pose[5])),
                WORLD_FRAME if frame in ROOT_FRAMES else frame,
                bool(fixed),
                bool(support),
                structure,
                Placement(placement) if placement in _PLACEMENTS and not fixed else None,
            )
        )
    idx = int(SCENE_ID.match(path.stem).group(1))  # type: ignore[union-attr]
    scene = Scene(path.stem, recipe, robot, split, idx, -1, tuple(objs))
    try:
        scene.check_conventions()
    except SceneError as exc:
        raise DatasetError(f"{path}: {exc}") from None
    return scene


def row_to_annotation(path: Path, key: str, r: dict[str, Any], split: str, robot: str) -> ObjectAnnotation:
    """One checked table row as an ObjectAnnotation (see the module docstring for the mapping)."""
    types = []
    for g in GRASP_TYPES:
        n = int(r[f"Nb_{g}_grasps"])
        no_ik, selfc = 0, 0
        obst: list[tuple[str, int]] = []
        for cause, count in r[f"{g}_IC"]:
            if cause == NO_IK_CAUSE:
                no_ik += int(count)
            elif cause == SELF_CAUSE or "link" in cause:
                selfc += int(count)
            else:
                obst.append((cause, int(count)))
        feas = int(r[f"{g}_F"])
        known = feas + selfc
        if no_ik > n or known > n:
            raise DatasetError(f"{path}: row {key}: column '{g}_IC' counts exceed Nb_{g}_grasps")
        outcomes = {Outcome.FEASIBLE.value: feas, Outcome.SELF_COLLISION.value: selfc, Outcome.UNKNOWN.value: n - known}
        types.append(GraspTypeLabels(g, n, {k: v for k, v in outcomes.items() if v}, no_ik, tuple(obst)))
    feasible = any(t.feasible for t in types)
    if int(r["feasibility"]) != int(feasible):
        raise DatasetError(
            f"{path}: row {key}: column 'feasibility' is {r['feasibility']} but "
            f"{'some' if feasible else 'no'} grasp type is feasible"
        )
    stage = "none" if feasible else r["failing_stage"] if r["failing_stage"] in _DECIDED_STAGES else "collision"
    a = ObjectAnnotation(
        r["scene_id"],
        r["object_id"],
        split,
        robot,
        AnnotationStatus.OK,
        tuple(types),
        stage,
        planning_time_s=float(r["planning_time"]),
        planner=IMPORTED_PLANNER,
    )
    try:
        a.validate()
    except DatasetError as exc:
        raise DatasetError(f"{path}: row {key}: {exc}") from None
    return a


def import_grn(
    src: Path,
    out: Path,
    robot: str,
    recipe: str = "imported",
    shard_size: int = 1000,
    transform: np.ndarray | None = None,
    show_progress: bool = False,
) -> dict[str, dict[str, int]]:
    """Import ``src`` (``{split}_set/`` folders) into a new dataset ``out``; returns counts per split.

    Poses are brought back from the robot's planning frame into the scene frame (inverse of the
    export transform; ``transform`` overrides it for tests).
    """
    src = Path(src)
    if shard_size < 1:
        raise DatasetError("shard size must be >= 1")
    T = planning_frame_transform(robot) if transform is None else np.asarray(transform, dtype=np.float64)
    T_inv = np.linalg.inv(T) if not np.array_equal(T, np.eye(4)) else T
    with staged_output(Path(out)) as tmp:
        return _import_into(src, tmp, robot, recipe, shard_size, T_inv, show_progress)


def _import_into(
    src: Path, out: Path, robot: str, recipe: str, shard_size: int, T_inv: np.ndarray, show_progress: bool
) -> dict[str, dict[str, int]]:
    counts: dict[str, dict[str, int]] = {}
    for split in layout.SPLITS:
        sd = set_dir(src, split)
        if not sd.is_dir():
            continue
        table = sd / "data" / "data_annotated.json"
        rows = read_table_rows(table)
        placements: dict[str, dict[str, str]] = {}
        by_scene: dict[str, list[tuple[str, dict[str, Any]]]] = {}
        for i, r in enumerate(rows):
            if r["object_id"] in placements.get(r["scene_id"], {}):
                raise DatasetError(f"{table}: row {i}: a second row for {r['scene_id']}/{r['object_id']}")
            placements.setdefault(r["scene_id"], {})[r["object_id"]] = r["generation_type"]
            by_scene.setdefault(r["scene_id"], []).append((str(i), r))
        files = _scene_files(sd / "scenes")
        names = {p.stem for p in files}
        for sid, rs in by_scene.items():
            if sid not in names:
                raise DatasetError(f"{table}: row {rs[0][0]}: scene file {sid}.json is missing in {sd / 'scenes'}")
        scenes, anns = [], []
        shard = 0
        for p in progress(files, f"import {split}", "scene", show_progress):
            scene = read_grn_scene(p, split, recipe, robot, placements.get(p.stem, {}))
            for key, r in by_scene.get(p.stem, []):
                try:
                    o = scene.get(r["object_id"])
                except SceneError:
                    raise DatasetError(
                        f"{table}: row {key}: column 'object_id': {p.name} has no object {r['object_id']!r}"
                    ) from None
                if o.fixed:
                    raise DatasetError(
                        f"{table}: row {key}: column 'object_id': {r['object_id']!r} is fixed in {p.name}"
                    )
                if r["frame_id"] != o.frame_id:
                    raise DatasetError(
                        f"{table}: row {key}: column 'frame_id' is {r['frame_id']!r} but "
                        f"{p.name} puts {o.id} on {o.frame_id!r}"
                    )
                for col, v in zip(("abs_x", "abs_y", "abs_z", "abs_yaw"), o.abs_pose.as_tuple()):
                    if abs(float(r[col]) - v) > 1e-6:
                        raise DatasetError(f"{table}: row {key}: column {col!r} is {r[col]} but {p.name} has {v}")
                anns.append(row_to_annotation(table, key, r, split, robot))
            labelled = {r["object_id"] for _, r in by_scene.get(p.stem, [])}
            unlabelled = [o.id for o in scene.movable if o.id not in labelled]
            if unlabelled:
                raise DatasetError(
                    f"{table}: no row for {p.stem}/{unlabelled[0]} (every movable object needs one; "
                    f"the published code raises a KeyError on it)"
                )
            scenes.append(transform_scene(scene, T_inv))
            if len(scenes) == shard_size:
                _flush(out, split, shard, robot, scenes, anns)
                shard, scenes, anns = shard + 1, [], []
        if scenes:
            _flush(out, split, shard, robot, scenes, anns)
        counts[split] = {"scenes": len(files), "rows": len(rows)}
    if not counts:
        raise DatasetError(f"{src}: no train_set, val_set or test_set folder")
    # no generate manifest: an imported set has no recipe (see the module docstring)
    write_dataset_manifests(
        out,
        "grnfactory import",
        None,
        {robot: (shard_size, {"params": imported_params()})},
        {"source": str(src), "format": "grn", "recipe": recipe},
    )
    return counts


def imported_params() -> dict[str, Any]:
    """The labels manifest's ``params`` of an imported set: every annotate parameter present and
    unknown (None), planner ``imported``; ``annotate`` therefore refuses to extend such a set."""
    from dataclasses import fields

    from grnfactory.annotate.params import AnnotateParams

    return {f.name: None for f in fields(AnnotateParams)} | {"planner": IMPORTED_PLANNER}


def _flush(out: Path, split: str, shard: int, robot: str, scenes: list[Scene], anns: list[ObjectAnnotation]) -> None:
    write_scene_shard(layout.scene_shard_path(out, split, shard), scenes)
    write_label_shard(layout.label_shard_path(out, robot, split, shard), anns)
