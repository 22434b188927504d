"""numba kernels of the collision checker (compiled on first use, cached on disk).

Two phases per (link, box) and per (link, link) pair:
1. spheres (conservative cover of the link's collision surface), with a per-link bounding sphere
   as broad phase;
2. if ``exact``: the collision triangles attached to each overlapping sphere, tested exactly with a
   separating-axis test (triangle vs box: 13 axes; triangle vs triangle: 17 axes incl. the
   coplanar ones). Touching counts as collision. Self-collision narrow phase: only triangles that
   really reach into an overlapping sphere of the other link (exact triangle-point distance) are
   gathered -- a contact point lies in a sphere of each link, so nothing that could touch is
   dropped -- and pairs are rejected by padded bounding boxes before the SAT.
3. ``first_hit``: for the bare verdict, a configuration stops at its first colliding object.

Shapes: frames [B,F,4,4]; per sphere: frame index [S], centre in that frame [S,3], radius [S],
first triangle [S], triangle count [S]; triangles [T,3,3] (vertices in the sphere's frame);
per collision link: first sphere [L], count [L], bounding-sphere centre in its frame [L,3], radius [L],
frame [L]; boxes: centre [N,3], rotation [N,3,3] (columns = box axes), half extents [N,3].
"""

from __future__ import annotations

import numpy as np
from numba import njit

_TOL = 1e-12
_AABB_PAD = 1e-9  # m: bounding-box rejections leave pairs closer than this to the exact SAT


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


@njit(cache=True, inline="always")
def _sphere_box_d2(cx, cy, cz, bc, bR, bh):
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
    return d2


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
def _sphere_tris_hit_box(F, tri, tc, tr, tid, stamp, cur, t0, tn, bc, bR, bh, V, w, E, ax, Rl):
    """Any triangle t0..t0+tn (frame F; centroid tc, bounding radius tr) touches the box?
    Triangles already tested for this (link, box) -- stamp[tid] == cur -- are skipped.
    The box is brought into the triangles' moving frame once (centre w, axes Rl [3,3] as columns),
    so each triangle is tested without a transform to the world."""
    dx, dy, dz = bc[0] - F[0, 3], bc[1] - F[1, 3], bc[2] - F[2, 3]
    for a in range(3):
        w[a] = F[0, a] * dx + F[1, a] * dy + F[2, a] * dz
        for c in range(3):
            Rl[a, c] = F[0, a] * bR[0, c] + F[1, a] * bR[1, c] + F[2, a] * bR[2, c]
    for t in range(t0, t0 + tn):
        g = tid[t]
        if stamp[g] == cur:
            continue
        stamp[g] = cur
        if not _sphere_box(tc[t, 0], tc[t, 1], tc[t, 2], tr[t], w, Rl, bh):
            continue
        for i in range(3):
            ex, ey, ez = tri[t, i, 0] - w[0], tri[t, i, 1] - w[1], tri[t, i, 2] - w[2]
            for a in range(3):
                V[i, a] = ex * Rl[0, a] + ey * Rl[1, a] + ez * Rl[2, a]
        if _tri_box(V, bh, E, ax):
            return True
    return False


