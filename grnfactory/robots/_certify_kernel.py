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
``has_att``; ``radii`` = (links [dof,L], pairs [dof,P], held box [dof], held box vs links [dof,L])
(robots.certify.link_radii / pair_radii / attached_radii).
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
    s_frame, s_local, s_rad, s_tfirst, s_tcount, tri, tc, tr, tid, l_first, l_count, l_bc, l_br, l_frame = geom[:14]
    pairs, s_lo, s_hi = geom[14:]
    box_c, box_R, box_h = boxes
    F = np.empty((n, dof + 1, 4, 4))
    fk_frames(q, prismatic, axes, offsets, parent, F)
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


@njit(cache=True)
def _pads(dq, R):
    """[n, K] grown midpoint pads 0.5 |dq| [n, dof] @ R [dof, K]."""
    n, dof = dq.shape
    out = np.empty((n, R.shape[1]))
    for i in range(n):
        for k in range(R.shape[1]):
            acc = 0.0
            for j in range(dof):
                acc += 0.5 * abs(dq[i, j]) * R[j, k]
            out[i, k] = _grow(acc)
    return out


@njit(cache=True)
def certify(qa, qb, endpoints_checked, min_step, fk, geom, allowed, boxes, exact, has_att, att, radii, out):
    """Fill out [M] (int8 FREE / COLLIDES / UNCERTAIN) for the segments qa[i] -> qb[i] ([M, dof]);
    returns the number of configurations checked (endpoints, padded and exact midpoints)."""
    M, dof = qa.shape
    link_R, pair_R, att_r, att_link_R = radii
    L, P = link_R.shape[1], pair_R.shape[1]
    no_pad, no_pair, no_grow, no_lgrow = np.zeros((0, L)), np.zeros((0, P)), np.zeros(0), np.zeros((0, L))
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
        pad = _pads(dq, link_R)
        pad_pair = _pads(dq, pair_R)
        grow, lgrow = no_grow, no_lgrow
        if has_att:
            grow = _pads(dq, att_r.reshape(dof, 1))[:, 0].copy()
            lgrow = _pads(dq, att_link_R)
        hit = _collides(mid, fk, geom, allowed, boxes, exact, pad, pad_pair, has_att, att, grow, lgrow)
        checks += seg.shape[0]
        for i in range(seg.shape[0]):
            if out[seg[i]] == COLLIDES:  # a segment proven colliding needs no more work
                hit[i] = False
        if not hit.any():
            break
        seg, a, b, mid, dq = seg[hit], a[hit], b[hit], mid[hit], dq[hit]
        small = np.zeros(seg.shape[0], dtype=np.bool_)
        for i in range(seg.shape[0]):
            small[i] = np.max(np.abs(dq[i])) <= min_step
            if small[i]:
                out[seg[i]] = max(out[seg[i]], UNCERTAIN)
        big = ~small
        seg, a, b, mid = seg[big], a[big], b[big], mid[big]
        if seg.shape[0] == 0:
            break
        coll = _collides(mid, fk, geom, allowed, boxes, exact, no_pad, no_pair, has_att, att, no_grow, no_lgrow)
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
