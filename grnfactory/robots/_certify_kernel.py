"""numba kernel of whole-segment certification (robots.certify): the bisection of
``certify_segments_reference`` in one call, FK and collision kernels included.

The same rounds in the same order (every live sub-segment's padded midpoint check, then the exact
midpoint check of those that hit and are still longer than ``min_step``), the same pads, verdicts
and number of configurations checked (so a caller's check budget is charged identically); only the
arithmetic's grouping in the pads (a few ulps) may differ. Tested against the reference in
tests/test_robots_certify_kernel.py.

Arguments are grouped in tuples (robots.certify.certify_kernel builds them):
``fk`` = (prismatic [dof], axes [dof,3], offsets [dof,4,4], parent [dof]) (robots.kinematics);
``geom`` = the 17 arrays of robots.kernel_contract.KernelGeometry in its field order;
``boxes`` = (centre [N,3], rotation [N,3,3], half extents [N,3]);
``att`` = (tcp frame, frame_T_box [4,4], half extents [3], ignore [N], arm links [La]), used when
``has_att``; ``radii`` = (links' configuration-independent radii [dof,L], 1.0 where joint j does
not move link k [dof,L], the held box's radii [dof], 1.0 where joint j does not move it [dof],
the joints moving both links of each self-collision pair in CSR form: ptr [P+1], joints [E])
(robots.certify.link_radii / link_ancestors / attached_radii / _pair_terms). The midpoint pads
are configuration-dependent (robots.certify.body_radii), computed from the midpoint's frames.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from grnfactory.robots._attached_kernel import check_attached
from grnfactory.robots._fk_kernel import fk_frames
from grnfactory.robots._sphere_kernels import check_spheres

FREE, COLLIDES, UNCERTAIN = 0, 1, 2  # robots.certify.Segment
_ROUND = 1e-9  # robots.certify._ROUND


@njit(cache=True)
def _collides(q, fk, geom, allowed, boxes, exact, pad, pad_pair, has_att, att, grow, lgrow):
    """[n] bool: CollisionWorld.collides(q, attached, allow_touch, pads) for q [n, dof]."""
    n, dof = q.shape
    prismatic, axes, offsets, parent = fk
    F = np.empty((n, dof + 1, 4, 4))
    fk_frames(q, prismatic, axes, offsets, parent, F)
    return _collides_at(F, geom, allowed, boxes, exact, pad, pad_pair, has_att, att, grow, lgrow)


@njit(cache=True)
def _collides_at(F, geom, allowed, boxes, exact, pad, pad_pair, has_att, att, grow, lgrow):
    """:func:`_collides` for the moving frames F [n, dof+1, 4, 4] of the configurations."""
    n = F.shape[0]
    s_frame, s_local, s_rad, s_tfirst, s_tcount, tri, tc, tr, tid, l_first, l_count, l_bc, l_br, l_frame = geom[:14]
    pairs, s_lo, s_hi = geom[14:]
    box_c, box_R, box_h = boxes
    out_obj = np.zeros((n, box_c.shape[0]), dtype=np.bool_)
    out_self = np.zeros(n, dtype=np.bool_)
    check_spheres(
        F, s_frame, s_local, s_rad, s_tfirst, s_tcount, tri, tc, tr, tid, l_first, l_count, l_bc, l_br, l_frame,
        allowed, box_c, box_R, box_h, pairs, s_lo, s_hi, exact, out_obj, out_self, True, pad, pad_pair,
    )  # fmt: skip
    hit = out_self.copy()
    for b in range(n):
        for k in range(box_c.shape[0]):
            if out_obj[b, k]:
                hit[b] = True
                break
    if has_att:
        tcp_frame, frame_T_box, h, ignore, arm_links = att
        a_obj = np.zeros((n, box_c.shape[0]), dtype=np.bool_)
        a_self = np.zeros(n, dtype=np.bool_)
        check_attached(
            F, tcp_frame, frame_T_box, h, grow, box_c, box_R, box_h, ignore, arm_links, l_frame, l_bc, l_br,
            l_first, l_count, s_local, s_rad, lgrow, hit, True, a_obj, a_self,
        )  # fmt: skip
        for b in range(n):
            if a_self[b]:
                hit[b] = True
            for k in range(box_c.shape[0]):
                if a_obj[b, k]:
                    hit[b] = True
                    break
    return hit


@njit(cache=True, inline="always")
def _grow(x):
    return x * (1.0 + _ROUND) + _ROUND


@njit(cache=True, inline="always")
def _body_radii(Fs, U, hs, prismatic, parent, R, frame, c_local, rad, out):
    """Fill out [dof] with robots.certify.body_radii for one segment (its midpoint's frames Fs
    [dof+1, 4, 4]; U [dof, 3] the joint axes in the root frame; its half joint steps hs [dof]):
    the bound r_j on how far a point of the body moves per unit of joint j (prismatic: 1). The
    body hangs from moving ``frame`` and lies within ``rad`` of ``c_local`` (frame coordinates);
    R [dof] are its configuration-independent radii (the cap). U's rows are unit vectors."""
    dof = hs.shape[0]
    for j in range(dof):
        out[j] = 0.0
    if frame < 0 or frame >= dof:
        return
    f = Fs[frame]
    cx = f[0, 0] * c_local[0] + f[0, 1] * c_local[1] + f[0, 2] * c_local[2] + f[0, 3]
    cy = f[1, 0] * c_local[0] + f[1, 1] * c_local[1] + f[1, 2] * c_local[2] + f[1, 3]
    cz = f[2, 0] * c_local[0] + f[2, 1] * c_local[1] + f[2, 2] * c_local[2] + f[2, 3]
    distal = 0.0  # sum over the joints between j and the body of h_i r_i
    j = frame
    while j >= 0:
        if prismatic[j]:
            out[j] = 1.0
        else:
            ux, uy, uz = U[j, 0], U[j, 1], U[j, 2]
            dx, dy, dz = cx - Fs[j, 0, 3], cy - Fs[j, 1, 3], cz - Fs[j, 2, 3]
            ex, ey, ez = dy * uz - dz * uy, dz * ux - dx * uz, dx * uy - dy * ux
            out[j] = min(R[j], math.sqrt(ex * ex + ey * ey + ez * ez) + rad + distal)
        distal += hs[j] * out[j]
        j = parent[j]


