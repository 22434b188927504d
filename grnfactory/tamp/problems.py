"""Planning problems as seeded families (paper §6.4, App. C): ``access``, ``clutter``, ``access-27``, ``handover``.

A :class:`Problem` is pure data: the initial :class:`~grnfactory.scene.Scene` (robot base frame of the
first robot), the target object, the acting robots with their base poses in that frame, and the
placement regions (rectangles on support tops where the place sampler may put objects). Instance
``seed`` of a family is built by :func:`make_problem` from ``numpy.random.default_rng([family code,
seed])``: rack position, yaw and box sizes jitter and some blocker cells are left empty, so the ≥ 10
instances of a family differ while keeping its structure.

Families (boxes only; units m, rad):

- ``access`` (Panda): a counter in front of the robot with a rack on it (a back panel and a shelf
  board over rows 1-2). Movable boxes stand in a 3 × 3 grid (rows along +x, row 0 in front of the
  shelf); the target is the back-middle box, so its Top is under the shelf, its Front against the
  back panel and its sides and Rear against other boxes. The target's goal is a square reserved on
  the counter's free +y end, on the target's circle about the Panda's first joint; the blockers'
  buffers are two side tables beside the robot and the counter's corner beyond that square.
- ``access-27`` (Panda): the same rack, wider and deeper: a 4 × 7 grid, 27 blockers around the target.
- ``clutter`` (PR2, arms ``pr2_right`` and ``pr2_left``): a table; a short target in the middle of a
  3 × 3 cluster of taller boxes (their hands collide above it), plus an outer partial ring. Buffers:
  the table's left and right ends (|y| 0.42-0.8 m, each mostly reachable by one arm).
- ``handover`` (two Pandas ``panda_a`` at the origin and ``panda_b`` 1.0 m away facing it): a wall
  half-way between them with 3 windows; one object. Used by :mod:`grnfactory.tamp.handover`.

Hand-made problems (tests) are built directly with :class:`Problem` and :func:`box`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from grnfactory.errors import GrnFactoryError
from grnfactory.robot_names import PR2_ARMS
from grnfactory.scene import BASE_ID, WORLD_FRAME, ObjectKind, Pose, Scene, SceneObject


class ProblemError(GrnFactoryError):
    """Unknown problem family, bad seed, or a malformed problem."""


@dataclass(frozen=True)
class Region:
    """A placement rectangle on the top face of support ``support`` (robot base frame, axis aligned).

    x, y: (min, max) bounds of the placed box centre (m).
    """

    support: str
    x: tuple[float, float]
    y: tuple[float, float]


@dataclass(frozen=True)
class Problem:
    """One planning problem instance.

    Attributes:
        family, seed: where it came from (``"custom"`` for hand-made ones).
        scene: the initial state; poses in the scene frame (the first robot's base frame).
        target: the movable object to move (pick and place into a region).
        robots: robot names (grnfactory.robots registry) that may act.
        base_poses: per robot, its base pose ``(x, y, z, yaw)`` in the scene frame.
        regions: where the place sampler may put objects.
        goal_regions: where the target must end up (defaults to ``regions``).
    """

    family: str
    seed: int
    scene: Scene
    target: str
    robots: tuple[str, ...]
    base_poses: tuple[tuple[float, float, float, float], ...]
    regions: tuple[Region, ...]
    goal_regions: tuple[Region, ...] = ()

    def __post_init__(self) -> None:
        if len(self.robots) != len(self.base_poses) or not self.robots:
            raise ProblemError("a problem needs one base pose per robot, and at least one robot")
        if self.target not in {o.id for o in self.scene.movable}:
            raise ProblemError(f"target {self.target!r} is not a movable object of the scene")
        ids = {o.id for o in self.scene.objects}
        for r in self.regions + self.goal_regions:
            if r.support not in ids or not self.scene.get(r.support).support:
                raise ProblemError(f"region on {r.support!r}: not a support surface of the scene")
            if r.x[0] > r.x[1] or r.y[0] > r.y[1]:
                raise ProblemError(f"region on {r.support!r}: empty bounds {r.x} × {r.y}")
        self.scene.check_conventions()

    @property
    def goals(self) -> tuple[Region, ...]:
        return self.goal_regions or self.regions


def box(
    oid: str,
    dims: tuple[float, float, float],
    abs_pose: tuple[float, float, float, float],
    support: SceneObject,
    kind: ObjectKind,
    is_support: bool = False,
    structure: str | None = None,
) -> SceneObject:
    """A box with absolute pose ``abs_pose`` framed on ``support`` (fixed unless kind is MOVABLE)."""
    a = Pose(*abs_pose)
    return SceneObject(
        oid,
        kind,
        dims,
        support.abs_pose.relative(a),
        a,
        support.id,
        kind is not ObjectKind.MOVABLE,
        is_support,
        structure,
    )


def floor(size: float = 2.4) -> SceneObject:
    p = Pose(0.0, 0.0, -0.05, 0.0)
    return SceneObject(BASE_ID, ObjectKind.BASE, (size, size, 0.1), p, p, WORLD_FRAME, True, True)


def top_of(o: SceneObject) -> float:
    return o.abs_pose.z + o.dimensions[2] / 2


def _scene(seed: int, family: str, robot: str, fixed: list[SceneObject], movable: list[SceneObject]) -> Scene:
    return Scene(f"scene_{seed}", f"problem:{family}", robot, "test", seed, seed, tuple(fixed + movable))


#: the buffer of the Panda problems: two side tables beside the robot, away from the blocked objects
#: (centre radius 0.43-0.75 m from the Panda's first joint: the rings the place sampler turns blockers onto)
SIDE_REGIONS = (
    Region("table1_top", (-0.12, 0.2), (0.43, 0.72)),
    Region("table2_top", (-0.12, 0.2), (-0.72, -0.43)),
)


def side_tables(base: SceneObject) -> list[SceneObject]:
    """Two tables (0.4 x 0.42 m, top z 0.25 m) beside the Panda at y = ±0.6 m, the place buffers
    (x from -0.16 to 0.24 m: clear of every counter, which starts at x >= 0.25 m)."""
    return [
        box(
            f"table{k}_top",
            (0.4, 0.42, 0.25),
            (0.04, sgn * 0.6, 0.125, 0.0),
            base,
            ObjectKind.STRUCTURE,
            True,
            f"table{k}",
        )  # fmt: skip
        for k, sgn in ((1, 1), (2, -1))
    ]


def _rack_problem(family: str, seed: int, rows: int, cols: int, keep: float, rng: np.random.Generator) -> Problem:
    """The rack of ``access`` / ``access-27``: rows × cols cells, target at the back-middle cell."""
    base = floor()
    cx = 0.52 + rng.uniform(-0.02, 0.02) + 0.05 * (rows - 3)
    counter_h = 0.25 + rng.uniform(-0.02, 0.02)
    counter = box("counter0_top", (0.5 + 0.12 * (rows - 3), 1.3, counter_h), (cx, 0.0, counter_h / 2, 0.0), base,
                  ObjectKind.STRUCTURE, True, "counter0")  # fmt: skip
    fx = 0.06 + rng.uniform(-0.005, 0.005)  # box footprint (m)
    h = 0.12 + rng.uniform(-0.01, 0.01)
    pitch_x, pitch_y = fx + 0.08, fx + 0.07
    z0 = top_of(counter)
    x_rows = [cx - (rows - 1) / 2 * pitch_x + r * pitch_x for r in range(rows)]
    # the target column sits off the robot's x axis: a Panda Rear grasp straight ahead at counter
    # height has no IK solution (geofik), beside it it has
    yc = -0.15 + rng.uniform(-0.02, 0.02)
    y_cols = [yc + (c - cols // 2) * pitch_y for c in range(cols)]
    x_back = x_rows[-1] + fx / 2 + 0.025
    x_front = x_rows[-1] - fx / 2 - 0.02  # the shelf covers the back row only (an arm lifting under it hits it)
    span_y = (cols - 1) * pitch_y + fx + 0.06
    shelf_z = z0 + h + 0.155
    yc_mid = (y_cols[0] + y_cols[-1]) / 2
    fixed = [
        base,
        counter,
        box(
            "rack0_back",
            (0.02, span_y + 0.04, 0.3),
            (x_back + 0.01, yc_mid, z0 + 0.15, 0.0),
            counter,
            ObjectKind.STRUCTURE,
            False,
            "rack0",
        ),  # fmt: skip
        box(
            "rack0_shelf",
            (x_back - x_front, span_y + 0.04, 0.02),
            ((x_back + x_front) / 2, yc_mid, shelf_z + 0.01, 0.0),
            counter,
            ObjectKind.STRUCTURE,
            True,
            "rack0",
        ),  # fmt: skip
    ]
    target_cell = (rows - 1, cols // 2)
    # cells on the target's row and column are always occupied (the target is always blocked); others
    # are kept with probability ``keep``, so instances differ
    cells = [
        (r, c)
        for r in range(rows)
        for c in range(cols)
        if (r, c) == target_cell or c == target_cell[1] or r == target_cell[0] or rng.random() < keep
    ]
    cells.sort(key=lambda rc: rc != target_cell)  # the target is object0
    movable = []
    for k, (r, c) in enumerate(cells):
        d = (fx + rng.uniform(-0.004, 0.004), fx + rng.uniform(-0.004, 0.004), h + rng.uniform(-0.008, 0.0))
        movable.append(box(f"object{k}", d, (x_rows[r], y_cols[c], z0 + d[2] / 2, rng.uniform(-0.05, 0.05)), counter,
                           ObjectKind.MOVABLE))  # fmt: skip
    fixed += side_tables(base)
    # the target's goal: a square reserved on the counter's free +y end, on the target's ring about
    # the Panda's first joint (its held Rear grasp is placed by turning that joint), clear of the rack
    rack_edge = yc_mid + span_y / 2 + 0.02
    r_t = math.hypot(x_rows[-1], yc)
    gy = max(rack_edge + 0.1, r_t * math.sin(0.55))
    gx = math.sqrt(max(r_t**2 - gy**2, 0.0))
    goal = Region("counter0_top", (gx - 0.06, gx + 0.06), (gy - 0.06, gy + 0.06))
    # the blockers' buffers: the side tables and the counter's corner beyond the goal square (never
    # radially inside it, where a box would stand under the arm that reaches the goal)
    x_lo = cx - counter.dimensions[0] / 2 + 0.06
    regions = (Region("counter0_top", (x_lo, gx), (gy + 0.14, 0.6)), *SIDE_REGIONS)
    scene = _scene(seed, family, "panda", fixed, movable)
    return Problem(family, seed, scene, "object0", ("panda",), ((0.0, 0.0, 0.0, 0.0),), regions, (goal,))


def _clutter(seed: int, rng: np.random.Generator) -> Problem:
    base = floor(3.0)
    cx = 0.72 + rng.uniform(-0.03, 0.03)
    table_h = 0.72 + rng.uniform(-0.02, 0.02)
    table = box("table0_top", (0.6, 1.8, table_h), (cx, 0.0, table_h / 2, 0.0), base, ObjectKind.STRUCTURE, True,
                "table0")  # fmt: skip
    z0 = top_of(table)
    fx = 0.06 + rng.uniform(-0.005, 0.005)
    pitch = fx + 0.05
    cy = rng.uniform(-0.04, 0.04)
    cells = [(0, 0)] + [(i, j) for i in (-1, 0, 1) for j in (-1, 0, 1) if (i, j) != (0, 0)]
    cells += [c for c in ((-2, 0), (2, 0), (0, -2), (0, 2), (-2, 1), (2, -1), (1, 2), (-1, -2)) if rng.random() < 0.6]
    movable = []
    for k, (i, j) in enumerate(cells):
        h = 0.08 if k == 0 else 0.2 + rng.uniform(-0.02, 0.02)
        d = (fx + rng.uniform(-0.004, 0.004), fx + rng.uniform(-0.004, 0.004), h)
        movable.append(box(f"object{k}", d, (cx + i * pitch, cy + j * pitch, z0 + h / 2, rng.uniform(-0.05, 0.05)),
                           table, ObjectKind.MOVABLE))  # fmt: skip
    # the table's two ends, clear of the cluster's outer ring (|y| <= 0.32 m), each mostly on the
    # rings of one arm's shoulder pan axis (radius 0.5-1.0 m from (-0.05, ±0.188))
    regions = (
        Region("table0_top", (cx - 0.26, cx + 0.1), (0.42, 0.8)),
        Region("table0_top", (cx - 0.26, cx + 0.1), (-0.8, -0.42)),
    )
    scene = _scene(seed, "clutter", "pr2_right", [base, table], movable)
    pose0 = (0.0, 0.0, 0.0, 0.0)
    return Problem("clutter", seed, scene, "object0", PR2_ARMS, (pose0, pose0), regions)


#: distance between the two Pandas of ``handover`` (m); panda_b faces panda_a
HANDOVER_DISTANCE = 1.0


def _handover(seed: int, rng: np.random.Generator) -> Problem:
    base = floor(3.0)
    xw = HANDOVER_DISTANCE / 2
    t, top, half_y = 0.04, 0.95, 0.7
    win_w, win_h = 0.3 + rng.uniform(-0.02, 0.02), 0.3 + rng.uniform(-0.02, 0.02)
    zc = 0.45 + rng.uniform(-0.04, 0.04)
    centres = [-0.42 + rng.uniform(-0.03, 0.03), rng.uniform(-0.03, 0.03), 0.42 + rng.uniform(-0.03, 0.03)]
    lo, hi = zc - win_h / 2, zc + win_h / 2
    parts = [
        box("wall0_bottom", (t, 2 * half_y, lo), (xw, 0.0, lo / 2, 0.0), base, ObjectKind.STRUCTURE, True, "wall0"),
        box(
            "wall0_top",
            (t, 2 * half_y, top - hi),
            (xw, 0.0, (hi + top) / 2, 0.0),
            base,
            ObjectKind.STRUCTURE,
            False,
            "wall0",
        ),  # fmt: skip
    ]
    edges = [-half_y] + [e for c in centres for e in (c - win_w / 2, c + win_w / 2)] + [half_y]
    for k in range(4):
        y0, y1 = edges[2 * k], edges[2 * k + 1]
        parts.append(box(f"wall0_pillar{k}", (t, y1 - y0, win_h), (xw, (y0 + y1) / 2, zc, 0.0), base,
                         ObjectKind.STRUCTURE, False, "wall0"))  # fmt: skip
    obj = box("object0", (0.05, 0.05, 0.1), (0.3, 0.0, 0.05, 0.0), base, ObjectKind.MOVABLE)
    scene = _scene(seed, "handover", "panda", [base, *parts], [obj])
    return Problem(
        "handover",
        seed,
        scene,
        "object0",
        ("panda_a", "panda_b"),
        ((0.0, 0.0, 0.0, 0.0), (HANDOVER_DISTANCE, 0.0, 0.0, math.pi)),
        (),
    )


FAMILIES: dict[str, str] = {
    "access": "Panda; target at the back of a shelved rack among 3 x 3 boxes",
    "clutter": "PR2, both arms; short target in the middle of a cluster of taller boxes on a table",
    "access-27": "Panda; the access rack with a 4 x 7 grid: 27 blockers around the target",
    "handover": "two Pandas across a wall with 3 windows; one object to hand over",
}
_CODES = {"access": 1, "clutter": 2, "access-27": 3, "handover": 4}
#: hand-made families (tests, docs): ``corridor`` seed n = :func:`corridor_problem` with n blockers
#: (seed 0..4); ``corridor-extra`` adds an unrelated box; ``corridor-closed`` is unsolvable
TEST_FAMILIES: dict[str, str] = {
    "corridor": "Panda; target at the back of a corridor, seed = number of boxes in a row in front of it",
    "corridor-extra": "corridor with one blocker and an unrelated box (seed ignored)",
    "corridor-closed": "corridor with a fixed door: no plan exists (seed = blockers)",
}


def make_problem(family: str, seed: int) -> Problem:
    """Instance ``seed`` (>= 0) of ``family`` (one of :data:`FAMILIES`); deterministic."""
    if family not in FAMILIES and family not in TEST_FAMILIES:
        raise ProblemError(f"unknown problem {family!r}; known: {', '.join([*FAMILIES, *TEST_FAMILIES])}")
    if seed < 0:
        raise ProblemError(f"seed must be >= 0, got {seed}")
    if family in TEST_FAMILIES:
        if family == "corridor-extra":
            return replace(corridor_problem(1, extra=True), family=family)
        if seed > 4:
            raise ProblemError(f"{family}: seed (number of blockers) must be 0..4")
        return replace(corridor_problem(seed, closed=family == "corridor-closed"), family=family, seed=seed)
    rng = np.random.default_rng([_CODES[family], seed])
    if family == "access":
        return _rack_problem(family, seed, 3, 3, 0.85, rng)
    if family == "access-27":
        return _rack_problem(family, seed, 4, 7, 1.0, rng)
    if family == "clutter":
        return _clutter(seed, rng)
    return _handover(seed, rng)


def corridor_problem(n_blockers: int = 2, closed: bool = False, extra: bool = False) -> Problem:
    """A hand-made Panda problem (tests, docs): the target at the back of a corridor on a counter —
    back panel (Front), two side walls (Left, Right) and a shelf (Top) are fixed — with
    ``n_blockers`` boxes in a row in front of it (each blocks the Rear, the only free side, of the
    one behind). ``closed`` adds a fixed wall at the corridor mouth (no plan exists); ``extra`` adds
    an unrelated box on the counter. object0 is the target, object1 the box next to it, and so on."""
    base = floor()
    counter = box("counter0_top", (0.7, 1.2, 0.25), (0.55, 0.0, 0.125, 0.0), base, ObjectKind.STRUCTURE, True,
                  "counter0")  # fmt: skip
    z0, yc, h, fx, pitch = top_of(counter), -0.15, 0.12, 0.05, 0.11
    x_t = 0.66
    xs = [x_t - k * pitch for k in range(n_blockers + 1)]
    x_lo, x_hi = xs[-1] - fx / 2 - (0.0 if n_blockers == 0 else 0.0), x_t + fx / 2
    if n_blockers:
        x_lo = xs[-2] - fx / 2 - 0.02  # the front box stands outside the corridor
    shelf_z = z0 + h + 0.155
    mid, length = (x_lo + x_hi) / 2, x_hi - x_lo
    fixed = [
        base,
        counter,
        box(
            "rack0_back",
            (0.02, 0.3, 0.3),
            (x_hi + 0.035, yc, z0 + 0.15, 0.0),
            counter,
            ObjectKind.STRUCTURE,
            False,
            "rack0",
        ),  # fmt: skip
        box(
            "rack0_shelf",
            (length, 0.3, 0.02),
            (mid, yc, shelf_z + 0.01, 0.0),
            counter,
            ObjectKind.STRUCTURE,
            True,
            "rack0",
        ),  # fmt: skip
        box(
            "rack0_left",
            (length, 0.02, shelf_z - z0),
            (mid, yc + 0.13, (z0 + shelf_z) / 2, 0.0),
            counter,
            ObjectKind.STRUCTURE,
            False,
            "rack0",
        ),  # fmt: skip
        box(
            "rack0_right",
            (length, 0.02, shelf_z - z0),
            (mid, yc - 0.13, (z0 + shelf_z) / 2, 0.0),
            counter,
            ObjectKind.STRUCTURE,
            False,
            "rack0",
        ),  # fmt: skip
    ]
    if closed:
        fixed.append(box("rack0_door", (0.02, 0.28, shelf_z - z0), (x_lo - 0.03, yc, (z0 + shelf_z) / 2, 0.0),
                         counter, ObjectKind.STRUCTURE, False, "rack0"))  # fmt: skip
    movable = [box(f"object{k}", (fx, fx, h), (x, yc, z0 + h / 2, 0.0), counter, ObjectKind.MOVABLE)
               for k, x in enumerate(xs)]  # fmt: skip
    if extra:
        movable.append(box(f"object{len(movable)}", (fx, fx, h), (0.45, 0.3, z0 + h / 2, 0.0), counter,
                           ObjectKind.MOVABLE))  # fmt: skip
    fixed += side_tables(base)
    scene = _scene(0, "custom", "panda", fixed, movable)
    regions = (Region("counter0_top", (0.35, 0.55), (0.2, 0.5)), *SIDE_REGIONS)
    return Problem("custom", 0, scene, "object0", ("panda",), ((0.0, 0.0, 0.0, 0.0),), regions)
