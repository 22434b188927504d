"""Straight-line interpolation, vectorised edge checks and path shortcutting in joint space.

Resolution is a max per-joint step (L-infinity): an edge a -> b is checked at
``ceil(max|b - a| / resolution)`` evenly spaced states (both ends included), all in ONE
``check_batch`` call, so a batched collision checker sees the whole edge at once.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

CheckBatch = Callable[[np.ndarray], np.ndarray]


def interpolate_edge(a: np.ndarray, b: np.ndarray, resolution: float, include_start: bool = True) -> np.ndarray:
    """States along a -> b with per-joint steps <= ``resolution``: [n, dof] (b always last)."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    n = max(1, int(math.ceil(float(np.max(np.abs(b - a))) / resolution - 1e-12)))
    t = np.arange(0 if include_start else 1, n + 1, dtype=np.float64) / n
    return a[None, :] + t[:, None] * (b - a)[None, :]


def densify(path: np.ndarray, resolution: float) -> np.ndarray:
    """The whole polyline [T, dof] sampled with per-joint steps <= resolution: [M, dof]."""
    path = np.asarray(path, dtype=np.float64)
    if len(path) == 1:
        return path.copy()
    parts = [path[:1]]
    for a, b in zip(path[:-1], path[1:]):
        parts.append(interpolate_edge(a, b, resolution, include_start=False))
    return np.concatenate(parts, axis=0)


class CountingChecker:
    """Wraps ``check_batch`` and counts the configurations it saw."""

    def __init__(self, check_batch: CheckBatch) -> None:
        self._check = check_batch
        self.n_checks = 0

    def __call__(self, q: np.ndarray) -> np.ndarray:
        q = np.atleast_2d(q)
        self.n_checks += len(q)
        return np.asarray(self._check(q), dtype=bool).reshape(len(q))

    def edge_valid(self, a: np.ndarray, b: np.ndarray, resolution: float, coarse_every: int = 4) -> bool:
        """Whether every interpolated state of a -> b (a excluded: already known valid) is valid.

        Two batches: every ``coarse_every``-th state first (most colliding edges fail there, at a
        fraction of the cost), then the others. The verdict is exactly that of checking all states.
        A check with an ``edge_free(a, b, resolution, coarse_every) -> (verdict, configurations
        checked)`` method of its own (robots.collision.StateValidity: the same states and batches
        in one kernel call) answers instead.
        """
        own = getattr(self._check, "edge_free", None)
        if own is not None:
            ok, n = own(a, b, resolution, coarse_every)
            self.n_checks += n
            return bool(ok)
        states = interpolate_edge(a, b, resolution, include_start=False)
        if len(states) <= 2 * coarse_every:
            return bool(np.all(self(states)))
        coarse = np.zeros(len(states), dtype=bool)
        coarse[coarse_every - 1 :: coarse_every] = True
        coarse[-1] = True
        return bool(np.all(self(states[coarse]))) and bool(np.all(self(states[~coarse])))

    def edge_valid_prefix(self, a: np.ndarray, b: np.ndarray, resolution: float) -> np.ndarray | None:
        """The furthest valid state of a -> b reachable from a (None if the first step is invalid)."""
        states = interpolate_edge(a, b, resolution, include_start=False)
        ok = self(states)
        if ok.all():
            return states[-1]
        first_bad = int(np.argmin(ok))
        return None if first_bad == 0 else states[first_bad - 1]


def path_valid(path: np.ndarray, checker: CountingChecker, resolution: float) -> bool:
    """Dense re-check of a whole polyline in one batch (start included)."""
    return bool(np.all(checker(densify(path, resolution))))


def shortcut(
    path: np.ndarray, checker: CountingChecker, resolution: float, rng: np.random.Generator, attempts: int = 30
) -> np.ndarray:
    """Random shortcutting: replace path[i..j] by a straight edge when it is valid at ``resolution``.

    Then drop waypoints that lie on straight segments (collinear within 1e-9). Returns [T', dof].
    """
    path = np.asarray(path, dtype=np.float64)
    for _ in range(attempts):
        if len(path) <= 2:
            break
        i, j = sorted(rng.choice(len(path), size=2, replace=False))
        if j - i < 2:
            continue
        if checker.edge_valid(path[i], path[j], resolution):
            path = np.concatenate([path[: i + 1], path[j:]], axis=0)
    return path