@njit(cache=True)
def _pads(F, dq, fk, geom, radii, has_att, att):
    """(link pads [n, L], pair pads [n, P], held-box pad [n], held box vs link pads [n, L]) of the
    segments with joint steps dq [n, dof] whose midpoints have the frames F: robots.certify.segment_pads
    (configuration-dependent radii), each grown by the rounding margin."""
    n, dof = dq.shape
    prismatic, axes, _offsets, parent = fk
    l_bc, l_br, l_frame, pairs = geom[11], geom[12], geom[13], geom[14]
    link_R, unmoved, att_R, att_unmoved, pair_ptr, pair_j = radii
    L, P = l_frame.shape[0], pairs.shape[0]
    h = np.empty(dof)
    rho = np.zeros((L, dof))
    raw = np.zeros(L)
    pad = np.empty((n, L))
    pad_pair = np.empty((n, P))
    if has_att:
        grow, lgrow = np.empty(n), np.empty((n, L))
        tcp_frame, frame_T_box, half = att[0], att[1], att[2]
        r_box = math.sqrt(half[0] * half[0] + half[1] * half[1] + half[2] * half[2])
        c_box = frame_T_box[:3, 3].copy()
    else:
        grow, lgrow = np.zeros(0), np.zeros((0, L))
        tcp_frame, r_box, c_box = -1, 0.0, np.zeros(3)
    rho_att = np.zeros(dof)
    U = np.empty((dof, 3))
    for s in range(n):
        for j in range(dof):
            h[j] = 0.5 * abs(dq[s, j])
            g = F[s, j]
            ux = g[0, 0] * axes[j, 0] + g[0, 1] * axes[j, 1] + g[0, 2] * axes[j, 2]
            uy = g[1, 0] * axes[j, 0] + g[1, 1] * axes[j, 1] + g[1, 2] * axes[j, 2]
            uz = g[2, 0] * axes[j, 0] + g[2, 1] * axes[j, 1] + g[2, 2] * axes[j, 2]
            norm = math.sqrt(ux * ux + uy * uy + uz * uz)  # > 0 for a revolute joint's axis
            U[j, 0], U[j, 1], U[j, 2] = ux / norm, uy / norm, uz / norm
        for k in range(L):
            if 0 <= l_frame[k] < dof:
                _body_radii(F[s], U, h, prismatic, parent, link_R[:, k], l_frame[k], l_bc[k], l_br[k], rho[k])
            acc = 0.0
            for j in range(dof):
                acc += h[j] * rho[k, j]
            raw[k] = acc
            pad[s, k] = _grow(acc)
        for p in range(P):
            # the joints moving both links turn them together: drop their terms from both sums
            i, k = pairs[p, 0], pairs[p, 1]
            common = 0.0
            for e in range(pair_ptr[p], pair_ptr[p + 1]):
                j = pair_j[e]
                common += h[j] * (rho[i, j] + rho[k, j])
            pad_pair[s, p] = _grow(raw[i] + raw[k] - common)
        if has_att:
            _body_radii(F[s], U, h, prismatic, parent, att_R, tcp_frame, c_box, r_box, rho_att)
            acc = 0.0
            for j in range(dof):
                acc += h[j] * rho_att[j]
            grow[s] = _grow(acc)
            for k in range(L):
                acc = 0.0
                for j in range(dof):
                    acc += h[j] * (rho_att[j] * unmoved[j, k] + rho[k, j] * att_unmoved[j])
                lgrow[s, k] = _grow(acc)
    return pad, pad_pair, grow, lgrow


