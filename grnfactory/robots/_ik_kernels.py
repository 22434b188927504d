"""numba closed-form IK kernels (compiled on first use, cached on disk; one signature each).

Both kernels evaluate P (target, free-parameter) pairs and write, per pair, the 8 raw branches
``q [P, 8, dof]`` (NaN where the branch does not exist: an acos/quadratic argument out of its
domain by more than CLAMP) and ``margin [P, 8]``: >= 0 where the branch exists, else minus the amount by which its
domain argument is out of range. Joint values are NOT wrapped into limits here (ik.py does).
The robot geometry is passed in ``c`` (a float64 vector built by ik.py from the URDF tree).

Panda (q7 given), geometry constants in ``c``:
  [0:16]  G^-1: TCP -> frame 7 (row-major 4x4),  [16:19] t7 (joint-7 origin in frame 6),
  [19:28] R7off (row-major), [28:31] p2 (shoulder), [31:34] C0, C1, C2 of |p5 - p2|^2 =
  C0 + C1 cos q4 + C2 sin q4, [34:37] P3 (p2 in frame 3), [37:40] t4, [40:49] R4off, [49:52] t5,
  [52:61] R5off, [61:70] R6off. Branches b = 4 i4 + 2 i6 + i2 (q4, q6, q2 sign choices).
PR2 arm (torso, upper_arm_roll given): [0:16] G^-1: TCP -> wrist-roll frame, [16:19] base point of
  the pan axis at torso 0, [19] a (pan -> lift offset), [20] L1 (upper arm), [21] L2 (forearm).
  Branches b = 4 i_root + 2 i_elbow_sign + i_wrist.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: branches whose domain argument is out of range by less than this (acos argument beyond +-1,
#: negative discriminant, relative) are still evaluated with the argument clamped: near a fold
#: such a clamped branch can reach the target within the FK tolerances (1 mm, 0.5 deg), as the
#: libraries' clamped solutions do; FK verification decides.
CLAMP = 0.02


@njit(cache=True)
def _rz_into(q, out):
    c, s = math.cos(q), math.sin(q)
    out[0, 0], out[0, 1], out[0, 2] = c, -s, 0.0
    out[1, 0], out[1, 1], out[1, 2] = s, c, 0.0
    out[2, 0], out[2, 1], out[2, 2] = 0.0, 0.0, 1.0


@njit(cache=True)
def _mm_into(A, B, out, tB):
    """out = A @ B (tB: B transposed) for 3x3 blocks; numba's @ needs BLAS/scipy."""
    for i in range(3):
        for j in range(3):
            acc = 0.0
            for t in range(3):
                acc += A[i, t] * (B[j, t] if tB else B[t, j])
            out[i, j] = acc


@njit(cache=True)
def _mv_into(A, v, out, tA):
    """out = A @ v (tA: A transposed)."""
    for i in range(3):
        acc = 0.0
        for t in range(3):
            acc += (A[t, i] if tA else A[i, t]) * v[t]
        out[i] = acc


