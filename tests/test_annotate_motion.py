"""Straight-line TCP following (approach / lift) on an independent 7-DoF arm (Panda DH parameters)."""

from __future__ import annotations

import numpy as np

from grnfactory.annotate.motion import follow_line, jacobian, pose_error

# Modified DH (Craig) of the Franka Panda: a_{i-1}, d_i, alpha_{i-1}; then the flange and a TCP.
_A = [0.0, 0.0, 0.0, 0.0825, -0.0825, 0.0, 0.088]
_D = [0.333, 0.0, 0.316, 0.0, 0.384, 0.0, 0.0]
_ALPHA = [0.0, -np.pi / 2, np.pi / 2, np.pi / 2, -np.pi / 2, np.pi / 2, np.pi / 2]
LOWER = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
UPPER = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])


def _mdh(a: float, d: float, alpha: float, theta: np.ndarray) -> np.ndarray:
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    t = np.zeros(theta.shape + (4, 4))
    t[..., 0, 0], t[..., 0, 1], t[..., 0, 3] = ct, -st, a
    t[..., 1, 0], t[..., 1, 1], t[..., 1, 2], t[..., 1, 3] = st * ca, ct * ca, -sa, -sa * d
    t[..., 2, 0], t[..., 2, 1], t[..., 2, 2], t[..., 2, 3] = st * sa, ct * sa, ca, ca * d
    t[..., 3, 3] = 1.0
    return t


def tcp(q: np.ndarray) -> np.ndarray:
    q = np.atleast_2d(q)
    t = np.broadcast_to(np.eye(4), (len(q), 4, 4)).copy()
    for i in range(7):
        t = t @ _mdh(_A[i], _D[i], _ALPHA[i], q[:, i])
    flange = np.eye(4)
    flange[2, 3] = 0.107 + 0.1034
    return t @ flange


Q_READY = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785])


def test_jacobian_matches_finite_motion():
    rng = np.random.default_rng(0)
    q = Q_READY[None] + rng.normal(0, 0.1, (3, 7))
    pose, jac = jacobian(tcp, q)
    dq = rng.normal(0, 1e-4, (3, 7))
    predicted = np.einsum("mij,mj->mi", jac, dq)
    actual = pose_error(tcp(q + dq), pose)
    np.testing.assert_allclose(predicted, actual, atol=1e-7)


def test_follow_line_tracks_a_straight_line_at_fixed_orientation():
    rng = np.random.default_rng(1)
    q0 = Q_READY[None] + rng.normal(0, 0.1, (4, 7))
    delta = np.array([0.0, 0.0, 0.10])
    path, ok = follow_line(tcp, q0, delta, LOWER, UPPER, step=0.01, pos_tol=0.003, rot_tol=0.02)
    assert ok.all() and path.shape == (4, 11, 7)
    start = tcp(q0)
    for m in range(4):
        poses = tcp(path[m])
        rel = poses[:, :3, 3] - start[m, :3, 3]
        # every waypoint on the line (<= 3 mm off), monotone along it, orientation kept (<= 0.02 rad)
        off = rel - np.outer(rel @ delta / (delta @ delta), delta)
        assert np.max(np.linalg.norm(off, axis=1)) <= 3e-3
        assert np.all(np.diff(rel @ delta) > 0)
        assert np.max(np.linalg.norm(pose_error(start[m][None], poses)[:, 3:], axis=1)) <= 0.02
        np.testing.assert_allclose(poses[-1, :3, 3], start[m, :3, 3] + delta, atol=1e-3)


def test_follow_line_rejects_unreachable_motion():
    q0 = Q_READY[None]
    _, ok = follow_line(tcp, q0, np.array([2.0, 0.0, 0.0]), LOWER, UPPER, step=0.01, pos_tol=0.003, rot_tol=0.02)
    assert not ok[0]


def test_follow_line_output_is_clipped_into_the_limits_the_planner_uses():
    # A start JOINT_LIMIT_TOL/2 outside a limit (IK accepts it) gives waypoints inside the limits
    # exactly, so plan() never sees a goal out of bounds from a rounding error.
    from grnfactory.planning import JOINT_LIMIT_TOL, PlanStatus, plan

    upper = UPPER.copy()
    upper[0] = Q_READY[0]  # joint 0 starts on its upper limit
    q0 = Q_READY.copy()
    q0[0] += 0.5 * JOINT_LIMIT_TOL
    path, ok = follow_line(
        tcp, q0[None], np.array([0.0, 0.0, 0.02]), LOWER, upper, step=0.01, pos_tol=0.003, rot_tol=0.02
    )
    assert np.all(path >= LOWER) and np.all(path <= upper)
    goal = path[0, 0]
    r = plan(Q_READY - 0.1, goal, LOWER, upper, lambda q: np.ones(len(q), bool), 0.05, 1.0, np.random.default_rng(0))
    assert r.status is not PlanStatus.INVALID_GOAL
