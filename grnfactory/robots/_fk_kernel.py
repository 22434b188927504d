"""Numba forward kinematics of the planning joints: the moving frames of a batch of configurations
(grnfactory.robots.kinematics.KinematicTree.frames uses it; kept apart from the collision kernels)."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def fk_frames(q, prismatic, axes, offsets, parent, out):
    """Moving frames out [B, dof+1, 4, 4] (last = root identity) for q [B, dof]; joint k hangs
    from frame parent[k] (-1 = root) at offsets[k] [4,4], turning about / sliding along axes[k]."""
    B, D = q.shape
    M = np.empty((4, 4))
    P = np.empty((4, 4))
    for b in range(B):
        for i in range(4):
            for j in range(4):
                out[b, D, i, j] = 1.0 if i == j else 0.0
        for k in range(D):
            x, y, z = axes[k, 0], axes[k, 1], axes[k, 2]
            v = q[b, k]
            for i in range(4):
                for j in range(4):
                    M[i, j] = 1.0 if i == j else 0.0
            if prismatic[k]:
                M[0, 3], M[1, 3], M[2, 3] = x * v, y * v, z * v
            else:
                c, s = np.cos(v), np.sin(v)
                C = 1.0 - c
                M[0, 0], M[0, 1], M[0, 2] = c + x * x * C, x * y * C - z * s, x * z * C + y * s
                M[1, 0], M[1, 1], M[1, 2] = y * x * C + z * s, c + y * y * C, y * z * C - x * s
                M[2, 0], M[2, 1], M[2, 2] = z * x * C - y * s, z * y * C + x * s, c + z * z * C
            pf = parent[k] if parent[k] >= 0 else D
            # P = offsets[k] @ M ; out[b, k] = out[b, pf] @ P
            for i in range(4):
                for j in range(4):
                    acc = 0.0
                    for m in range(4):
                        acc += offsets[k, i, m] * M[m, j]
                    P[i, j] = acc
            for i in range(4):
                for j in range(4):
                    acc = 0.0
                    for m in range(4):
                        acc += out[b, pf, i, m] * P[m, j]
                    out[b, k, i, j] = acc