@njit(cache=True)
def panda_ik(T, tidx, free, c, q_out, m_out):  # pragma: no cover - compiled
    Ginv = c[0:16].reshape(4, 4)
    t7 = c[16:19]
    R7off = c[19:28].reshape(3, 3)
    p2 = c[28:31]
    C0, C1, C2 = c[31], c[32], c[33]
    P3 = c[34:37]
    t4 = c[37:40]
    R4off = c[40:49].reshape(3, 3)
    t5 = c[49:52]
    R5off = c[52:61].reshape(3, 3)
    R6off = c[61:70].reshape(3, 3)
    a6 = np.array([R6off[2, 0], R6off[2, 1], R6off[2, 2]])  # R6off^T e_z: the joint-5 axis before q6
    R4n = math.hypot(C1, C2)
    phi4 = math.atan2(C2, C1)
    R7 = np.empty((3, 3))
    R6 = np.empty((3, 3))
    R5 = np.empty((3, 3))
    R4 = np.empty((3, 3))
    R3 = np.empty((3, 3))
    Rz = np.empty((3, 3))
    X = np.empty((3, 3))
    p7 = np.empty(3)
    p6 = np.empty(3)
    w6 = np.empty(3)
    w5 = np.empty(3)
    u = np.empty(3)
    P4 = np.empty(3)
    P5 = np.empty(3)
    for p in range(tidx.shape[0]):
        q7 = free[p, 0]
        Tt = T[tidx[p]]
        for i in range(3):
            for j in range(3):
                R7[i, j] = Tt[i, 0] * Ginv[0, j] + Tt[i, 1] * Ginv[1, j] + Tt[i, 2] * Ginv[2, j]
            p7[i] = Tt[i, 0] * Ginv[0, 3] + Tt[i, 1] * Ginv[1, 3] + Tt[i, 2] * Ginv[2, 3] + Tt[i, 3]
        # frame 6 = frame 7 @ Rz(-q7) @ inv(J7off)
        _rz_into(-q7, Rz)
        _mm_into(R7, Rz, X, False)
        _mm_into(X, R7off, R6, True)
        _mv_into(R6, t7, u, False)
        for i in range(3):
            p6[i] = p7[i] - u[i]
        D2 = (p6[0] - p2[0]) ** 2 + (p6[1] - p2[1]) ** 2 + (p6[2] - p2[2]) ** 2
        for b in range(8):
            for j in range(7):
                q_out[p, b, j] = np.nan
            q_out[p, b, 6] = q7
        x4 = (D2 - C0) / R4n
        m4 = 1.0 - abs(x4)
        if m4 < -CLAMP:
            for b in range(8):
                m_out[p, b] = m4
            continue
        for i in range(3):
            u[i] = p2[i] - p6[i]
        _mv_into(R6, u, w6, True)
        acc = math.acos(min(1.0, max(-1.0, x4)))
        for i4 in range(2):
            q4 = phi4 + acc if i4 == 0 else phi4 - acc
            # P5 = p2 in the coordinates of frame 4 @ J5off (before q5)
            for i in range(3):
                u[i] = P3[i] - t4[i]
            _mv_into(R4off, u, P5, True)
            _rz_into(-q4, Rz)
            _mv_into(Rz, P5, P4, False)
            for i in range(3):
                u[i] = P4[i] - t5[i]
            _mv_into(R5off, u, P5, True)
            A = w6[0] * a6[0] + w6[1] * a6[1]
            B = w6[0] * a6[1] - w6[1] * a6[0]
            rhs = P5[2] - w6[2] * a6[2]
            rho = math.hypot(A, B)
            x6 = rhs / rho if rho > 1e-12 else 2.0
            m6 = 1.0 - abs(x6)
            for i6 in range(2):
                base = 4 * i4 + 2 * i6
                if m6 < -CLAMP:
                    m_out[p, base] = m6
                    m_out[p, base + 1] = m6
                    continue
                ac6 = math.acos(min(1.0, max(-1.0, x6)))
                q6 = math.atan2(B, A) + (ac6 if i6 == 0 else -ac6)
                _rz_into(q6, Rz)
                _mv_into(Rz, w6, u, False)
                _mv_into(R6off, u, w5, False)
                q5 = math.atan2(P5[1], P5[0]) - math.atan2(w5[1], w5[0])
                _rz_into(-q6, Rz)
                _mm_into(R6, Rz, X, False)
                _mm_into(X, R6off, R5, True)
                _rz_into(-q5, Rz)
                _mm_into(R5, Rz, X, False)
                _mm_into(X, R5off, R4, True)
                _rz_into(-q4, Rz)
                _mm_into(R4, Rz, X, False)
                _mm_into(X, R4off, R3, True)
                c2 = min(1.0, max(-1.0, R3[2, 2]))
                for i2 in range(2):
                    b = base + i2
                    q2 = math.acos(c2) if i2 == 0 else -math.acos(c2)
                    s2 = math.sin(q2)
                    if abs(s2) < 1e-12:
                        q1 = 0.0
                        q3 = math.atan2(R3[1, 0], R3[0, 0])
                    else:
                        q1 = math.atan2(R3[1, 2] / s2, R3[0, 2] / s2)
                        q3 = math.atan2(R3[2, 1] / s2, -R3[2, 0] / s2)
                    q_out[p, b, 0] = q1
                    q_out[p, b, 1] = q2
                    q_out[p, b, 2] = q3
                    q_out[p, b, 3] = q4
                    q_out[p, b, 4] = q5
                    q_out[p, b, 5] = q6
                    m_out[p, b] = min(m4, m6)