@njit(cache=True)
def _gather(F, tri, tc, tr, tid, stamp, cur, t0, tn, c, r, G, GC, GR, n, w, wstamp, wcur, WC):
    """Append to G (world vertices), GC (world centroids), GR the not yet gathered triangles
    t0..t0+tn that reach into the ball (c, r) (world); returns the new count. The tests run in the
    triangles' own moving frame F (distances are rigid-invariant): the ball centre is brought
    there once, and only accepted triangles are transformed to the world.
    (wstamp, wcur, WC are unused; kept for the call signature.)"""
    # ball centre in the moving frame: R^T (c - t)
    dx, dy, dz = c[0] - F[0, 3], c[1] - F[1, 3], c[2] - F[2, 3]
    lx = F[0, 0] * dx + F[1, 0] * dy + F[2, 0] * dz
    ly = F[0, 1] * dx + F[1, 1] * dy + F[2, 1] * dz
    lz = F[0, 2] * dx + F[1, 2] * dy + F[2, 2] * dz
    w[0], w[1], w[2] = lx, ly, lz
    rr_exact = r * r * (1.0 + 1e-9) + 1e-18
    for t in range(t0, t0 + tn):
        g = tid[t]
        if stamp[g] == cur:
            continue
        d2 = (tc[t, 0] - lx) ** 2 + (tc[t, 1] - ly) ** 2 + (tc[t, 2] - lz) ** 2
        if d2 > (tr[t] + r + 1e-9) ** 2:
            continue
        # exact: a triangle that does not reach into the ball cannot touch the other link's surface
        # there (a contact point lies in a sphere of each link); not stamped, another ball may take it
        if _tri_point_d2(tri[t], w) > rr_exact:
            continue
        stamp[g] = cur
        for i in range(3):
            _to_world(F, tri[t, i], G[n, i])
        _to_world(F, tc[t], GC[n])
        GR[n] = tr[t]
        n += 1
    return n


@njit(cache=True, inline="always")
def _tri_point_d2(T, p):
    """Squared distance from point p [3] to triangle T [3,3] (closest point, Ericson 5.1.5)."""
    abx, aby, abz = T[1, 0] - T[0, 0], T[1, 1] - T[0, 1], T[1, 2] - T[0, 2]
    acx, acy, acz = T[2, 0] - T[0, 0], T[2, 1] - T[0, 1], T[2, 2] - T[0, 2]
    apx, apy, apz = p[0] - T[0, 0], p[1] - T[0, 1], p[2] - T[0, 2]
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:
        qx, qy, qz = T[0, 0], T[0, 1], T[0, 2]
    else:
        bpx, bpy, bpz = p[0] - T[1, 0], p[1] - T[1, 1], p[2] - T[1, 2]
        d3 = abx * bpx + aby * bpy + abz * bpz
        d4 = acx * bpx + acy * bpy + acz * bpz
        cpx, cpy, cpz = p[0] - T[2, 0], p[1] - T[2, 1], p[2] - T[2, 2]
        d5 = abx * cpx + aby * cpy + abz * cpz
        d6 = acx * cpx + acy * cpy + acz * cpz
        vc = d1 * d4 - d3 * d2
        vb = d5 * d2 - d1 * d6
        va = d3 * d6 - d5 * d4
        if d3 >= 0.0 and d4 <= d3:
            qx, qy, qz = T[1, 0], T[1, 1], T[1, 2]
        elif d6 >= 0.0 and d5 <= d6:
            qx, qy, qz = T[2, 0], T[2, 1], T[2, 2]
        elif vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
            v = d1 / (d1 - d3)
            qx, qy, qz = T[0, 0] + v * abx, T[0, 1] + v * aby, T[0, 2] + v * abz
        elif vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
            v = d2 / (d2 - d6)
            qx, qy, qz = T[0, 0] + v * acx, T[0, 1] + v * acy, T[0, 2] + v * acz
        elif va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
            v = (d4 - d3) / ((d4 - d3) + (d5 - d6))
            qx, qy, qz = (
                T[1, 0] + v * (T[2, 0] - T[1, 0]),
                T[1, 1] + v * (T[2, 1] - T[1, 1]),
                T[1, 2] + v * (T[2, 2] - T[1, 2]),
            )
        else:
            den = va + vb + vc
            if den <= 0.0:  # degenerate triangle: fall back to its nearest vertex (conservative below)
                return 0.0
            v = vb / den
            u = vc / den
            qx, qy, qz = T[0, 0] + abx * v + acx * u, T[0, 1] + aby * v + acy * u, T[0, 2] + abz * v + acz * u
    return (p[0] - qx) ** 2 + (p[1] - qy) ** 2 + (p[2] - qz) ** 2


