"""The four structure types of paper Fig. 3 as lists of fixed boxes in the structure's own frame.

Structure frame: origin on the floor (z = 0 = top of ``base``) at the structure's centre, local +x
along its depth (pointing away from the robot when the structure is placed), local +y along its width.
Every part stands on the floor or on another part, face to face (see the contact rule in
:mod:`grnfactory.generate.boxes`). Part ids are ``<structure>_<part>`` with exactly one ``_``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from grnfactory.recipes import BarSpec, BasketSpec, CounterSpec, RackSpec, Range


@dataclass(frozen=True)
class Part:
    """One box of a structure: ``name`` (e.g. ``shelf1``), full extents (m), centre in the structure frame."""

    name: str
    dims: tuple[float, float, float]
    centre: tuple[float, float, float]
    support: bool


@dataclass(frozen=True)
class Cover:
    """A support surface with room under it: objects standing on ``floor`` below part ``above``.

    ``floor`` is a part name of the same structure, or ``None`` for the base. ``clear`` is the free
    height (m) between the floor's top and the cover's bottom.
    """

    above: str
    floor: str | None
    clear: float


@dataclass(frozen=True)
class StructureShape:
    kind: str
    parts: tuple[Part, ...]
    covers: tuple[Cover, ...]


def _u(rng: np.random.Generator, r: Range) -> float:
    return float(rng.uniform(r.lo, r.hi)) if r.hi > r.lo else float(r.lo)


def make_rack(spec: RackSpec, rng: np.random.Generator, min_clear: float) -> StructureShape:
    """Shelves of depth x width, ``gap`` apart, held by two side panels or four corner posts."""
    d, w = _u(rng, spec.depth), _u(rng, spec.width)
    n = int(rng.integers(int(spec.shelves.lo), int(spec.shelves.hi) + 1))
    gap, t, bottom, ht = (
        _u(rng, spec.gap),
        _u(rng, spec.thickness),
        _u(rng, spec.bottom),
        _u(rng, spec.holder_thickness),
    )
    style = spec.holders[int(rng.integers(len(spec.holders)))]
    parts: list[Part] = []
    covers: list[Cover] = []
    for i in range(n):
        z0 = bottom + i * (t + gap)
        parts.append(Part(f"shelf{i}", (d, w, t), (0.0, 0.0, z0 + t / 2), True))
        if i > 0:
            covers.append(Cover(f"shelf{i}", f"shelf{i - 1}", gap))
        elif bottom >= min_clear:
            covers.append(Cover("shelf0", None, bottom))
    top = bottom + n * t + (n - 1) * gap
    if style == "sides":
        for k, sy in enumerate((-1.0, 1.0)):
            parts.append(Part(f"holder{k}", (d, ht, top), (0.0, sy * (w / 2 + ht / 2), top / 2), False))
    else:
        k = 0
        for sx in (-1.0, 1.0):
            for sy in (-1.0, 1.0):
                parts.append(
                    Part(f"holder{k}", (ht, ht, top), (sx * (d / 2 - ht / 2), sy * (w / 2 + ht / 2), top / 2), False)
                )
                k += 1
    return StructureShape("rack", tuple(parts), tuple(covers))


def make_bar(spec: BarSpec, rng: np.random.Generator, min_clear: float) -> StructureShape:
    """L-shape: a top board (top face at ``height``) resting on one holder under one of its ends."""
    d, w, h, t, ht = (_u(rng, r) for r in (spec.depth, spec.width, spec.height, spec.thickness, spec.holder_thickness))
    side = -1.0 if rng.random() < 0.5 else 1.0
    under = h - t
    parts = (
        Part("top", (d, w, t), (0.0, 0.0, h - t / 2), True),
        Part("holder0", (d, ht, under), (0.0, side * (w / 2 - ht / 2), under / 2), False),
    )
    covers = (Cover("top", None, under),) if under >= min_clear else ()
    return StructureShape("bar", parts, covers)


def make_basket(spec: BasketSpec, rng: np.random.Generator) -> StructureShape:
    """A floor board on the base surrounded by four walls standing on the base."""
    d, w, tf, hw, tw = (
        _u(rng, r) for r in (spec.depth, spec.width, spec.floor_thickness, spec.wall_height, spec.wall_thickness)
    )
    wall_h = tf + hw
    parts = (
        Part("floor", (d, w, tf), (0.0, 0.0, tf / 2), True),
        Part("side0", (tw, w + 2 * tw, wall_h), (-(d / 2 + tw / 2), 0.0, wall_h / 2), False),
        Part("side1", (tw, w + 2 * tw, wall_h), (d / 2 + tw / 2, 0.0, wall_h / 2), False),
        Part("side2", (d, tw, wall_h), (0.0, -(w / 2 + tw / 2), wall_h / 2), False),
        Part("side3", (d, tw, wall_h), (0.0, w / 2 + tw / 2, wall_h / 2), False),
    )
    return StructureShape("basket", parts, ())


def make_counter(spec: CounterSpec, rng: np.random.Generator) -> StructureShape:
    """A single large block whose top is a support surface."""
    d, w, h = _u(rng, spec.depth), _u(rng, spec.width), _u(rng, spec.height)
    return StructureShape("counter", (Part("block", (d, w, h), (0.0, 0.0, h / 2), True),), ())
