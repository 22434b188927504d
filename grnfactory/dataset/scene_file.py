"""Scene files: one scene as JSON, in grnfactory's own form or in the published GRN layout.

A grnfactory Scene JSON (``Scene.to_dict``: ``scene_id`` + an ``objects`` list) or the published GRN
scene JSON (``{"objects": {id: {frame_id, pose, abs_pose?, dimensions, fixed, support?}}}``,
formats.md §1.1; ``abs_pose`` is composed from the support chain when absent; root frames ``world``
and ``odom_combined`` both mean the robot frame). Pure Python: ``predict`` and ``view`` read them.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from grnfactory.errors import SceneError
from grnfactory.scene import BASE_ID, SCENE_ID, WORLD_FRAME, ObjectKind, Pose, Scene, SceneObject

ROOT_FRAMES = (WORLD_FRAME, "odom_combined")


def _published_scene(d: dict[str, Any], scene_id: str) -> Scene:
    raw = d["objects"]
    ids = list(raw)
    abs_cache: dict[str, Pose] = {}

    def abs_of(oid: str, depth: int = 0) -> Pose:
        if oid in abs_cache:
            return abs_cache[oid]
        o = raw[oid]
        if o.get("abs_pose") is not None:
            a = o["abs_pose"]
            p = Pose(float(a[0]), float(a[1]), float(a[2]), float(a[-1]))
        else:
            r = o["pose"]
            rel = Pose(float(r[0]), float(r[1]), float(r[2]), float(r[-1]))
            parent = o["frame_id"]
            if parent in ROOT_FRAMES:
                p = rel
            elif parent in raw and depth < len(raw):
                p = abs_of(parent, depth + 1).compose(rel)
            else:
                raise SceneError(f"{scene_id}: object {oid!r} has unknown frame {parent!r}")
        abs_cache[oid] = p
        return p

    objects = []
    for oid in ids:
        o = raw[oid]
        r = o["pose"]
        frame = WORLD_FRAME if o["frame_id"] in ROOT_FRAMES else str(o["frame_id"])
        fixed = bool(o["fixed"])
        support = bool(o.get("support", False))
        kind = (
            ObjectKind.BASE
            if oid == BASE_ID
            else (ObjectKind.MOVABLE if not fixed else (ObjectKind.STRUCTURE if support else ObjectKind.OBSTACLE))
        )
        objects.append(
            SceneObject(
                oid,
                kind,
                tuple(float(v) for v in o["dimensions"]),  # type: ignore[arg-type]
                Pose(float(r[0]), float(r[1]), float(r[2]), float(r[-1])),
                abs_of(oid),
                frame,
                fixed,
                support,
            )
        )
    return Scene(scene_id, "published", "unknown", "test", 0, 0, tuple(objects))


def load_scene_file(path: Path) -> Scene:
    """A Scene from a grnfactory or published-GRN scene JSON file (SceneError if neither)."""
    path = Path(path)
    try:
        d = json.loads(path.read_text())
    except FileNotFoundError:
        raise SceneError(f"{path}: no such scene file") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise SceneError(f"{path}: not a JSON file ({exc})") from None
    if not isinstance(d, dict) or "objects" not in d:
        raise SceneError(f"{path}: not a scene (no 'objects')")
    try:
        if isinstance(d["objects"], list):
            scene = Scene.from_dict(d)
        elif isinstance(d["objects"], dict):
            sid = path.stem if SCENE_ID.match(path.stem) else "scene_0"
            scene = _published_scene(d, sid)
        else:
            raise SceneError("'objects' must be a list or a dict")
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise SceneError(f"{path}: malformed scene ({type(exc).__name__}: {exc})") from None
    except SceneError as exc:
        raise SceneError(f"{path}: {exc}") from None
    if not scene.objects or scene.objects[0].id != BASE_ID:
        raise SceneError(f"{path}: the first object must be {BASE_ID!r} (the published format requires it)")
    if not scene.movable:
        raise SceneError(f"{path}: the scene has no movable object to predict")
    return scene