@njit(cache=True)
def _sets_touch(GA, GC, GR, na, GB, HC, HR, nb, E, E2, nA, nB, ax):
    """Any triangle of GA[:na] touches one of GB[:nb] (bounding-sphere prefilter, then SAT)?"""
    return _sets_touch_r(GA, GC, GR, 0, na, GB, HC, HR, 0, nb, E, E2, nA, nB, ax)


@njit(cache=True, inline="always")
def _tri_outside(T, lo, hi):
    """Triangle T [3,3] lies clearly outside the box [lo, hi] (padded by _AABB_PAD)?"""
    for a in range(3):
        if min(T[0, a], T[1, a], T[2, a]) > hi[a] + _AABB_PAD or max(T[0, a], T[1, a], T[2, a]) < lo[a] - _AABB_PAD:
            return True
    return False


@njit(cache=True)
def _set_box(G, i0, i1, lo, hi):
    for a in range(3):
        lo[a] = 1e300
        hi[a] = -1e300
    for v in range(i0, i1):
        for i in range(3):
            for a in range(3):
                x = G[v, i, a]
                if x < lo[a]:
                    lo[a] = x
                if x > hi[a]:
                    hi[a] = x


@njit(cache=True)
def _sets_touch_r(GA, GC, GR, a0, a1, GB, HC, HR, b0, b1, E, E2, nA, nB, ax):
    """Any triangle of GA[a0:a1] touches one of GB[b0:b1]? Rejections before the exact SAT: each
    set's triangles against the other set's bounding box, then bounding spheres and boxes per
    pair; boxes are padded by _AABB_PAD so that only clearly separated pairs skip the SAT."""
    if a1 <= a0 or b1 <= b0:
        return False
    lo = np.empty(3)
    hi = np.empty(3)
    _set_box(GA, a0, a1, lo, hi)
    keep_b = np.empty(b1 - b0, dtype=np.int64)
    nbk = 0
    for v in range(b0, b1):
        if not _tri_outside(GB[v], lo, hi):
            keep_b[nbk] = v
            nbk += 1
    if nbk == 0:
        return False
    for a in range(3):
        lo[a] = 1e300
        hi[a] = -1e300
    for k in range(nbk):
        v = keep_b[k]
        for i in range(3):
            for a in range(3):
                x = GB[v, i, a]
                if x < lo[a]:
                    lo[a] = x
                if x > hi[a]:
                    hi[a] = x
    for u in range(a0, a1):
        if _tri_outside(GA[u], lo, hi):
            continue
        for k in range(nbk):
            v = keep_b[k]
            dx = GC[u, 0] - HC[v, 0]
            dy = GC[u, 1] - HC[v, 1]
            dz = GC[u, 2] - HC[v, 2]
            rr = GR[u] + HR[v]
            if dx * dx + dy * dy + dz * dz > rr * rr:
                continue
            sep = False
            for a in range(3):
                if (
                    min(GA[u, 0, a], GA[u, 1, a], GA[u, 2, a]) > max(GB[v, 0, a], GB[v, 1, a], GB[v, 2, a]) + _AABB_PAD
                    or max(GA[u, 0, a], GA[u, 1, a], GA[u, 2, a])
                    < min(GB[v, 0, a], GB[v, 1, a], GB[v, 2, a]) - _AABB_PAD
                ):
                    sep = True
                    break
            if sep:
                continue
            if _tri_tri(GA[u], GB[v], E, E2, nA, nB, ax):
                return True
    return False


@njit(cache=True, inline="always")
def _to_local(F, p, out):
    """out = F^-1 p (F rigid [4,4], p a world point [3])."""
    dx = p[0] - F[0, 3]
    dy = p[1] - F[1, 3]
    dz = p[2] - F[2, 3]
    out[0] = F[0, 0] * dx + F[1, 0] * dy + F[2, 0] * dz
    out[1] = F[0, 1] * dx + F[1, 1] * dy + F[2, 1] * dz
    out[2] = F[0, 2] * dx + F[1, 2] * dy + F[2, 2] * dz