@njit(cache=True)
def pr2_ik(T, tidx, free, c, q_out, m_out):  # pragma: no cover - compiled
    G = c[0:16].reshape(4, 4)
    B0 = c[16:19]
    a, L1, L2 = c[19], c[20], c[21]
    A = L1 * L1 + L2 * L2
    Bq = 2.0 * L1 * L2
    R7 = np.empty((3, 3))
    d = np.empty(3)
    for p in range(tidx.shape[0]):
        torso, roll = free[p, 0], free[p, 1]
        Tt = T[tidx[p]]
        for i in range(3):
            for j in range(3):
                R7[i, j] = Tt[i, 0] * G[0, j] + Tt[i, 1] * G[1, j] + Tt[i, 2] * G[2, j]
            d[i] = Tt[i, 0] * G[0, 3] + Tt[i, 1] * G[1, 3] + Tt[i, 2] * G[2, 3] + Tt[i, 3] - B0[i]
        d[2] -= torso
        for b in range(8):
            for j in range(8):
                q_out[p, b, j] = np.nan
            q_out[p, b, 0] = torso
            q_out[p, b, 3] = roll
        sr, cr = math.sin(roll), math.cos(roll)
        K = d[0] * d[0] + d[1] * d[1] + d[2] * d[2] - a * a - A
        # quadratic in c = cos(elbow): qa c^2 + qb c + qc = 0 (qa > 0 for the PR2's lengths)
        qa = Bq * Bq / (4.0 * a * a) - L2 * L2 * sr * sr
        qb = -2.0 * K * Bq / (4.0 * a * a) - Bq
        qc = K * K / (4.0 * a * a) + d[2] * d[2] - A + L2 * L2 * sr * sr
        disc = qb * qb - 4.0 * qa * qc
        scale = qb * qb + abs(4.0 * qa * qc) + 1e-300
        if disc < -CLAMP * scale:
            for b in range(8):
                m_out[p, b] = disc / scale
            continue
        sq = math.sqrt(max(disc, 0.0))
        for ir in range(2):
            cc = (-qb + sq) / (2.0 * qa) if ir == 0 else (-qb - sq) / (2.0 * qa)
            mc = 1.0 - abs(cc)
            for ie in range(2):
                base = 4 * ir + 2 * ie
                if mc < -CLAMP:
                    m_out[p, base] = mc
                    m_out[p, base + 1] = mc
                    continue
                cc = min(1.0, max(-1.0, cc))
                e = math.acos(cc) if ie == 0 else -math.acos(cc)
                se = math.sin(e)
                vx, vy, vz = L1 + L2 * cc, L2 * se * sr, -L2 * se * cr
                ux = (K - Bq * cc) / (2.0 * a)
                lift = math.atan2(vz, vx) - math.atan2(d[2], ux)
                pan = math.atan2(d[1], d[0]) - math.atan2(vy, a + ux)
                # columns of R3 = Rz(pan) Ry(lift) Rx(roll) Ry(e); M = R3^T R7 (only the entries used)
                cp, sp = math.cos(pan), math.sin(pan)
                cl, sl = math.cos(lift), math.sin(lift)
                # Rz Ry
                a00, a01, a02 = cp * cl, -sp, cp * sl
                a10, a11, a12 = sp * cl, cp, sp * sl
                a20, a21, a22 = -sl, 0.0, cl
                # (Rz Ry) Rx(roll): columns 0, 1, 2
                b00, b01, b02 = a00, a01 * cr + a02 * sr, -a01 * sr + a02 * cr
                b10, b11, b12 = a10, a11 * cr + a12 * sr, -a11 * sr + a12 * cr
                b20, b21, b22 = a20, a21 * cr + a22 * sr, -a21 * sr + a22 * cr
                # ... Ry(e): x' = c x - s z, y' = y, z' = s x + c z (columns)
                x0, x1, x2 = b00 * cc - b02 * se, b10 * cc - b12 * se, b20 * cc - b22 * se
                y0, y1, y2 = b01, b11, b21
                z0, z1, z2 = b00 * se + b02 * cc, b10 * se + b12 * cc, b20 * se + b22 * cc
                M00 = x0 * R7[0, 0] + x1 * R7[1, 0] + x2 * R7[2, 0]
                M01 = x0 * R7[0, 1] + x1 * R7[1, 1] + x2 * R7[2, 1]
                M02 = x0 * R7[0, 2] + x1 * R7[1, 2] + x2 * R7[2, 2]
                M10 = y0 * R7[0, 0] + y1 * R7[1, 0] + y2 * R7[2, 0]
                M11 = y0 * R7[0, 1] + y1 * R7[1, 1] + y2 * R7[2, 1]
                M20 = z0 * R7[0, 0] + z1 * R7[1, 0] + z2 * R7[2, 0]
                M21 = z0 * R7[0, 1] + z1 * R7[1, 1] + z2 * R7[2, 1]
                cw = min(1.0, max(-1.0, M00))
                for iw in range(2):
                    b = base + iw
                    wf = math.acos(cw) if iw == 0 else -math.acos(cw)
                    sw = math.sin(wf)
                    if abs(sw) < 1e-12:
                        fr = 0.0
                        wr = math.atan2(M21, M11)
                    else:
                        fr = math.atan2(M10 / sw, -M20 / sw)
                        wr = math.atan2(M01 / sw, M02 / sw)
                    q_out[p, b, 1] = pan
                    q_out[p, b, 2] = lift
                    q_out[p, b, 4] = e
                    q_out[p, b, 5] = fr
                    q_out[p, b, 6] = wf
                    q_out[p, b, 7] = wr
                    m_out[p, b] = min(disc / scale, mc)


