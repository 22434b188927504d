"""numba kernels of the damped-least-squares TCP motions: the straight-line follower
(annotate.motion.follow_line), the straight search's continuation (annotate.straight) and the IK
polish (robots.ik._polish).

Each computes, per configuration, what its numpy reference computes (``follow_line_reference``,
``StraightSearch._continue_rows_reference``, ``ik._polish_reference``): the same forward kinematics
(robots._fk_kernel.fk_frames, the very kernel ``KinematicTree.frames`` calls), the same analytic
Jacobian, pose error, damped 6x6 solve (LU with partial pivoting, as LAPACK's gesv), steps, clips
and tests in the same order. Only the grouping of a few sums differs (the Jacobian's axis products,
J J^T, the solve), so results agree to rounding (~1e-16 rad per step), not bit for bit. Tested
against the references in tests/test_robots_dls_kernel.py.

``geom`` = (prismatic [dof] bool, FK axes [dof,3], joint offsets [dof,4,4], parent frame [dof],
TCP frame (int, dof = root), TCP offset [4,4], Jacobian axes [dof,3] (unit), active [dof] bool):
built by annotate.motion.AnalyticJacobian.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from grnfactory.robots._fk_kernel import fk_frames


@njit(cache=True, inline="always")
def _clip(v, lo, hi):
    """np.clip of one value (NaN stays NaN)."""
    if v < lo:
        return lo
    if v > hi:
        return hi
    return v


@njit(cache=True, inline="always")
def tcp_pose(x, geom, F, pose):
    """TCP pose [4,4] of one configuration x [dof] into pose; F [1, dof+1, 4, 4] receives the
    moving frames."""
    prismatic, fk_axes, offsets, parent, tcp_frame, tcp_off = geom[:6]
    fk_frames(x.reshape(1, x.shape[0]), prismatic, fk_axes, offsets, parent, F)
    for i in range(4):
        for j in range(4):
            acc = 0.0
            for m in range(4):
                acc += F[0, tcp_frame, i, m] * tcp_off[m, j]
            pose[i, j] = acc


@njit(cache=True)
def pose_jacobian(x, geom, F, pose, J):
    """TCP pose [4,4] and geometric Jacobian [6,dof] of one configuration x [dof] into pose, J;
    F [1, dof+1, 4, 4] is scratch (the moving frames)."""
    prismatic, axes, active = geom[0], geom[6], geom[7]
    dof = x.shape[0]
    tcp_pose(x, geom, F, pose)
    px, py, pz = pose[0, 3], pose[1, 3], pose[2, 3]
    for k in range(dof):
        if not active[k]:
            for r in range(6):
                J[r, k] = 0.0
            continue
        a0 = F[0, k, 0, 0] * axes[k, 0] + F[0, k, 0, 1] * axes[k, 1] + F[0, k, 0, 2] * axes[k, 2]
        a1 = F[0, k, 1, 0] * axes[k, 0] + F[0, k, 1, 1] * axes[k, 1] + F[0, k, 1, 2] * axes[k, 2]
        a2 = F[0, k, 2, 0] * axes[k, 0] + F[0, k, 2, 1] * axes[k, 1] + F[0, k, 2, 2] * axes[k, 2]
        if prismatic[k]:
            J[0, k], J[1, k], J[2, k] = a0, a1, a2
            J[3, k], J[4, k], J[5, k] = 0.0, 0.0, 0.0
        else:
            d0, d1, d2 = px - F[0, k, 0, 3], py - F[0, k, 1, 3], pz - F[0, k, 2, 3]
            J[0, k] = a1 * d2 - a2 * d1
            J[1, k] = a2 * d0 - a0 * d2
            J[2, k] = a0 * d1 - a1 * d0
            J[3, k], J[4, k], J[5, k] = a0, a1, a2


@njit(cache=True)
def pose_error(target, pose, err):
    """err [6] = annotate.motion.pose_error(target [4,4], pose [4,4]): position (m), rotation (rad)."""
    for i in range(3):
        err[i] = target[i, 3] - pose[i, 3]
    e = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            e[i, j] = target[i, 0] * pose[j, 0] + target[i, 1] * pose[j, 1] + target[i, 2] * pose[j, 2]
    v0 = 0.5 * (e[2, 1] - e[1, 2])
    v1 = 0.5 * (e[0, 2] - e[2, 0])
    v2 = 0.5 * (e[1, 0] - e[0, 1])
    s = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    c = (e[0, 0] + e[1, 1] + e[2, 2] - 1.0) / 2.0
    if s > 1e-12:
        ang = math.atan2(s, c)
        err[3], err[4], err[5] = v0 / s * ang, v1 / s * ang, v2 / s * ang
    else:
        err[3], err[4], err[5] = v0, v1, v2


@njit(cache=True)
def dls_step(J, err, damping, dq):
    """dq [dof] = J^T (J J^T + damping^2 I)^-1 err for J [6,dof], err [6] (annotate.motion.dls_step)."""
    dof = J.shape[1]
    A = np.empty((6, 6))
    y = np.empty(6)
    for i in range(6):
        for j in range(6):
            acc = 0.0
            for m in range(dof):
                acc += J[i, m] * J[j, m]
            A[i, j] = acc
        A[i, i] += damping * damping
        y[i] = err[i]
    # LU with partial pivoting (gesv), then the two triangular solves
    for c in range(6):
        p = c
        for r in range(c + 1, 6):
            if abs(A[r, c]) > abs(A[p, c]):
                p = r
        if p != c:
            for j in range(6):
                A[c, j], A[p, j] = A[p, j], A[c, j]
            y[c], y[p] = y[p], y[c]
        for r in range(c + 1, 6):
            f = A[r, c] / A[c, c]
            for j in range(c + 1, 6):
                A[r, j] -= f * A[c, j]
            y[r] -= f * y[c]
    for c in range(5, -1, -1):
        acc = y[c]
        for j in range(c + 1, 6):
            acc -= A[c, j] * y[j]
        y[c] = acc / A[c, c]
    for m in range(dof):
        acc = 0.0
        for i in range(6):
            acc += J[i, m] * y[i]
        dq[m] = acc


@njit(cache=True)
def follow_line(
    q0, delta, lower, upper, n_steps, pos_tol, rot_tol, iters, max_joint_step, limit_tol, damping, geom, out, ok
):
    """annotate.motion.follow_line_reference for q0 [M, dof] (already clipped into the limits),
    delta [M, 3] (m): fills the waypoints out [M, n_steps+1, dof] and ok [M]; ``iters`` DLS
    iterations per waypoint (two more at the last one)."""
    m, dof = q0.shape
    F = np.empty((1, dof + 1, 4, 4))
    pose = np.empty((4, 4))
    start = np.empty((4, 4))
    target = np.empty((4, 4))
    J = np.empty((6, dof))
    err = np.empty(6)
    dq = np.empty(dof)
    q = np.empty(dof)
    final_rot = math.radians(0.5)
    for b in range(m):
        for j in range(dof):
            q[j] = q0[b, j]
            out[b, 0, j] = q[j]
        good = True
        pose_jacobian(q, geom, F, pose, J)
        start[:, :] = pose
        for s in range(1, n_steps + 1):
            target[:, :] = start
            f = s / n_steps
            for i in range(3):
                target[i, 3] += delta[b, i] * f
            for _ in range(iters + (2 if s == n_steps else 0)):
                pose_error(target, pose, err)
                dls_step(J, err, damping, dq)
                for j in range(dof):
                    q[j] = q[j] + dq[j]
                pose_jacobian(q, geom, F, pose, J)
            pose_error(target, pose, err)
            pos_err = math.sqrt(err[0] * err[0] + err[1] * err[1] + err[2] * err[2])
            rot_err = math.sqrt(err[3] * err[3] + err[4] * err[4] + err[5] * err[5])
            good = good and pos_err <= pos_tol and rot_err <= rot_tol
            for j in range(dof):  # the comparisons fail on NaN, as numpy's do
                if not (q[j] >= lower[j] - limit_tol and q[j] <= upper[j] + limit_tol):
                    good = False
                q[j] = _clip(q[j], lower[j], upper[j])
                if not (abs(q[j] - out[b, s - 1, j]) <= max_joint_step):
                    good = False
                out[b, s, j] = q[j]
            if s == n_steps:
                good = good and pos_err <= 1e-3 and rot_err <= final_rot
        ok[b] = good


@njit(cache=True, inline="always")
def _near_pose(pose, target, pos_tol, rot_tol):
    """pose [4,4] within pos_tol (m) / rot_tol (rad) of target (position distance; rotation angle
    arccos((tr(Ra^T Rb) - 1) / 2), clipped as robots.ik.rotation_angle)."""
    d2 = 0.0
    tr = 0.0
    for i in range(3):
        d = pose[i, 3] - target[i, 3]
        d2 += d * d
        for j in range(3):
            tr += pose[i, j] * target[i, j]
    c = min(max((tr - 1.0) / 2.0, -1.0), 1.0)
    return math.sqrt(d2) <= pos_tol and math.acos(c) <= rot_tol


@njit(cache=True)
def fk_within(q, targets, pos_tol, rot_tol, geom, out):
    """out [K] = the TCP pose of q[k] [K, dof] (the DLS geometry's FK) within pos_tol (m) / rot_tol
    (rad) of targets[k] [K, 4, 4] (robots.ik._fk_ok's norms)."""
    k_n, dof = q.shape
    F = np.empty((1, dof + 1, 4, 4))
    pose = np.empty((4, 4))
    x = np.empty(dof)
    for k in range(k_n):
        for j in range(dof):
            x[j] = q[k, j]
        tcp_pose(x, geom, F, pose)
        out[k] = _near_pose(pose, targets[k], pos_tol, rot_tol)


@njit(cache=True)
def continue_verified(
    q, target, iters, extra, damping, geom, lower, upper, limit_tol, pos_tol, rot_tol, max_jump, out, ok
):  # fmt: skip
    """out [M, dof]: ``iters`` DLS steps of each q [M, dof] towards the pose target [4,4], then up
    to ``extra`` more steps while a row's FK (the DLS's own pose)
    is not within pos_tol (m) / rot_tol (rad) of target (robots.ik.verify_solutions' norms: position
    distance, arccos((tr(Ra^T Rb) - 1) / 2)), then its checks (annotate.straight.StraightSearch
    ._continue_rows_reference in one call): ok [M] = within those tolerances, every joint within the
    limits +- limit_tol and within max_jump of its start; out [M, dof] clipped onto the limits
    (after the checks, as there)."""
    m, dof = q.shape
    F = np.empty((1, dof + 1, 4, 4))
    pose = np.empty((4, 4))
    J = np.empty((6, dof))
    err = np.empty(6)
    dq = np.empty(dof)
    x = np.empty(dof)
    for b in range(m):
        for j in range(dof):
            x[j] = q[b, j]
        for _ in range(iters):
            pose_jacobian(x, geom, F, pose, J)
            pose_error(target, pose, err)
            dls_step(J, err, damping, dq)
            for j in range(dof):
                x[j] = x[j] + dq[j]
        pose_jacobian(x, geom, F, pose, J)
        good = _near_pose(pose, target, pos_tol, rot_tol)
        for _ in range(extra):
            if good:
                break
            pose_error(target, pose, err)
            dls_step(J, err, damping, dq)
            for j in range(dof):
                x[j] = x[j] + dq[j]
            pose_jacobian(x, geom, F, pose, J)
            good = _near_pose(pose, target, pos_tol, rot_tol)
        for j in range(dof):  # the comparisons fail on NaN, as numpy's do
            if not (x[j] >= lower[j] - limit_tol and x[j] <= upper[j] + limit_tol):
                good = False
            if not (abs(x[j] - q[b, j]) <= max_jump):
                good = False
            out[b, j] = _clip(x[j], lower[j], upper[j])
        ok[b] = good


@njit(cache=True)
def polish_steps(q, targets, live, n, damping, max_step, lower, upper, geom):
    """``n`` polish iterations (robots.ik._polish_reference) of the rows ``live`` of q [K, dof]
    towards targets [K, 4, 4], in place: each step clipped to +-max_step per joint, then q clipped
    into the limits."""
    dof = q.shape[1]
    F = np.empty((1, dof + 1, 4, 4))
    pose = np.empty((4, 4))
    J = np.empty((6, dof))
    err = np.empty(6)
    dq = np.empty(dof)
    x = np.empty(dof)
    for r in live:
        for j in range(dof):
            x[j] = q[r, j]
        for _ in range(n):
            pose_jacobian(x, geom, F, pose, J)
            pose_error(targets[r], pose, err)
            dls_step(J, err, damping, dq)
            for j in range(dof):
                x[j] = _clip(x[j] + _clip(dq[j], -max_step, max_step), lower[j], upper[j])
        for j in range(dof):
            q[r, j] = x[j]
