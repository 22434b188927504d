"""Hand-built Panda scenes, one per label case (imported by the annotation tests)."""

from __future__ import annotations

from grnfactory.scene import ObjectKind, Placement, Pose, Scene, SceneObject

BASE = SceneObject(
    "base", ObjectKind.BASE, (2.4, 2.4, 0.1), Pose(0, 0, -0.05, 0), Pose(0, 0, -0.05, 0), "world", True, True
)


def _box(
    parent: SceneObject,
    oid: str,
    kind: ObjectKind,
    dims,
    xyz,
    yaw: float = 0.0,
    support: bool = False,
    structure: str | None = None,
) -> SceneObject:
    abs_pose = Pose(*xyz, yaw)
    movable = kind is ObjectKind.MOVABLE
    return SceneObject(
        oid,
        kind,
        tuple(dims),
        parent.abs_pose.relative(abs_pose),
        abs_pose,
        parent.id,
        not movable,
        support,
        structure,
        Placement.RANDOM if movable else None,
    )


def _scene(name: int, objects: list[SceneObject]) -> Scene:
    s = Scene(f"scene_{name}", "hand-built", "panda", "test", name, name, tuple(objects))
    s.check_conventions()
    return s


def counter(x: float = 0.5) -> SceneObject:
    """A 0.3 x 0.5 x 0.3 m block, top at z = 0.3."""
    return _box(
        BASE,
        "counter0_block",
        ObjectKind.STRUCTURE,
        (0.3, 0.5, 0.3),
        (x, 0.0, 0.15),
        support=True,
        structure="counter0",
    )


def free_object() -> Scene:
    c = counter()
    return _scene(1, [BASE, c, _box(c, "object0", ObjectKind.MOVABLE, (0.05, 0.05, 0.12), (0.45, 0.0, 0.36))])


#: boxed-in scene: side box id per grasp type whose entered face it covers
BOXED_SIDE = {"Front": "obstacle0", "Rear": "obstacle1", "Left": "obstacle2", "Right": "obstacle3"}
OPPOSITE = {"Front": "Rear", "Rear": "Front", "Left": "Right", "Right": "Left"}


def boxed_in() -> Scene:
    """An 8 x 8 x 12 cm box on the counter with 20 cm tall boxes 5 mm from each side face."""
    c = counter()
    x0, y0, z = 0.45, 0.0, 0.40
    sides = [
        _box(c, "obstacle0", ObjectKind.OBSTACLE, (0.04, 0.10, 0.2), (x0 + 0.065, y0, z)),  # +x: Front face
        _box(c, "obstacle1", ObjectKind.OBSTACLE, (0.04, 0.10, 0.2), (x0 - 0.065, y0, z)),  # -x: Rear face
        _box(c, "obstacle2", ObjectKind.OBSTACLE, (0.08, 0.04, 0.2), (x0, y0 + 0.065, z)),  # +y: Left face
        _box(c, "obstacle3", ObjectKind.OBSTACLE, (0.08, 0.04, 0.2), (x0, y0 - 0.065, z)),  # -y: Right face
    ]
    return _scene(2, [BASE, c, *sides, _box(c, "object0", ObjectKind.MOVABLE, (0.08, 0.08, 0.12), (x0, y0, 0.36))])


def out_of_reach() -> Scene:
    """A box on a counter 1.15 m in front of the base: beyond the Panda's reach for every grasp."""
    c = counter(x=1.05)
    return _scene(3, [BASE, c, _box(c, "object0", ObjectKind.MOVABLE, (0.05, 0.05, 0.12), (1.1, 0.0, 0.36))])


def under_shelf() -> Scene:
    """A box on the counter with a 2 cm shelf board 3 cm above its top."""
    c = counter()
    shelf = _box(BASE, "obstacle0", ObjectKind.OBSTACLE, (0.3, 0.5, 0.02), (0.5, 0.0, 0.46))
    return _scene(4, [BASE, c, shelf, _box(c, "object0", ObjectKind.MOVABLE, (0.05, 0.05, 0.12), (0.45, 0.0, 0.36))])


__all__ = [
    "BOXED_SIDE",
    "OPPOSITE",
    "boxed_in",
    "free_object",
    "low_ceiling",
    "out_of_reach",
    "under_shelf",
    "walled_object",
]


def walled_object(bottom: float = 0.6) -> Scene:
    """The free object with a 1 cm wall between the robot and the counter, from ``bottom`` up to
    0.5 m higher: the straight joint-space path from home to any pre-grasp crosses it. Bottom 0.6:
    the side grasps' straight lifts stay under it; bottom 0.5: the arm under it cannot lift 10 cm."""
    c = counter()
    wall = _box(BASE, "obstacle0", ObjectKind.OBSTACLE, (0.01, 0.8, 0.5), (0.34, 0.0, bottom + 0.25))
    return _scene(5, [BASE, c, wall, _box(c, "object0", ObjectKind.MOVABLE, (0.05, 0.05, 0.12), (0.45, 0.0, 0.36))])


def low_ceiling(gap: float) -> Scene:
    """The free object under a 2 cm board ``gap`` above its top (board 16 cm deep, 50 cm wide):
    gap 0.06 leaves room for side grasps but not for the 10 cm lift; gap 0.015 blocks the arm
    along some side approaches."""
    c = counter()
    top = 0.42
    ceiling = _box(BASE, "obstacle0", ObjectKind.OBSTACLE, (0.16, 0.5, 0.02), (0.45, 0.0, top + gap + 0.01))
    return _scene(6, [BASE, c, ceiling, _box(c, "object0", ObjectKind.MOVABLE, (0.05, 0.05, 0.12), (0.45, 0.0, 0.36))])
