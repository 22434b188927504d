"""numba kernels of the collision checker (compiled on first use, cached on disk).

Two phases per (link, box) and per (link, link) pair:
1. spheres (conservative cover of the link's collision surface), with a per-link bounding sphere
   as broad phase;
2. if ``exact``: the collision triangles attached to each overlapping sphere, tested exactly with a
   separating-axis test (triangle vs box: 13 axes; triangle vs triangle: 17 axes incl. the
   coplanar ones). Touching counts as collision.

Shapes: frames [B,F,4,4]; per sphere: frame index [S], centre in that frame [S,3], radius [S],
first triangle [S], triangle count [S]; triangles [T,3,3] (vertices in the sphere's frame);
per collision link: first sphere [L], count [L], bounding-sphere centre in its frame [L,3], radius [L],
frame [L]; boxes: centre [N,3], rotation [N,3,3] (columns = box axes), half extents [N,3].
"""

from __future__ import annotations

import numpy as np
from numba import njit

_TOL = 1e-12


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
def _tri_box(V, bh, E, ax):
    """Triangle V [3,3] (box frame) vs the box [-bh, bh]: SAT over 13 axes (E, ax: buffers)."""
    for a in range(3):
        mn = min(V[0, a], V[1, a], V[2, a])
        mx = max(V[0, a], V[1, a], V[2, a])
        if mn > bh[a] + _TOL or mx < -bh[a] - _TOL:
            return False
    for i in range(3):
        for a in range(3):
            E[i, a] = V[(i + 1) % 3, a] - V[i, a]
    # triangle normal
    ax[0] = E[0, 1] * E[1, 2] - E[0, 2] * E[1, 1]
    ax[1] = E[0, 2] * E[1, 0] - E[0, 0] * E[1, 2]
    ax[2] = E[0, 0] * E[1, 1] - E[0, 1] * E[1, 0]
    if not _axis_overlap_tri_box(V, bh, ax):
        return False
    for i in range(3):
        # unit box axis e_a cross edge i
        ax[0], ax[1], ax[2] = 0.0, -E[i, 2], E[i, 1]
        if not _axis_overlap_tri_box(V, bh, ax):
            return False
        ax[0], ax[1], ax[2] = E[i, 2], 0.0, -E[i, 0]
        if not _axis_overlap_tri_box(V, bh, ax):
            return False
        ax[0], ax[1], ax[2] = -E[i, 1], E[i, 0], 0.0
        if not _axis_overlap_tri_box(V, bh, ax):
            return False
    return True


@njit(cache=True, inline="always")
def _axis_overlap_tri_box(V, bh, ax):
    n2 = ax[0] * ax[0] + ax[1] * ax[1] + ax[2] * ax[2]
    if n2 < 1e-24:
        return True
    p0 = V[0, 0] * ax[0] + V[0, 1] * ax[1] + V[0, 2] * ax[2]
    p1 = V[1, 0] * ax[0] + V[1, 1] * ax[1] + V[1, 2] * ax[2]
    p2 = V[2, 0] * ax[0] + V[2, 1] * ax[1] + V[2, 2] * ax[2]
    r = bh[0] * abs(ax[0]) + bh[1] * abs(ax[1]) + bh[2] * abs(ax[2])
    tol = _TOL * np.sqrt(n2)
    return not (min(p0, p1, p2) > r + tol or max(p0, p1, p2) < -r - tol)


@njit(cache=True, inline="always")
def _axis_overlap_tri_tri(A, B, ax):
    n2 = ax[0] * ax[0] + ax[1] * ax[1] + ax[2] * ax[2]
    if n2 < 1e-24:
        return True
    amin, amax, bmin, bmax = 1e300, -1e300, 1e300, -1e300
    for i in range(3):
        pa = A[i, 0] * ax[0] + A[i, 1] * ax[1] + A[i, 2] * ax[2]
        pb = B[i, 0] * ax[0] + B[i, 1] * ax[1] + B[i, 2] * ax[2]
        amin, amax = min(amin, pa), max(amax, pa)
        bmin, bmax = min(bmin, pb), max(bmax, pb)
    tol = _TOL * np.sqrt(n2)
    return not (amin > bmax + tol or bmin > amax + tol)


@njit(cache=True)
def _cross(a, b, out):
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@njit(cache=True)
def _tri_tri(A, B, EA, EB, nA, nB, ax):
    """Exact triangle-triangle overlap by SAT (2 normals, 9 edge crosses, 6 in-plane normals);
    EA, EB [3,3] and nA, nB, ax [3] are buffers."""
    for i in range(3):
        for a in range(3):
            EA[i, a] = A[(i + 1) % 3, a] - A[i, a]
            EB[i, a] = B[(i + 1) % 3, a] - B[i, a]
    _cross(EA[0], EA[1], nA)
    _cross(EB[0], EB[1], nB)
    if not _axis_overlap_tri_tri(A, B, nA) or not _axis_overlap_tri_tri(A, B, nB):
        return False
    for i in range(3):
        for j in range(3):
            _cross(EA[i], EB[j], ax)
            if not _axis_overlap_tri_tri(A, B, ax):
                return False
    for i in range(3):
        _cross(nA, EA[i], ax)
        if not _axis_overlap_tri_tri(A, B, ax):
            return False
        _cross(nB, EB[i], ax)
        if not _axis_overlap_tri_tri(A, B, ax):
            return False
    return True