@njit(cache=True)
def finish(q, m, lo, hi, wrap, limited, tol, v_out):  # pragma: no cover - compiled
    """Shift revolute values by 2 pi towards the limits (of the two representatives around
    [lo, hi] the one nearer to them, which keeps the violation continuous) and write the
    violation v [P,8] (inf where the branch is absent)."""
    P, nb, dof = q.shape
    two_pi = 2.0 * math.pi
    for p in range(P):
        for b in range(nb):
            if not math.isfinite(q[p, b, 1]):
                v_out[p, b] = math.inf
                continue
            worst = 0.0
            for j in range(dof):
                x = q[p, b, j]
                if not math.isfinite(x):
                    worst = math.inf
                    continue
                if wrap[j]:
                    xa = lo[j] + (x - lo[j]) % two_pi
                    xb = xa - two_pi
                    x = xa if xa - hi[j] <= lo[j] - xb else xb
                    q[p, b, j] = x
                if limited[j]:
                    d = max(x - hi[j], lo[j] - x)
                    if d > worst:
                        worst = d
            v_out[p, b] = max(worst - tol, 0.0)


@njit(cache=True)
def cell_rule(idx, q, v, m, limited, siblings, h, floor, out):  # pragma: no cover - compiled
    """out[c] = refine cell c (corners idx[c] into the point arrays); see ik._refine."""
    C, K = idx.shape
    nb, dof = q.shape[1], q.shape[2]
    for c in range(C):
        ref = False
        for b in range(nb):
            nfin = 0
            vmin = math.inf
            mmax = -math.inf
            mmin = math.inf
            span = 0.0
            for j in range(dof):
                if not limited[j]:
                    continue
                hi_ = -math.inf
                lo_ = math.inf
                for k in range(K):
                    x = q[idx[c, k], b, j]
                    if math.isfinite(x):
                        hi_ = max(hi_, x)
                        lo_ = min(lo_, x)
                if hi_ >= lo_:
                    span = max(span, hi_ - lo_)
            for k in range(K):
                pk = idx[c, k]
                if math.isfinite(q[pk, b, 1]):
                    nfin += 1
                vmin = min(vmin, v[pk, b])
                mmax = max(mmax, m[pk, b])
                mmin = min(mmin, m[pk, b])
            thr = 2.0 * span + h
            if nfin == K:
                ref = vmin <= thr
            elif nfin == 0:
                ref = mmax >= -(2.0 * (mmax - mmin) + floor)
            else:
                sib = 0.0
                for x_ in siblings:
                    o = b ^ x_
                    for k in range(K):
                        pk = idx[c, k]
                        if not (math.isfinite(q[pk, b, 1]) and math.isfinite(q[pk, o, 1])):
                            continue
                        for j in range(dof):
                            if limited[j]:
                                sib = max(sib, abs(q[pk, b, j] - q[pk, o, j]))
                ref = vmin <= thr + sib
            if ref:
                break
        out[c] = ref


@njit(cache=True)
def distinct_index(q, ref, max_solutions, min_dist, out):  # pragma: no cover - compiled
    """Greedy farthest-point selection (ik.select_distinct): writes the chosen row indices of
    q [K,dof] into out and returns their number."""
    K, dof = q.shape
    if K == 0 or max_solutions <= 0:
        return 0
    best = 0
    bd = math.inf
    for i in range(K):
        d = 0.0
        for j in range(dof):
            d += (q[i, j] - ref[j]) ** 2
        if d < bd:
            bd, best = d, i
    dmin = np.empty(K)
    n = 0
    i = best
    while True:
        out[n] = i
        n += 1
        for k in range(K):
            d = 0.0
            for j in range(dof):
                d += (q[k, j] - q[i, j]) ** 2
            d = math.sqrt(d)
            if n == 1 or d < dmin[k]:
                dmin[k] = d
        if n >= max_solutions:
            return n
        i = 0
        for k in range(1, K):
            if dmin[k] > dmin[i]:
                i = k
        if dmin[i] < min_dist:
            return n