@njit(cache=True)
def _ball_aabb(c, r, lo, hi):
    """Ball (c, r) reaches the box [lo, hi] (padded by _AABB_PAD)?"""
    d2 = 0.0
    for a in range(3):
        if c[a] < lo[a] - _AABB_PAD:
            d2 += (lo[a] - _AABB_PAD - c[a]) ** 2
        elif c[a] > hi[a] + _AABB_PAD:
            d2 += (c[a] - hi[a] - _AABB_PAD) ** 2
    return d2 <= r * r * (1.0 + 1e-9) + 1e-18


@njit(cache=True)
def _link_world(F, s_local, s0, ns, W):
    """W[s0:s0+ns] = world centres of one link's spheres (all in the moving frame F)."""
    for s in range(s0, s0 + ns):
        _to_world(F, s_local[s], W[s])


@njit(cache=True)
def _seg_seg_d2(p1, q1, p2, q2):
    """Squared distance between segments p1q1 and p2q2 (closest points, clamped parameters)."""
    d1x, d1y, d1z = q1[0] - p1[0], q1[1] - p1[1], q1[2] - p1[2]
    d2x, d2y, d2z = q2[0] - p2[0], q2[1] - p2[1], q2[2] - p2[2]
    rx, ry, rz = p1[0] - p2[0], p1[1] - p2[1], p1[2] - p2[2]
    a = d1x * d1x + d1y * d1y + d1z * d1z
    e = d2x * d2x + d2y * d2y + d2z * d2z
    f = d2x * rx + d2y * ry + d2z * rz
    eps = 1e-18
    if a <= eps and e <= eps:
        return rx * rx + ry * ry + rz * rz
    if a <= eps:
        s = 0.0
        t = min(max(f / e, 0.0), 1.0)
    else:
        c = d1x * rx + d1y * ry + d1z * rz
        if e <= eps:
            t = 0.0
            s = min(max(-c / a, 0.0), 1.0)
        else:
            b = d1x * d2x + d1y * d2y + d1z * d2z
            den = a * e - b * b
            s = min(max((b * f - c * e) / den, 0.0), 1.0) if den > eps else 0.0
            t = (b * s + f) / e
            if t < 0.0:
                t = 0.0
                s = min(max(-c / a, 0.0), 1.0)
            elif t > 1.0:
                t = 1.0
                s = min(max((b - c) / a, 0.0), 1.0)
    dx = rx + d1x * s - d2x * t
    dy = ry + d1y * s - d2y * t
    dz = rz + d1z * s - d2z * t
    return dx * dx + dy * dy + dz * dz


@njit(cache=True)
def _tri_tri_within(A, B, pad, EA, EB, nA, nB, ax):
    """Triangles A, B [3,3] are within distance ``pad`` (they intersect, or a vertex-triangle or an
    edge-edge distance is <= pad: the distance of disjoint triangles is one of these)."""
    p2 = pad * pad * (1.0 + 1e-9) + 1e-18
    for i in range(3):
        if _tri_point_d2(B, A[i]) <= p2 or _tri_point_d2(A, B[i]) <= p2:
            return True
    for i in range(3):
        for j in range(3):
            if _seg_seg_d2(A[i], A[(i + 1) % 3], B[j], B[(j + 1) % 3]) <= p2:
                return True
    return _tri_tri(A, B, EA, EB, nA, nB, ax)


