"""The scene model: one generated environment as pure, typed data.

Conventions (written once, here):
- Units: metres and radians.
- Frames: every absolute pose is in the **robot base frame** of the recipe's robot: origin at the
  robot base, +x forward (the robot faces +x), +z up. The top face of the ``base`` object (the ground
  or platform the robot stands on) is the plane z = 0.
- A pose is ``(x, y, z, yaw)``: the centre of the box and a rotation about +z. Roll and pitch are
  always 0 (boxes stand upright), matching the published GRN format (formats.md §1.1).
- ``pose`` is relative to the object's support frame (``frame_id``); ``abs_pose`` is in the robot
  base frame. Composition: p_abs = R_z(yaw_parent) p_rel + p_parent, yaw_abs = yaw_parent + yaw_rel,
  with no wrapping.
- ``dimensions`` are the full extents ``(l, w, h)`` along the object's local x, y, z axes.
- Object order: ``base`` first, then structure parts and obstacles, then the movable objects
  ``object0 … object<n-1>`` last. No id contains ``link``, ``robot`` or ``no_ik`` (those strings are
  reserved for infeasibility causes in the published annotation format).
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from enum import Enum
from typing import Any

import numpy as np

from grnfactory.errors import SceneError

WORLD_FRAME = "world"
BASE_ID = "base"
RESERVED_ID_PARTS = ("link", "robot", "no_ik")
MOVABLE_ID = re.compile(r"^object(\d+)$")
SCENE_ID = re.compile(r"^scene_(\d+)$")


class ObjectKind(str, Enum):
    """What role an object plays in the scene."""

    BASE = "base"  # the ground/platform the robot stands on; fixed support
    STRUCTURE = "structure"  # a part of a rack, bar, basket or counter; fixed
    OBSTACLE = "obstacle"  # a free-standing fixed box
    MOVABLE = "movable"  # a box to pick; one annotation row each


class Placement(str, Enum):
    """How a movable object was placed (paper App. B)."""

    RANDOM = "random"  # a random support surface and a pose within its bounds
    PROXIMITY = "proximity"  # in the neighbourhood of a randomly chosen object
    UNDERNEATH = "underneath"  # under a randomly chosen support surface


@dataclass(frozen=True)
class Pose:
    """A planar-rotation pose: box centre (m) and yaw about +z (rad)."""

    x: float
    y: float
    z: float
    yaw: float

    def compose(self, rel: Pose) -> Pose:
        """The absolute pose of ``rel`` expressed in the frame whose absolute pose is ``self``."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return Pose(
            x=self.x + c * rel.x - s * rel.y,
            y=self.y + s * rel.x + c * rel.y,
            z=self.z + rel.z,
            yaw=self.yaw + rel.yaw,
        )

    def relative(self, abs_pose: Pose) -> Pose:
        """Inverse of :meth:`compose`: ``abs_pose`` expressed in the frame ``self``."""
        dx, dy = abs_pose.x - self.x, abs_pose.y - self.y
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return Pose(x=c * dx + s * dy, y=-s * dx + c * dy, z=abs_pose.z - self.z, yaw=abs_pose.yaw - self.yaw)

    def as_list6(self) -> list[float]:
        """``[x, y, z, roll, pitch, yaw]`` as in the published scene JSON."""
        return [self.x, self.y, self.z, 0.0, 0.0, self.yaw]

    def as_tuple(self) -> tuple[float, float, float, float]:
        return (self.x, self.y, self.z, self.yaw)