@njit(cache=True)
def certify(qa, qb, endpoints_checked, min_step, fk, geom, allowed, boxes, exact, has_att, att, radii, out):
    """Fill out [M] (int8 FREE / COLLIDES / UNCERTAIN) for the segments qa[i] -> qb[i] ([M, dof]);
    returns the number of configurations checked (endpoints, padded and exact midpoints)."""
    M, dof = qa.shape
    L, P = geom[13].shape[0], geom[14].shape[0]
    no_pad, no_pair, no_grow, no_lgrow = np.zeros((0, L)), np.zeros((0, P)), np.zeros(0), np.zeros((0, L))
    prismatic, axes, offsets, parent = fk
    checks = 0
    for i in range(M):
        out[i] = FREE
    if M == 0:
        return checks
    if not endpoints_checked:
        q = np.concatenate((qa, qb))
        bad = _collides(q, fk, geom, allowed, boxes, exact, no_pad, no_pair, has_att, att, no_grow, no_lgrow)
        checks += 2 * M
        for i in range(M):
            if bad[i] or bad[M + i]:
                out[i] = COLLIDES
    seg = np.flatnonzero(out == FREE)
    a = qa[seg].copy()
    b = qb[seg].copy()
    while seg.shape[0] > 0:
        dq = b - a
        mid = 0.5 * (a + b)
        F = np.empty((mid.shape[0], dof + 1, 4, 4))
        fk_frames(mid, prismatic, axes, offsets, parent, F)
        pad, pad_pair, grow, lgrow = _pads(F, dq, fk, geom, radii, has_att, att)
        hit = _collides_at(F, geom, allowed, boxes, exact, pad, pad_pair, has_att, att, grow, lgrow)
        checks += seg.shape[0]
        for i in range(seg.shape[0]):
            if out[seg[i]] == COLLIDES:  # a segment proven colliding needs no more work
                hit[i] = False
        if not hit.any():
            break
        seg, a, b, mid, dq, F = seg[hit], a[hit], b[hit], mid[hit], dq[hit], F[hit]
        small = np.zeros(seg.shape[0], dtype=np.bool_)
        for i in range(seg.shape[0]):
            small[i] = np.max(np.abs(dq[i])) <= min_step
            if small[i]:
                out[seg[i]] = max(out[seg[i]], UNCERTAIN)
        big = ~small
        seg, a, b, mid, F = seg[big], a[big], b[big], mid[big], F[big]
        if seg.shape[0] == 0:
            break
        coll = _collides_at(F, geom, allowed, boxes, exact, no_pad, no_pair, has_att, att, no_grow, no_lgrow)
        checks += seg.shape[0]
        for i in range(seg.shape[0]):
            if coll[i]:
                out[seg[i]] = COLLIDES
        keep = np.zeros(seg.shape[0], dtype=np.bool_)
        for i in range(seg.shape[0]):
            keep[i] = not coll[i] and out[seg[i]] != COLLIDES
        seg, a, b, mid = seg[keep], a[keep], b[keep], mid[keep]
        seg = np.concatenate((seg, seg))
        a, b = np.concatenate((a, mid)), np.concatenate((mid, b))
    return checks


@njit(cache=True)
def edge_free(a, b, resolution, coarse_every, fk, geom, allowed, boxes, exact, no_att):
    """(every state of the edge a -> b, a excluded, collision-free; configurations checked) at
    per-joint steps <= ``resolution``: planning.path.CountingChecker.edge_valid in one call, the
    same states (planning.path.interpolate_edge's arithmetic), the same two batches (every
    ``coarse_every``-th state and the last first, then the others, when there are more than
    ``2 * coarse_every``) and the same count of configurations checked."""
    dof = a.shape[0]
    d = b - a
    m = 0.0
    for j in range(dof):
        m = max(m, abs(d[j]))
    n = max(1, int(math.ceil(m / resolution - 1e-12)))
    states = np.empty((n, dof))
    for i in range(n):
        t = np.float64(i + 1) / n
        for j in range(dof):
            states[i, j] = a[j] + t * d[j]
    L = geom[9].shape[0]
    P = geom[14].shape[0]
    no_pad, no_pair, no_grow, no_lgrow = np.zeros((0, L)), np.zeros((0, P)), np.zeros(0), np.zeros((0, L))
    if n <= 2 * coarse_every:
        hit = _collides(states, fk, geom, allowed, boxes, exact, no_pad, no_pair, False, no_att, no_grow, no_lgrow)
        return not hit.any(), n
    coarse = np.zeros(n, dtype=np.bool_)
    for i in range(coarse_every - 1, n, coarse_every):
        coarse[i] = True
    coarse[n - 1] = True
    first = states[coarse]
    hit = _collides(first, fk, geom, allowed, boxes, exact, no_pad, no_pair, False, no_att, no_grow, no_lgrow)
    if hit.any():
        return False, first.shape[0]
    rest = states[~coarse]
    hit = _collides(rest, fk, geom, allowed, boxes, exact, no_pad, no_pair, False, no_att, no_grow, no_lgrow)
    return not hit.any(), n
