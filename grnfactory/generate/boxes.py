"""Upright boxes and their exact collision test (python-fcl), with a cheap numpy pre-filter.

Contact rule (written once, here): two boxes *interpenetrate* when their interiors, each shrunk by
``CONTACT_EPS`` on every face, overlap. A box resting on its support (bottom face on the support's
top face) or standing against a neighbour face to face therefore *touches* and is not a collision;
anything that overlaps by more than ``2 * CONTACT_EPS`` (20 µm) is. Generation and validation use the
same rule; the pre-filter (z-interval and bounding-circle tests) only skips pairs that cannot collide.
"""

from __future__ import annotations

import math

import numpy as np

CONTACT_EPS = 1e-5  # m; see the module docstring


def footprint_corners(x: float, y: float, yaw: float, hx: float, hy: float) -> np.ndarray:
    """The 4 corners [4,2] (m) of a box footprint centred at (x, y) with half extents (hx, hy)."""
    c, s = math.cos(yaw), math.sin(yaw)
    # explicit arithmetic, not a matmul: BLAS calls on tiny arrays are slow and spin up BLAS threads
    ax, ay, bx, by = c * hx, s * hx, -s * hy, c * hy
    return np.array(
        [[x + ax + bx, y + ay + by], [x - ax + bx, y - ay + by], [x - ax - bx, y - ay - by], [x + ax - bx, y + ay - by]]
    )


def inside_rect(points: np.ndarray, x: float, y: float, yaw: float, hx: float, hy: float, tol: float = 1e-9) -> bool:
    """Whether all ``points`` [N,2] lie in the rectangle centred (x, y), yaw, half extents (hx, hy)."""
    c, s = math.cos(yaw), math.sin(yaw)
    d = points - (x, y)
    u = d[:, 0] * c + d[:, 1] * s
    v = -d[:, 0] * s + d[:, 1] * c
    return bool(np.all(np.abs(u) <= hx + tol) and np.all(np.abs(v) <= hy + tol))


def _fcl_box(fcl, centre, half, yaw):  # noqa: ANN001 - fcl is the lazily imported module
    """An fcl collision object of the box shrunk by CONTACT_EPS per face."""
    c, s = math.cos(yaw), math.sin(yaw)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    size = [max(2.0 * (h - CONTACT_EPS), 1e-9) for h in half]
    return fcl.CollisionObject(fcl.Box(*size), fcl.Transform(rot, np.asarray(centre, dtype=np.float64)))


class BoxWorld:
    """Boxes placed so far; answers "would this box interpenetrate any of them?" exactly (fcl).

    Boxes are upright: centre (x, y, z) in m, half extents (hx, hy, hz) in m, yaw in rad.
    """

    def __init__(self, capacity: int = 64) -> None:
        import fcl  # heavy backend, imported lazily (grnfactory --help must not load it)

        self._fcl = fcl
        self._req = fcl.CollisionRequest()
        self._n = 0
        self._xy = np.zeros((capacity, 2))
        self._r = np.zeros(capacity)  # bounding-circle radius of the footprint
        self._zlo = np.zeros(capacity)
        self._zhi = np.zeros(capacity)
        self._objs: list = []

    def __len__(self) -> int:
        return self._n

    def _grow(self) -> None:
        cap = 2 * len(self._r)
        for name in ("_xy", "_r", "_zlo", "_zhi"):
            old = getattr(self, name)
            new = np.zeros((cap,) + old.shape[1:])
            new[: self._n] = old[: self._n]
            setattr(self, name, new)

    def add(self, centre: tuple[float, float, float], half: tuple[float, float, float], yaw: float) -> None:
        if self._n == len(self._r):
            self._grow()
        i = self._n
        self._xy[i] = centre[0], centre[1]
        self._r[i] = math.hypot(half[0], half[1])
        self._zlo[i] = centre[2] - half[2]
        self._zhi[i] = centre[2] + half[2]
        self._objs.append(_fcl_box(self._fcl, centre, half, yaw))
        self._n += 1

    def collides(self, centre: tuple[float, float, float], half: tuple[float, float, float], yaw: float) -> bool:
        """True if the box interpenetrates any box of the world (contact rule in the module docstring)."""
        n = self._n
        if n == 0:
            return False
        zlo, zhi = centre[2] - half[2], centre[2] + half[2]
        r = math.hypot(half[0], half[1])
        d = self._xy[:n] - (centre[0], centre[1])
        near = (
            (self._zlo[:n] < zhi - 2 * CONTACT_EPS)
            & (self._zhi[:n] > zlo + 2 * CONTACT_EPS)
            & (np.einsum("ij,ij->i", d, d) < (self._r[:n] + r) ** 2)
        )
        idx = np.flatnonzero(near)
        if idx.size == 0:
            return False
        fcl = self._fcl
        cand = _fcl_box(fcl, centre, half, yaw)
        for i in idx:
            if fcl.collide(cand, self._objs[i], self._req, fcl.CollisionResult()):
                return True
        return False


def interpenetrating_pairs(centres: np.ndarray, half: np.ndarray, yaws: np.ndarray) -> list[tuple[int, int]]:
    """All index pairs (i < j) of boxes [N,3], [N,3], [N] that interpenetrate (exact, fcl)."""
    import fcl

    objs = [_fcl_box(fcl, centres[i], half[i], yaws[i]) for i in range(len(centres))]
    req = fcl.CollisionRequest()
    out = []
    for i in range(len(objs)):
        for j in range(i + 1, len(objs)):
            if fcl.collide(objs[i], objs[j], req, fcl.CollisionResult()):
                out.append((i, j))
    return out
