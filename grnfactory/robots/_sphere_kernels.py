"""numba kernels of the sphere collision checker (compiled on first use, cached on disk).

Shapes: frames [B,F,4,4]; per sphere: frame index [S], centre in that frame [S,3], radius [S];
per collision link: first sphere [L], sphere count [L], bounding-sphere centre in its frame [L,3],
radius [L], frame [L]; boxes: centre [N,3], rotation [N,3,3] (columns = box axes), half extents [N,3].
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def _sphere_box(cx, cy, cz, r, bc, bR, bh):
    dx = cx - bc[0]
    dy = cy - bc[1]
    dz = cz - bc[2]
    d2 = 0.0
    for a in range(3):
        t = dx * bR[0, a] + dy * bR[1, a] + dz * bR[2, a]
        h = bh[a]
        if t > h:
            d2 += (t - h) * (t - h)
        elif t < -h:
            d2 += (t + h) * (t + h)
    return d2 <= r * r


@njit(cache=True)
def check_spheres(frames, s_frame, s_local, s_rad, l_first, l_count, l_bc, l_br, l_frame,
                  allowed, box_c, box_R, box_h, pairs, out_obj, out_self):
    """Fill out_obj [B,N] (link spheres vs boxes, where allowed [L,N]) and out_self [B]
    (sphere pairs of the link pairs [P,2])."""
    B = frames.shape[0]
    S = s_frame.shape[0]
    L = l_first.shape[0]
    N = box_c.shape[0]
    W = np.empty((S, 3))
    LB = np.empty((L, 3))
    for b in range(B):
        for s in range(S):
            F = frames[b, s_frame[s]]
            x, y, z = s_local[s, 0], s_local[s, 1], s_local[s, 2]
            W[s, 0] = F[0, 0] * x + F[0, 1] * y + F[0, 2] * z + F[0, 3]
            W[s, 1] = F[1, 0] * x + F[1, 1] * y + F[1, 2] * z + F[1, 3]
            W[s, 2] = F[2, 0] * x + F[2, 1] * y + F[2, 2] * z + F[2, 3]
        for l in range(L):
            F = frames[b, l_frame[l]]
            x, y, z = l_bc[l, 0], l_bc[l, 1], l_bc[l, 2]
            LB[l, 0] = F[0, 0] * x + F[0, 1] * y + F[0, 2] * z + F[0, 3]
            LB[l, 1] = F[1, 0] * x + F[1, 1] * y + F[1, 2] * z + F[1, 3]
            LB[l, 2] = F[2, 0] * x + F[2, 1] * y + F[2, 2] * z + F[2, 3]
        for n in range(N):
            hit = False
            for l in range(L):
                if not allowed[l, n]:
                    continue
                if not _sphere_box(LB[l, 0], LB[l, 1], LB[l, 2], l_br[l], box_c[n], box_R[n], box_h[n]):
                    continue
                for s in range(l_first[l], l_first[l] + l_count[l]):
                    if _sphere_box(W[s, 0], W[s, 1], W[s, 2], s_rad[s], box_c[n], box_R[n], box_h[n]):
                        hit = True
                        break
                if hit:
                    break
            out_obj[b, n] = hit
        coll = False
        for p in range(pairs.shape[0]):
            i = pairs[p, 0]
            j = pairs[p, 1]
            dx = LB[i, 0] - LB[j, 0]
            dy = LB[i, 1] - LB[j, 1]
            dz = LB[i, 2] - LB[j, 2]
            rr = l_br[i] + l_br[j]
            if dx * dx + dy * dy + dz * dz > rr * rr:
                continue
            for s in range(l_first[i], l_first[i] + l_count[i]):
                for t in range(l_first[j], l_first[j] + l_count[j]):
                    dx = W[s, 0] - W[t, 0]
                    dy = W[s, 1] - W[t, 1]
                    dz = W[s, 2] - W[t, 2]
                    rr = s_rad[s] + s_rad[t]
                    if dx * dx + dy * dy + dz * dz <= rr * rr:
                        coll = True
                        break
                if coll:
                    break
            if coll:
                break
        out_self[b] = coll
