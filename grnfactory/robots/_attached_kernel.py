"""numba kernel of the held-box (attached object) checks: the box against the scene's boxes and
against the arm's spheres, for a batch of configurations.

The same tests, in the same order of rejection, as the numpy reference
(``robots.collision.check_attached_reference``): per scene box a circumscribed-ball rejection, the
exact ball-box distance, then the separating-axis test of the two oriented boxes (15 axes); per arm
link a bounding-ball rejection, then each sphere against the (unpadded) held box. Only the
arithmetic's grouping may differ (a few ulps), tested for equal verdicts in
tests/test_robots_attached_kernel.py.

Shapes: frames F [B,F,4,4] (robots.kinematics); ``frame_T_box`` [4,4] the box centre in moving frame
``tcp_frame`` (so the box pose is ``F[b, tcp_frame] @ frame_T_box``); half extents h [3] (m);
``grow`` [B] (m; a [0] array for none) the box growth against the scene; scene boxes centre [N,3],
rotation [N,3,3] (columns = box axes), half extents [N,3]; ``ignore`` [N] bool; ``arm_links`` [La]
collision-link indices; per link: frame [L], bounding-ball centre [L,3] and radius [L], first
sphere [L], sphere count [L]; spheres: centre in the link's moving frame [S,3], radius [S];
``lgrow`` [B,L] (m; [0,L] for none) the growth per arm link; ``skip`` [B] bool: configurations left
unchecked (already known to collide).
"""

from __future__ import annotations

import numpy as np
from numba import njit

_MARGIN = 1e-9  # relative and absolute margin of every ball rejection (they only reject)


@njit(cache=True, inline="always")
def _dot_col(R, i, ax):
    """R[:, i] . ax"""
    return R[0, i] * ax[0] + R[1, i] * ax[1] + R[2, i] * ax[2]


@njit(cache=True)
def obb_overlap(ca, Ra, ha, cb, Rb, hb, ax):
    """Separating-axis test of two oriented boxes (centre [3], rotation [3,3] with the box axes as
    columns, half extents [3]): True when they overlap (touching counts). ``ax`` [3]: a buffer.
    Axes shorter than 1e-9 (parallel edges) are skipped, as in the numpy reference."""
    t0, t1, t2 = cb[0] - ca[0], cb[1] - ca[1], cb[2] - ca[2]
    for k in range(15):
        if k < 3:
            ax[0], ax[1], ax[2] = Ra[0, k], Ra[1, k], Ra[2, k]
        elif k < 6:
            ax[0], ax[1], ax[2] = Rb[0, k - 3], Rb[1, k - 3], Rb[2, k - 3]
        else:
            i = (k - 6) // 3
            j = (k - 6) % 3
            ax[0] = Ra[1, i] * Rb[2, j] - Ra[2, i] * Rb[1, j]
            ax[1] = Ra[2, i] * Rb[0, j] - Ra[0, i] * Rb[2, j]
            ax[2] = Ra[0, i] * Rb[1, j] - Ra[1, i] * Rb[0, j]
        n = np.sqrt(ax[0] * ax[0] + ax[1] * ax[1] + ax[2] * ax[2])
        if not n > 1e-9:
            continue
        ax[0], ax[1], ax[2] = ax[0] / n, ax[1] / n, ax[2] / n
        ra = 0.0
        rb = 0.0
        for i in range(3):
            ra += ha[i] * abs(_dot_col(Ra, i, ax))
        for i in range(3):
            rb += hb[i] * abs(_dot_col(Rb, i, ax))
        if abs(t0 * ax[0] + t1 * ax[1] + t2 * ax[2]) > ra + rb:
            return False
    return True


@njit(cache=True)
def box_pose(Fb, frame_T_box, T):
    """T [4,4] = Fb [4,4] @ frame_T_box [4,4]."""
    for i in range(4):
        for j in range(4):
            acc = 0.0
            for m in range(4):
                acc += Fb[i, m] * frame_T_box[m, j]
            T[i, j] = acc