@njit(cache=True)
def _sets_near(GA, GC, GR, na, GB, HC, HR, nb, pad, EA, EB, nA, nB, ax):
    """Some triangle of GA[:na] (world; centroids GC, bounding radii GR) lies within ``pad`` of some
    triangle of GB[:nb] (bounding-ball prefilter, then the exact triangle distance)? First each
    set's triangles against the other set's bounding box grown by the pad (a triangle farther than
    that along one axis is farther than the pad from all of them), then a bounding-box test per
    pair; every growth has a margin over the rounding of _tri_tri_within, so the answer is the
    one of the full double loop)."""
    if na == 0 or nb == 0:
        return False
    grow = pad * (1.0 + 1e-6) + _AABB_PAD
    lo = np.empty(3)
    hi = np.empty(3)
    all_b = np.arange(nb)
    keep_a = np.empty(na, dtype=np.int64)
    keep_b = np.empty(nb, dtype=np.int64)
    _grown_box(GB, all_b, nb, grow, lo, hi)
    nak = _not_outside(GA, np.arange(na), na, lo, hi, keep_a)
    if nak == 0:
        return False
    _grown_box(GA, keep_a, nak, grow, lo, hi)
    nbk = _not_outside(GB, all_b, nb, lo, hi, keep_b)
    if nbk == 0:
        return False
    for ka in range(nak):
        a = keep_a[ka]
        for kb in range(nbk):
            c = keep_b[kb]
            rr = GR[a] + HR[c] + pad
            dx = GC[a, 0] - HC[c, 0]
            dy = GC[a, 1] - HC[c, 1]
            dz = GC[a, 2] - HC[c, 2]
            if dx * dx + dy * dy + dz * dz > rr * rr:
                continue
            if _tris_apart(GA[a], GB[c], grow):
                continue
            if _tri_tri_within(GA[a], GB[c], pad, EA, EB, nA, nB, ax):
                return True
    return False


@njit(cache=True, inline="always")
def _grown_box(G, idx, n, grow, lo, hi):
    """[lo, hi]: the bounding box of the triangles G[idx[:n]] grown by ``grow`` on every side."""
    for d in range(3):
        lo[d] = 1e300
        hi[d] = -1e300
    for k in range(n):
        for i in range(3):
            for d in range(3):
                x = G[idx[k], i, d]
                lo[d] = min(lo[d], x)
                hi[d] = max(hi[d], x)
    for d in range(3):
        lo[d] -= grow
        hi[d] += grow


@njit(cache=True, inline="always")
def _not_outside(G, idx, n, lo, hi, keep):
    """keep[:count] = the rows of idx[:n] whose triangle G[row] is not clearly outside [lo, hi];
    returns count."""
    count = 0
    for k in range(n):
        if not _tri_outside(G[idx[k]], lo, hi):
            keep[count] = idx[k]
            count += 1
    return count


@njit(cache=True, inline="always")
def _tris_apart(A, B, grow):
    """Triangles A, B [3,3] are farther apart than ``grow`` along some coordinate axis (their
    bounding boxes, one grown by ``grow``, do not overlap)."""
    for d in range(3):
        if min(A[0, d], A[1, d], A[2, d]) > max(B[0, d], B[1, d], B[2, d]) + grow:
            return True
        if max(A[0, d], A[1, d], A[2, d]) < min(B[0, d], B[1, d], B[2, d]) - grow:
            return True
    return False