@njit(cache=True, inline="always")
def _to_world(F, p, out):
    for a in range(3):
        out[a] = F[a, 0] * p[0] + F[a, 1] * p[1] + F[a, 2] * p[2] + F[a, 3]


@njit(cache=True)
def _sphere_tris_hit_box(F, tri, tc, tr, t0, tn, bc, bR, bh, V, w, E, ax):
    """Any triangle t0..t0+tn (frame F; centroid tc, bounding radius tr) touches the box?"""
    for t in range(t0, t0 + tn):
        _to_world(F, tc[t], w)
        if not _sphere_box(w[0], w[1], w[2], tr[t], bc, bR, bh):
            continue
        for i in range(3):
            _to_world(F, tri[t, i], w)
            for a in range(3):
                V[i, a] = (w[0] - bc[0]) * bR[0, a] + (w[1] - bc[1]) * bR[1, a] + (w[2] - bc[2]) * bR[2, a]
        if _tri_box(V, bh, E, ax):
            return True
    return False


@njit(cache=True)
def _sphere_tris_hit_tris(Fa, ta0, tan, ca, ra, Fb, tb0, tbn, cb, rb, tri, tc, tr, A, Bt, w, EA, EB, nA, nB, ax):
    """Any triangle of sphere a (centre ca, radius ra, world) touches one of sphere b's?"""
    nb = 0
    for t in range(tb0, tb0 + tbn):  # b's triangles that reach into sphere a
        _to_world(Fb, tc[t], w)
        d2 = (w[0] - ca[0]) ** 2 + (w[1] - ca[1]) ** 2 + (w[2] - ca[2]) ** 2
        if d2 > (tr[t] + ra) ** 2:
            continue
        for i in range(3):
            _to_world(Fb, tri[t, i], Bt[nb, i])
        nb += 1
    if nb == 0:
        return False
    for s in range(ta0, ta0 + tan):
        _to_world(Fa, tc[s], w)
        d2 = (w[0] - cb[0]) ** 2 + (w[1] - cb[1]) ** 2 + (w[2] - cb[2]) ** 2
        if d2 > (tr[s] + rb) ** 2:
            continue
        for i in range(3):
            _to_world(Fa, tri[s, i], A[i])
        for t in range(nb):
            if _tri_tri(A, Bt[t], EA, EB, nA, nB, ax):
                return True
    return False


@njit(cache=True)
def check_spheres(frames, s_frame, s_local, s_rad, s_tfirst, s_tcount, tri, tc, tr, l_first, l_count, l_bc, l_br,
                  l_frame, allowed, box_c, box_R, box_h, pairs, exact, out_obj, out_self):
    """Fill out_obj [B,N] (links vs boxes where allowed [L,N]) and out_self [B] (link pairs [P,2]).
    ``exact``: confirm sphere hits on the triangles (else the sphere result is returned)."""
    B = frames.shape[0]
    S = s_frame.shape[0]
    L = l_first.shape[0]
    N = box_c.shape[0]
    W = np.empty((S, 3))
    LB = np.empty((L, 3))
    V = np.empty((3, 3))
    E = np.empty((3, 3))
    E2 = np.empty((3, 3))
    w = np.empty(3)
    ax = np.empty(3)
    nA = np.empty(3)
    nB = np.empty(3)
    maxt = 1
    for s in range(S):
        maxt = max(maxt, s_tcount[s])
    Bt = np.empty((maxt, 3, 3))
    for b in range(B):
        for s in range(S):
            _to_world(frames[b, s_frame[s]], s_local[s], W[s])
        for l in range(L):
            _to_world(frames[b, l_frame[l]], l_bc[l], LB[l])
        for n in range(N):
            hit = False
            for l in range(L):
                if not allowed[l, n]:
                    continue
                if not _sphere_box(LB[l, 0], LB[l, 1], LB[l, 2], l_br[l], box_c[n], box_R[n], box_h[n]):
                    continue
                for s in range(l_first[l], l_first[l] + l_count[l]):
                    if _sphere_box(W[s, 0], W[s, 1], W[s, 2], s_rad[s], box_c[n], box_R[n], box_h[n]):
                        if not exact or _sphere_tris_hit_box(frames[b, s_frame[s]], tri, tc, tr, s_tfirst[s], s_tcount[s],
                                                             box_c[n], box_R[n], box_h[n], V, w, E, ax):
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
                        if not exact or _sphere_tris_hit_tris(frames[b, s_frame[s]], s_tfirst[s], s_tcount[s], W[s], s_rad[s],
                                                              frames[b, s_frame[t]], s_tfirst[t], s_tcount[t], W[t], s_rad[t],
                                                              tri, tc, tr, V, Bt, w, E, E2, nA, nB, ax):
                            coll = True
                            break
                if coll:
                    break
            if coll:
                break
        out_self[b] = coll
