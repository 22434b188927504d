"""numba kernels over sets of joint configurations (the straight-path search's layer work,
annotate.straight): max-norm distances and each target's nearest admissible source.

Both compute exactly what their numpy expressions (given in each docstring) compute: max, min,
abs and subtraction round identically, and ties go to the lowest index as ``np.argmin``'s do.
Tested against those expressions in tests/test_robots_joint_kernels.py.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def max_abs_diff(a, b):
    """[Ka, Kb] = ``np.max(np.abs(a[:, None, :] - b[None, :, :]), axis=2)`` for a [Ka, n], b [Kb, n]."""
    ka, n = a.shape
    kb = b.shape[0]
    out = np.empty((ka, kb))
    for i in range(ka):
        for j in range(kb):
            m = 0.0
            for d in range(n):
                v = abs(a[i, d] - b[j, d])
                if v > m:
                    m = v
            out[i, j] = m
    return out


@njit(cache=True)
def near_any(a, b, thr):
    """[Kb] bool = ``(np.max(np.abs(a[:, None, :] - b[None, :, :]), axis=2) <= thr).any(axis=0)``
    for a [Ka, n], b [Kb, n]: some row of a within max-norm ``thr`` of each row of b (a row of a
    is given up at its first coordinate farther than thr, b's row at its first near a)."""
    ka, n = a.shape
    kb = b.shape[0]
    out = np.zeros(kb, dtype=np.bool_)
    for j in range(kb):
        for i in range(ka):
            near = True
            for d in range(n):
                if abs(a[i, d] - b[j, d]) > thr:
                    near = False
                    break
            if near:
                out[j] = True
                break
    return out


@njit(cache=True)
def nearest_max_abs_diff(a, b):
    """[Ka] = ``np.abs(a[:, None, :] - b[None]).max(axis=2).min(axis=1)`` (Kb >= 1)."""
    ka, n = a.shape
    kb = b.shape[0]
    out = np.empty(ka)
    for i in range(ka):
        best = np.inf
        for j in range(kb):
            m = 0.0
            for d in range(n):
                v = abs(a[i, d] - b[j, d])
                if v > m:
                    m = v
                    if m >= best:  # this j cannot lower the minimum
                        break
            if m < best:
                best = m
        out[i] = best
    return out


@njit(cache=True)
def nearest_sources(jump, near, nf, na, free_r):
    """(src [Kb], tgt [T]): the numpy round of annotate.straight's layer advance,

        cand = near & ~nf[None, :] & (free_r[:, None] | ~na[None, :])
        j1 = np.where(cand, jump, np.inf); src = np.argmin(j1, axis=0)
        tgt = np.flatnonzero(np.isfinite(j1[src, np.arange(Kb)]))

    for jump [Ka, Kb] (finite), near [Ka, Kb], nf / na [Kb], free_r [Ka] (bool)."""
    ka, kb = jump.shape
    src = np.zeros(kb, dtype=np.int64)
    ok = np.zeros(kb, dtype=np.bool_)
    for j in range(kb):
        if nf[j]:
            continue
        best = np.inf
        for i in range(ka):
            if not near[i, j]:
                continue
            if not free_r[i] and na[j]:
                continue
            if jump[i, j] < best:
                best = jump[i, j]
                src[j] = i
        ok[j] = best < np.inf
    return src, np.flatnonzero(ok)