@njit(cache=True)
def check_spheres(
    frames,
    s_frame,
    s_local,
    s_rad,
    s_tfirst,
    s_tcount,
    tri,
    tc,
    tr,
    tid,
    l_first,
    l_count,
    l_bc,
    l_br,
    l_frame,
    allowed,
    box_c,
    box_R,
    box_h,
    pairs,
    s_lo,
    s_hi,
    exact,
    out_obj,
    out_self,
    first_hit,
    pad,
    pad_pair,
):
    """Fill out_obj [B,N] (links vs boxes where allowed [L,N]) and out_self [B] (link pairs [P,2]).
    ``exact``: confirm sphere hits on the triangles (else the sphere result is returned).
    ``s_lo``, ``s_hi`` [S,3] (used with ``exact``; pass [0,3] arrays to skip): bounding box of each sphere's triangles in its moving
    frame; a self-collision sphere pair (s, t) goes to the triangle phase only if ball t reaches
    box s and ball s reaches box t (a contact point lies in a ball and a box of each link).
    ``first_hit``: only the verdict "any collision" is wanted: a configuration stops at its first
    colliding object (later objects and the self-collision phase are left False).
    ``pad`` [B,L] (m; pass a [0,L] array for none): a swept-volume bound per configuration and link
    (robots.certify). Link l's spheres are grown by pad[b,l] and its triangles are tested against the
    boxes grown by pad[b,l] along each box axis (box + cube contains box + ball), so a free verdict
    means every point within pad of the link's geometry is free. ``pad_pair`` [B,P] (with ``pad``):
    the same for the self-collision pairs (a bound on how much their distance can shrink). A pair with a
    positive pad gathers the triangles of each link within the grown spheres of the other and is a
    collision when two of them come within the pad (exact triangle distance).
    With no pad every verdict is bit-identical to the unpadded kernel."""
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
    Rl = np.empty((3, 3))
    box_r = np.empty(N)  # circumscribed radius of each box (+ a margin: it only rejects)
    for n in range(N):
        box_r[n] = np.sqrt(box_h[n, 0] ** 2 + box_h[n, 1] ** 2 + box_h[n, 2] ** 2) * (1.0 + 1e-9) + 1e-9
    maxt = 1
    for s in range(S):
        maxt = max(maxt, s_tcount[s])
    np.empty((maxt, 3, 3))
    ntid = 1
    for t in range(tid.shape[0]):
        ntid = max(ntid, tid[t] + 1)
    stamp = np.zeros(ntid, dtype=np.int64)
    wstamp = np.zeros(ntid, dtype=np.int64)  # world centroid cache, valid when == config index + 1
    WC = np.empty((ntid, 3))
    cur = 0
    maxs = 1
    for l in range(L):
        maxs = max(maxs, l_count[l])
    hit_s = np.empty(maxs, dtype=np.int64)
    hit_p = np.empty(maxs)
    maxl = 1
    for l in range(L):
        n_l = 0
        for s in range(l_first[l], l_first[l] + l_count[l]):
            n_l += s_tcount[s]
        maxl = max(maxl, n_l)
    GA = np.empty((maxl, 3, 3))
    GB = np.empty((maxl, 3, 3))
    GC = np.empty((maxl, 3))
    HC = np.empty((maxl, 3))
    GR = np.empty(maxl)
    HR = np.empty(maxl)
    PS = np.empty(maxs * maxs, dtype=np.int64)
    PT = np.empty(maxs * maxs, dtype=np.int64)
    PP = np.empty(maxs * maxs)
    use_box = exact and s_lo.shape[0] == S
    has_pad = pad.shape[0] == B and B > 0
    hp = np.empty(3)
    PI = np.empty((maxs, 3))  # link i's sphere centres in link j's moving frame
    PJ = np.empty((maxs, 3))  # link j's sphere centres in link i's moving frame
    LW = np.zeros(L, dtype=np.int64)
    PIst = np.zeros(maxs, dtype=np.int64)  # PI[k] valid when PIst[k] == pst (filled on demand)
    PJst = np.zeros(maxs, dtype=np.int64)
    pst = 0
    for b in range(B):
        # sphere centres W are brought to the world per link when first needed (LW[l] == b + 1):
        # most links are far from every box and every other link
        for l in range(L):
            _to_world(frames[b, l_frame[l]], l_bc[l], LB[l])
        decided = False
        for n in range(N):
            hit = False
            for l in range(L):
                if not allowed[l, n]:
                    continue
                pl = pad[b, l] if has_pad else 0.0
                # ball-ball rejection (the box's circumscribed ball) before the exact ball-box test
                dx = LB[l, 0] - box_c[n, 0]
                dy = LB[l, 1] - box_c[n, 1]
                dz = LB[l, 2] - box_c[n, 2]
                rr = l_br[l] + box_r[n] + pl
                if dx * dx + dy * dy + dz * dz > rr * rr:
                    continue
                if not _sphere_box(LB[l, 0], LB[l, 1], LB[l, 2], l_br[l] + pl, box_c[n], box_R[n], box_h[n]):
                    continue
                if LW[l] != b + 1:
                    _link_world(frames[b, l_frame[l]], s_local, l_first[l], l_count[l], W)
                    LW[l] = b + 1
                # spheres of link l touching box n, deepest first (likeliest to hold a real contact)
                nh = 0
                for s in range(l_first[l], l_first[l] + l_count[l]):
                    d2 = _sphere_box_d2(W[s, 0], W[s, 1], W[s, 2], box_c[n], box_R[n], box_h[n])
                    rs = s_rad[s] + pl
                    if d2 <= rs * rs:
                        pen = rs - np.sqrt(d2)
                        i = nh
                        while i > 0 and hit_p[i - 1] < pen:
                            hit_p[i] = hit_p[i - 1]
                            hit_s[i] = hit_s[i - 1]
                            i -= 1
                        hit_p[i] = pen
                        hit_s[i] = s
                        nh += 1
                if nh == 0:
                    continue
                if not exact:
                    hit = True
                    break
                cur += 1
                bh_n = box_h[n]
                if pl > 0.0:
                    for a in range(3):
                        hp[a] = box_h[n, a] + pl
                    bh_n = hp
                for i in range(nh):
                    s = hit_s[i]
                    if _sphere_tris_hit_box(
                        frames[b, s_frame[s]],
                        tri,
                        tc,
                        tr,
                        tid,
                        stamp,
                        cur,
                        s_tfirst[s],
                        s_tcount[s],
                        box_c[n],
                        box_R[n],
                        bh_n,
                        V,
                        w,
                        E,
                        ax,
                        Rl,
                    ):
                        hit = True
                        break
                if hit:
                    break
            out_obj[b, n] = hit
            if hit and first_hit:
                decided = True
                break
        if decided:
            continue
        coll = False
        for p in range(pairs.shape[0]):
            i = pairs[p, 0]
            j = pairs[p, 1]
            pij = pad_pair[b, p] if has_pad else 0.0
            dx = LB[i, 0] - LB[j, 0]
            dy = LB[i, 1] - LB[j, 1]
            dz = LB[i, 2] - LB[j, 2]
            rr = l_br[i] + l_br[j] + pij
            if dx * dx + dy * dy + dz * dz > rr * rr:
                continue
            if LW[i] != b + 1:
                _link_world(frames[b, l_frame[i]], s_local, l_first[i], l_count[i], W)
                LW[i] = b + 1
            if LW[j] != b + 1:
                _link_world(frames[b, l_frame[j]], s_local, l_first[j], l_count[j], W)
                LW[j] = b + 1
            # overlapping sphere pairs (a sphere of i is first tested against j's bounding sphere)
            pst += 1  # a new link pair: PI, PJ entries are filled when first needed
            npair = 0
            for s in range(l_first[i], l_first[i] + l_count[i]):
                dx = W[s, 0] - LB[j, 0]
                dy = W[s, 1] - LB[j, 1]
                dz = W[s, 2] - LB[j, 2]
                rr = s_rad[s] + l_br[j] + pij
                if dx * dx + dy * dy + dz * dz > rr * rr:
                    continue
                for t in range(l_first[j], l_first[j] + l_count[j]):
                    dx = W[s, 0] - W[t, 0]
                    dy = W[s, 1] - W[t, 1]
                    dz = W[s, 2] - W[t, 2]
                    rr = s_rad[s] + s_rad[t] + pij
                    d2 = dx * dx + dy * dy + dz * dz
                    if d2 <= rr * rr:
                        if use_box:
                            kt = t - l_first[j]
                            if PJst[kt] != pst:
                                _to_local(frames[b, l_frame[i]], W[t], PJ[kt])
                                PJst[kt] = pst
                            if not _ball_aabb(PJ[kt], s_rad[t] + pij, s_lo[s], s_hi[s]):
                                continue
                            ks = s - l_first[i]
                            if PIst[ks] != pst:
                                _to_local(frames[b, l_frame[j]], W[s], PI[ks])
                                PIst[ks] = pst
                            if not _ball_aabb(PI[ks], s_rad[s] + pij, s_lo[t], s_hi[t]):
                                continue
                        if npair < PS.shape[0]:
                            PS[npair] = s
                            PT[npair] = t
                            PP[npair] = rr - np.sqrt(d2)
                        npair += 1
                        if not exact:
                            break
                if npair > 0 and not exact:
                    break
            if npair == 0:
                continue
            if not exact:
                coll = True
                break
            if npair > PS.shape[0]:  # buffer overflow (never expected): conservative answer
                coll = True
                break
            if pij > 0.0:
                # padded: every triangle of either link within pij of an overlapping sphere of the
                # other; the pair may touch only if two of them have bounding balls within pij
                cur += 1
                na = 0
                nb = 0
                for u in range(npair):
                    s_, t_ = PS[u], PT[u]
                    na = _gather(
                        frames[b, s_frame[s_]], tri, tc, tr, tid, stamp, cur, s_tfirst[s_], s_tcount[s_],
                        W[t_], s_rad[t_] + pij, GA, GC, GR, na, w, wstamp, b + 1, WC,
                    )  # fmt: skip
                    nb = _gather(
                        frames[b, s_frame[t_]], tri, tc, tr, tid, stamp, cur, s_tfirst[t_], s_tcount[t_],
                        W[s_], s_rad[s_] + pij, GB, HC, HR, nb, w, wstamp, b + 1, WC,
                    )  # fmt: skip
                if _sets_near(GA, GC, GR, na, GB, HC, HR, nb, pij, E, E2, nA, nB, ax):
                    coll = True
                    break
                continue
            # 1) the most deeply overlapping sphere pair first: a real contact is most likely there
            k = 0
            for u in range(1, npair):
                if PP[u] > PP[k]:
                    k = u
            bs, bt = PS[k], PT[k]
            cur += 1
            na = _gather(
                frames[b, s_frame[bs]],
                tri,
                tc,
                tr,
                tid,
                stamp,
                cur,
                s_tfirst[bs],
                s_tcount[bs],
                W[bt],
                s_rad[bt],
                GA,
                GC,
                GR,
                0,
                w,
                wstamp,
                b + 1,
                WC,
            )
            nb = _gather(
                frames[b, s_frame[bt]],
                tri,
                tc,
                tr,
                tid,
                stamp,
                cur,
                s_tfirst[bt],
                s_tcount[bt],
                W[bs],
                s_rad[bs],
                GB,
                HC,
                HR,
                0,
                w,
                wstamp,
                b + 1,
                WC,
            )
            if _sets_touch(GA, GC, GR, na, GB, HC, HR, nb, E, E2, nA, nB, ax):
                coll = True
                break
            if npair == 1:
                continue
            # 2) gather, once each, the further triangles of link i (resp. j) reaching into an
            # overlapping sphere of the other link (same stamp: step 1's stay gathered), then test
            # only the pairs step 1 did not: new A x all B, and step-1 A x new B
            na1, nb1 = na, nb
            for u in range(npair):
                if u == k:
                    continue
                s_, t_ = PS[u], PT[u]
                na = _gather(
                    frames[b, s_frame[s_]],
                    tri,
                    tc,
                    tr,
                    tid,
                    stamp,
                    cur,
                    s_tfirst[s_],
                    s_tcount[s_],
                    W[t_],
                    s_rad[t_],
                    GA,
                    GC,
                    GR,
                    na,
                    w,
                    wstamp,
                    b + 1,
                    WC,
                )
                nb = _gather(
                    frames[b, s_frame[t_]],
                    tri,
                    tc,
                    tr,
                    tid,
                    stamp,
                    cur,
                    s_tfirst[t_],
                    s_tcount[t_],
                    W[s_],
                    s_rad[s_],
                    GB,
                    HC,
                    HR,
                    nb,
                    w,
                    wstamp,
                    b + 1,
                    WC,
                )
            if _sets_touch_r(GA, GC, GR, na1, na, GB, HC, HR, 0, nb, E, E2, nA, nB, ax) or _sets_touch_r(
                GA, GC, GR, 0, na1, GB, HC, HR, nb1, nb, E, E2, nA, nB, ax
            ):
                coll = True
                break
        out_self[b] = coll