IDENTITY = Pose(0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class SceneObject:
    """One box of the scene.

    Attributes:
        id: unique id; ``base``, ``<structure><k>_<part>`` for structure parts, ``obstacle<k>``,
            ``object<k>`` for movable boxes.
        kind: its role.
        dimensions: full extents (l, w, h) in metres along local x, y, z.
        pose: pose relative to ``frame_id``'s frame.
        abs_pose: pose in the robot base frame.
        frame_id: id of the supporting object, or ``"world"`` for the base.
        fixed: True for everything but movable boxes.
        support: True if the top face is a support surface objects may be placed on.
        structure: id of the structure this part belongs to (e.g. ``rack0``), else None.
        placement: how a movable object was placed, else None.
    """

    id: str
    kind: ObjectKind
    dimensions: tuple[float, float, float]
    pose: Pose
    abs_pose: Pose
    frame_id: str
    fixed: bool
    support: bool
    structure: str | None = None
    placement: Placement | None = None

    def to_dict(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "kind": self.kind.value,
            "dimensions": [float(v) for v in self.dimensions],
            "pose": [float(v) for v in self.pose.as_tuple()],
            "abs_pose": [float(v) for v in self.abs_pose.as_tuple()],
            "frame_id": self.frame_id,
            "fixed": bool(self.fixed),
            "support": bool(self.support),
            "structure": self.structure,
            "placement": self.placement.value if self.placement is not None else None,
        }

    @staticmethod
    def from_dict(d: dict[str, Any]) -> SceneObject:
        try:
            return SceneObject(
                id=str(d["id"]),
                kind=ObjectKind(d["kind"]),
                dimensions=tuple(float(v) for v in d["dimensions"]),  # type: ignore[arg-type]
                pose=Pose(*(float(v) for v in d["pose"])),
                abs_pose=Pose(*(float(v) for v in d["abs_pose"])),
                frame_id=str(d["frame_id"]),
                fixed=bool(d["fixed"]),
                support=bool(d["support"]),
                structure=d.get("structure"),
                placement=Placement(d["placement"]) if d.get("placement") is not None else None,
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise SceneError(f"malformed scene object {d.get('id', '?')!r}: {exc}") from None


@dataclass(frozen=True)
class Scene:
    """One generated environment. Objects are ordered base, fixed, movable (see module docstring).

    ``seed`` is the integer the scene was generated from (derived from recipe seed, split and index),
    so a scene can be regenerated exactly.
    """

    scene_id: str
    recipe: str
    robot: str
    split: str
    index: int
    seed: int
    objects: tuple[SceneObject, ...]
    _by_id: dict[str, int] = field(default=None, init=False, repr=False, compare=False)  # type: ignore[arg-type]

    def __post_init__(self) -> None:
        object.__setattr__(self, "_by_id", {o.id: i for i, o in enumerate(self.objects)})

    # --- access -------------------------------------------------------------------------------
    def get(self, object_id: str) -> SceneObject:
        try:
            return self.objects[self._by_id[object_id]]
        except KeyError:
            raise SceneError(f"{self.scene_id}: no object {object_id!r}") from None

    def index_of(self, object_id: str) -> int:
        return self._by_id[object_id]

    @property
    def movable(self) -> tuple[SceneObject, ...]:
        return tuple(o for o in self.objects if not o.fixed)

    @property
    def fixed_objects(self) -> tuple[SceneObject, ...]:
        return tuple(o for o in self.objects if o.fixed)

    def __iter__(self) -> Iterator[SceneObject]:
        return iter(self.objects)

    def __len__(self) -> int:
        return len(self.objects)

    def box_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Absolute boxes as arrays: centres [N,3], half extents [N,3], yaws [N] (robot base frame)."""
        centres = np.array([o.abs_pose.as_tuple()[:3] for o in self.objects], dtype=np.float64)
        half = np.array([o.dimensions for o in self.objects], dtype=np.float64) / 2.0
        yaws = np.array([o.abs_pose.yaw for o in self.objects], dtype=np.float64)
        return centres, half, yaws

    # --- checks -------------------------------------------------------------------------------
    def check_conventions(self) -> None:
        """Raise SceneError if ids, order or frames break the published conventions."""
        if not SCENE_ID.match(self.scene_id):
            raise SceneError(f"scene id {self.scene_id!r} is not of the form scene_<int>")
        if not self.objects or self.objects[0].id != BASE_ID:
            raise SceneError(f"{self.scene_id}: the first object must be {BASE_ID!r}")
        if self.objects[0].frame_id != WORLD_FRAME:
            raise SceneError(f"{self.scene_id}: base must be in frame {WORLD_FRAME!r}")
        if len(self._by_id) != len(self.objects):
            raise SceneError(f"{self.scene_id}: duplicate object ids")
        seen_movable = False
        k_expected = 0
        for o in self.objects:
            if any(part in o.id for part in RESERVED_ID_PARTS):
                raise SceneError(f"{self.scene_id}: object id {o.id!r} contains a reserved word")
            if o.fixed:
                if seen_movable:
                    raise SceneError(f"{self.scene_id}: fixed object {o.id!r} after a movable one")
                if MOVABLE_ID.match(o.id):
                    raise SceneError(f"{self.scene_id}: fixed object uses a movable id {o.id!r}")
            else:
                seen_movable = True
                m = MOVABLE_ID.match(o.id)
                if not m or int(m.group(1)) != k_expected:
                    raise SceneError(f"{self.scene_id}: movable object {o.id!r} should be object{k_expected}")
                k_expected += 1
            if o is not self.objects[0] and o.frame_id not in self._by_id:
                raise SceneError(f"{self.scene_id}: {o.id!r} has unknown frame {o.frame_id!r}")
            if o is not self.objects[0] and self._by_id[o.frame_id] >= self._by_id[o.id]:
                raise SceneError(f"{self.scene_id}: {o.id!r} listed before its support {o.frame_id!r}")
        for o in self.objects[1:]:
            parent = self.get(o.frame_id).abs_pose
            expect = parent.compose(o.pose)
            if not np.allclose(expect.as_tuple(), o.abs_pose.as_tuple(), atol=1e-9):
                raise SceneError(f"{self.scene_id}: abs_pose of {o.id!r} does not compose from its pose")

    # --- (de)serialisation --------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return {
            "scene_id": self.scene_id,
            "recipe": self.recipe,
            "robot": self.robot,
            "split": self.split,
            "index": int(self.index),
            "seed": int(self.seed),
            "objects": [o.to_dict() for o in self.objects],
        }

    @staticmethod
    def from_dict(d: dict[str, Any]) -> Scene:
        try:
            return Scene(
                scene_id=str(d["scene_id"]),
                recipe=str(d["recipe"]),
                robot=str(d["robot"]),
                split=str(d["split"]),
                index=int(d["index"]),
                seed=int(d["seed"]),
                objects=tuple(SceneObject.from_dict(o) for o in d["objects"]),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise SceneError(f"malformed scene record: {exc}") from None

    def to_grn_json(self, root_frame: str = WORLD_FRAME) -> dict[str, Any]:
        """The published GRN scene layout (formats.md §1.1): ``{"objects": {id: {...}}}`` in order."""
        objects: dict[str, Any] = {}
        for o in self.objects:
            objects[o.id] = {
                "frame_id": root_frame if o.frame_id == WORLD_FRAME else o.frame_id,
                "pose": o.pose.as_list6(),
                "abs_pose": o.abs_pose.as_list6(),
                "dimensions": [float(v) for v in o.dimensions],
                "fixed": bool(o.fixed),
                "support": bool(o.support),
            }
        return {"objects": objects}

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=False)
