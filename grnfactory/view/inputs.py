"""What the viewer shows, gathered from files: a scene, its labels, a prediction, a plan.

Sources: a grnfactory dataset directory (scene by id, labels from ``DIR/labels/<robot>/`` when
present), a scene JSON file (grnfactory or published layout), a prediction JSON written by
``grnfactory predict`` and a plan JSON written by ``grnfactory plan`` (format ``grnfactory.plan``
version 1). Errors are :class:`~grnfactory.errors.GrnFactoryError` subclasses with one-line messages.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from grnfactory.errors import DatasetError, RobotError, SceneError
from grnfactory.labels import ObjectAnnotation
from grnfactory.scene import Scene

PLAN_FORMAT = "grnfactory.plan"
PLAN_VERSION = 1


@dataclass
class ViewInputs:
    """Everything one page shows. ``labels``: object id -> record (ground truth); ``pred``: the
    prediction JSON; ``plan``: the plan JSON (its ``scene`` replaces ``scene`` when given alone)."""

    scene: Scene
    robot: str | None
    labels: dict[str, ObjectAnnotation] = field(default_factory=dict)
    pred: dict[str, Any] | None = None
    plan: dict[str, Any] | None = None
    source: str = ""


def _read_json(path: Path, what: str) -> Any:
    try:
        return json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise DatasetError(f"{path}: no such {what} file") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise DatasetError(f"{path}: not a JSON {what} file ({exc})") from None


def load_prediction(path: Path, scene: Scene) -> dict[str, Any]:
    """A ``grnfactory predict`` JSON, checked against ``scene`` (same movable ids)."""
    d = _read_json(path, "prediction")
    if not isinstance(d, dict) or not isinstance(d.get("objects"), list):
        raise DatasetError(f"{path}: not a prediction (no 'objects' list; write one with `grnfactory predict`)")
    ids = {o.id for o in scene.movable}
    try:
        got = {str(o["id"]) for o in d["objects"]}
        for o in d["objects"]:
            float(o["p_action"])
            dict(o["grasps"])
    except (KeyError, TypeError, ValueError) as exc:
        raise DatasetError(f"{path}: malformed prediction object ({type(exc).__name__}: {exc})") from None
    if got != ids:
        raise DatasetError(
            f"{path}: prediction objects {sorted(got)} do not match the scene's movable objects {sorted(ids)}"
        )
    return d


def load_plan(path: Path) -> dict[str, Any]:
    """A plan JSON (format ``grnfactory.plan`` version 1, see the README), shape-checked."""
    d = _read_json(path, "plan")
    if not isinstance(d, dict) or d.get("format") != PLAN_FORMAT:
        raise DatasetError(f"{path}: not a grnfactory plan (format must be {PLAN_FORMAT!r})")
    if d.get("version") != PLAN_VERSION:
        raise DatasetError(f"{path}: plan version {d.get('version')!r} is not supported (expected {PLAN_VERSION})")
    try:
        Scene.from_dict(d["scene"])
        robots = dict(d["robots"])
        for name, r in robots.items():
            if len(r["base_pose"]) != 4:
                raise ValueError(f"robot {name!r}: base_pose needs 4 values")
        for i, s in enumerate(d["steps"]):
            if s["action"] not in ("pick", "place"):
                raise ValueError(f"step {i}: action {s['action']!r}")
            if s["robot"] not in robots:
                raise ValueError(f"step {i}: robot {s['robot']!r} is not in 'robots'")
            if len(s["object_pose"]) != 4:
                raise ValueError(f"step {i}: object_pose needs 4 values")
            for q in s.get("trajectory") or []:
                if len(q) != len(s["joint_names"]):
                    raise ValueError(f"step {i}: a trajectory point does not match joint_names")
    except (KeyError, TypeError, ValueError, SceneError) as exc:
        raise DatasetError(f"{path}: malformed plan ({type(exc).__name__}: {exc})") from None
    return d


def registry_robot(plan_robot: str) -> str:
    """The registry robot drawn for a plan's robot entry (``panda_a`` -> ``panda``)."""
    from grnfactory.robots.registry import ROBOT_NAMES

    if plan_robot in ROBOT_NAMES:
        return plan_robot
    for name in ROBOT_NAMES:  # aliases: the robot family before the first "_" (panda_a -> panda)
        if plan_robot.startswith(name.split("_")[0]):
            return name
    raise RobotError(f"plan robot {plan_robot!r} is not one of {', '.join(ROBOT_NAMES)} (or a Panda/PR2 alias)")


def load_inputs(
    source: Path | None,
    scene_id: str | None = None,
    split: str | None = None,
    robot: str | None = None,
    pred: Path | None = None,
    plan: Path | None = None,
) -> ViewInputs:
    """Gather a page's inputs. ``source``: a dataset directory (then ``scene_id`` is required) or a
    scene JSON file; None with a plan (the plan's initial scene is shown). With a plan the plan's
    scene is always the one drawn; ``robot`` defaults to the scene's (dataset) or the prediction's."""
    from grnfactory.dataset.scene_file import load_scene_file
    from grnfactory.robots.registry import ROBOT_NAMES

    labels: dict[str, ObjectAnnotation] = {}
    plan_d = load_plan(plan) if plan is not None else None
    if source is None:
        if plan_d is None:
            raise DatasetError("nothing to show: give a dataset directory, a scene file or --plan")
        scene = Scene.from_dict(plan_d["scene"])
        robot = robot or registry_robot(next(iter(plan_d["robots"])))
    elif Path(source).is_dir():
        source = Path(source)
        from grnfactory.dataset import layout
        from grnfactory.dataset.labels_io import iter_annotations
        from grnfactory.dataset.scenes_io import find_scene

        if scene_id is None:
            raise DatasetError(f"{source}: a dataset directory needs --scene ID")
        scene = find_scene(source, scene_id, split)
        robot = robot or scene.robot
        if robot in ROBOT_NAMES and layout.labels_dir(source, robot).is_dir():
            for a in iter_annotations(source, robot, scene.split):
                if a.scene_id == scene.scene_id:
                    labels[a.object_id] = a
    else:
        scene = load_scene_file(Path(source))
    if plan_d is not None:
        scene = Scene.from_dict(plan_d["scene"])
    pred_d = load_prediction(pred, scene) if pred is not None else None
    if robot is None and pred_d is not None:
        robot = pred_d.get("robot")
    if robot is None and scene.robot in ROBOT_NAMES:
        robot = scene.robot
    if robot is not None and robot not in ROBOT_NAMES:
        raise RobotError(f"unknown robot {robot!r}; known: {', '.join(ROBOT_NAMES)}")
    labels = {k: v for k, v in labels.items() if k in {o.id for o in scene.movable}}
    return ViewInputs(scene, robot, labels, pred_d, plan_d, "" if source is None else str(source))