@njit(cache=True)
def check_attached(
    F,
    tcp_frame,
    frame_T_box,
    h,
    grow,
    box_c,
    box_R,
    box_h,
    ignore,
    arm_links,
    l_frame,
    l_bc,
    l_br,
    l_first,
    l_count,
    s_local,
    s_rad,
    lgrow,
    skip,
    first_hit,
    out_obj,
    out_self,
):
    """Fill out_obj [B,N] (held box vs scene box) and out_self [B] (held box vs an arm sphere).
    ``first_hit``: a configuration stops at its first hit (then only "any" is exact)."""
    B = F.shape[0]
    N = box_c.shape[0]
    has_grow = grow.shape[0] == B and B > 0
    has_lgrow = lgrow.shape[0] == B and B > 0
    r_box = np.empty(N)
    for n in range(N):
        r_box[n] = np.sqrt(box_h[n, 0] ** 2 + box_h[n, 1] ** 2 + box_h[n, 2] ** 2)
    T = np.empty((4, 4))
    hb = np.empty(3)
    ax = np.empty(3)
    tp = np.empty(3)
    for b in range(B):
        if skip[b]:
            continue
        box_pose(F[b, tcp_frame], frame_T_box, T)
        g = grow[b] if has_grow else 0.0
        for a in range(3):
            hb[a] = h[a] + g
            tp[a] = T[a, 3]
        r_att = np.sqrt(hb[0] ** 2 + hb[1] ** 2 + hb[2] ** 2)
        rb_att = r_att * (1.0 + _MARGIN) + _MARGIN
        hit = False
        for n in range(N):
            if ignore[n]:
                continue
            d0, d1, d2 = tp[0] - box_c[n, 0], tp[1] - box_c[n, 1], tp[2] - box_c[n, 2]
            rr = (r_att + r_box[n]) * (1.0 + _MARGIN) + _MARGIN
            if d0 * d0 + d1 * d1 + d2 * d2 > rr * rr:
                continue
            # the held box's bounding ball vs the scene box (exact ball-box distance)
            e2 = 0.0
            for a in range(3):
                loc = box_R[n, 0, a] * d0 + box_R[n, 1, a] * d1 + box_R[n, 2, a] * d2
                ex = abs(loc) - box_h[n, a]
                if ex > 0.0:
                    e2 += ex * ex
            if e2 > rb_att * rb_att:
                continue
            if obb_overlap(tp, T, hb, box_c[n], box_R[n], box_h[n], ax):
                out_obj[b, n] = True
                hit = True
                if first_hit:
                    break
        if hit and first_hit:
            continue
        for k in range(arm_links.shape[0]):
            i = arm_links[k]
            Fl = F[b, l_frame[i]]
            c0 = Fl[0, 0] * l_bc[i, 0] + Fl[0, 1] * l_bc[i, 1] + Fl[0, 2] * l_bc[i, 2] + Fl[0, 3]
            c1 = Fl[1, 0] * l_bc[i, 0] + Fl[1, 1] * l_bc[i, 1] + Fl[1, 2] * l_bc[i, 2] + Fl[1, 3]
            c2 = Fl[2, 0] * l_bc[i, 0] + Fl[2, 1] * l_bc[i, 1] + Fl[2, 2] * l_bc[i, 2] + Fl[2, 3]
            lg = lgrow[b, i] if has_lgrow else 0.0
            reach = (l_br[i] + r_att + lg) * (1.0 + _MARGIN) + _MARGIN
            c0, c1, c2 = c0 - tp[0], c1 - tp[1], c2 - tp[2]
            if c0 * c0 + c1 * c1 + c2 * c2 > reach * reach:
                continue
            for s in range(l_first[i], l_first[i] + l_count[i]):
                w0 = Fl[0, 0] * s_local[s, 0] + Fl[0, 1] * s_local[s, 1] + Fl[0, 2] * s_local[s, 2] + Fl[0, 3] - tp[0]
                w1 = Fl[1, 0] * s_local[s, 0] + Fl[1, 1] * s_local[s, 1] + Fl[1, 2] * s_local[s, 2] + Fl[1, 3] - tp[1]
                w2 = Fl[2, 0] * s_local[s, 0] + Fl[2, 1] * s_local[s, 1] + Fl[2, 2] * s_local[s, 2] + Fl[2, 3] - tp[2]
                e2 = 0.0
                for a in range(3):  # in the held box's frame, against the box itself
                    ex = abs(w0 * T[0, a] + w1 * T[1, a] + w2 * T[2, a]) - h[a]
                    if ex > 0.0:
                        e2 += ex * ex
                rad = s_rad[s] + lg
                if e2 <= rad * rad:
                    out_self[b] = True
                    break
            if out_self[b]:
                break
