"""Worker-process side of ``annotate_dataset``: heavy state once per process, one scene per task.

Pure functions of plain data: a task is a scene dict; the result is its annotation records (an
error record, after one retry, for an object whose annotation raised). The per-object rng is
seeded from (robot, split, scene_id, object_id) only, so labels do not depend on which worker ran what.
"""

from __future__ import annotations

import hashlib
import os
import signal
import traceback

import numpy as np

from grnfactory.annotate.params import AnnotateParams
from grnfactory.labels import ObjectAnnotation
from grnfactory.scene import Scene

#: Test hook (documented in the README): "scene_id/object_id:raise" makes that object's annotation
#: raise; "scene_id/object_id:crash" kills the worker process there. Comma-separated.
FAULT_ENV = "GRNFACTORY_ANNOTATE_FAULT"

_STATE: dict[str, object] = {}


def task_rng(robot: str, split: str, scene_id: str, object_id: str) -> np.random.Generator:
    """The generator of one annotation task, a function of its id alone (scene ids repeat across splits)."""
    digest = hashlib.sha256(f"{robot}|{split}|{scene_id}|{object_id}".encode()).digest()
    return np.random.default_rng([int.from_bytes(digest[i : i + 8], "little") for i in range(0, 32, 8)])


def init_worker(robot_name: str, params: AnnotateParams, silence: bool = True, faults: str = "") -> None:
    """Pool initializer: silence C-level stdout/stderr for good, ignore SIGINT (the parent handles
    it), load the robot once. ``faults``: the parent's FAULT_ENV value (test hook)."""
    if silence:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        os.close(devnull)
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    from grnfactory.robots import get_robot

    _STATE["robot"] = get_robot(robot_name)
    _STATE["params"] = params
    _STATE["faults"] = _parse_faults(faults)


def _parse_faults(spec: str) -> dict[str, str]:
    out = {}
    for item in filter(None, (s.strip() for s in spec.split(","))):
        key, _, kind = item.rpartition(":")
        out[key] = kind
    return out


def annotate_scene_task(scene_dict: dict, only: str | None = None) -> list[ObjectAnnotation]:
    """Annotate every movable object of one scene (in object order), or only object ``only``."""
    from grnfactory.annotate.pipeline import ObjectAnnotator, error_annotation

    robot = _STATE["robot"]
    params: AnnotateParams = _STATE["params"]  # type: ignore[assignment]
    scene = Scene.from_dict(scene_dict)
    faults: dict[str, str] = _STATE.get("faults", {})  # type: ignore[assignment]
    out: list[ObjectAnnotation] = []
    annotator = None
    for obj in scene.movable:
        if only is not None and obj.id != only:
            continue
        message = ""
        for _attempt in range(2):  # one retry
            try:
                kind = faults.get(f"{scene.scene_id}/{obj.id}")
                if kind == "crash":
                    os._exit(3)
                if kind == "raise":
                    raise RuntimeError(f"injected fault for {scene.scene_id}/{obj.id}")
                if annotator is None:
                    annotator = ObjectAnnotator(robot, scene, params)
                a = annotator.annotate(obj.id, task_rng(robot.name, scene.split, scene.scene_id, obj.id))  # type: ignore[attr-defined]
                a.validate()
                out.append(a)
                break
            except Exception as exc:  # becomes an error row: never a lost object
                message = f"{type(exc).__name__}: {exc}".strip()
                tb = traceback.extract_tb(exc.__traceback__)
                if tb:
                    message += f" (at {os.path.basename(tb[-1].filename)}:{tb[-1].lineno})"
        else:
            out.append(error_annotation(scene, obj.id, robot.name, params, message))  # type: ignore[attr-defined]
    return out
