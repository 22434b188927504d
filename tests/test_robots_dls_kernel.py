"""The damped-least-squares kernels (robots._dls_kernel) against the numpy code they replace, kept
as references: the analytic Jacobian, pose error and DLS step, the line follower
(annotate.motion.follow_line_reference), the straight search's continuation
(StraightSearch._continue_rows_reference) and the IK polish (robots.ik._polish_reference).
Equal decisions (followable, kept, verified) and states equal to rounding (1e-9 rad / m)."""

from __future__ import annotations

import numpy as np
import pytest

from grnfactory.annotate import default_params
from grnfactory.annotate.motion import (
    analytic_jacobian,
    dls_step,
    follow_line,
    follow_line_reference,
    pose_error,
)
from grnfactory.robots import _dls_kernel as K
from grnfactory.robots import get_robot

ROBOTS = ["panda", "pr2_right"]
TOL = 1e-9


@pytest.mark.parametrize("robot_name", ROBOTS)
def test_jacobian_error_and_step_match_numpy(robot_name: str) -> None:
    robot = get_robot(robot_name)
    jac = analytic_jacobian(robot)
    assert jac.kernel
    rng = np.random.default_rng(0)
    q = robot.sample_configurations(50, rng)
    pose_ref, j_ref = jac(q)
    targets = robot.tcp_pose(np.clip(q + rng.normal(0.0, 0.05, q.shape), robot.lower, robot.upper))
    err_ref = pose_error(targets, pose_ref)
    dq_ref = dls_step(j_ref, err_ref)
    dof = robot.dof
    F, pose, J = np.empty((1, dof + 1, 4, 4)), np.empty((4, 4)), np.empty((6, dof))
    err, dq = np.empty(6), np.empty(dof)
    for i in range(len(q)):
        K.pose_jacobian(q[i].copy(), jac.geom, F, pose, J)
        np.testing.assert_allclose(pose, pose_ref[i], rtol=0, atol=1e-14)
        np.testing.assert_allclose(J, j_ref[i], rtol=0, atol=1e-14)
        K.pose_error(targets[i], pose_ref[i], err)
        np.testing.assert_allclose(err, err_ref[i], rtol=0, atol=1e-14)
        K.dls_step(j_ref[i].copy(), err_ref[i].copy(), 1e-4, dq)
        np.testing.assert_allclose(dq, dq_ref[i], rtol=0, atol=1e-10)


@pytest.mark.parametrize("robot_name", ROBOTS)
def test_follow_line_kernel_matches_reference(robot_name: str) -> None:
    robot = get_robot(robot_name)
    jac = analytic_jacobian(robot)
    p = default_params(robot_name)
    rng = np.random.default_rng(1)
    q0 = robot.sample_configurations(200, rng)
    delta = rng.normal(0.0, 1.0, (len(q0), 3))
    delta *= rng.uniform(0.02, 0.15, (len(q0), 1)) / np.linalg.norm(delta, axis=1, keepdims=True)
    args = (robot.tcp_pose, q0, delta, robot.lower, robot.upper, p.cartesian_step, p.line_pos_tol, p.line_rot_tol)
    kw = {"corrections": p.line_corrections, "jac": jac}
    out, ok = follow_line(*args, **kw)
    ref, ok_ref = follow_line_reference(*args, **kw)
    np.testing.assert_array_equal(ok, ok_ref)
    assert 20 < ok.sum() < len(ok)  # both verdicts occur
    assert np.abs(out[ok] - ref[ok]).max() <= TOL
    np.testing.assert_array_equal(out[:, 0], ref[:, 0])
    # one common delta (the lift), broadcast
    out, ok = follow_line(*args[:2], np.array([0.0, 0.0, 0.1]), *args[3:], **kw)
    ref, ok_ref = follow_line_reference(*args[:2], np.array([0.0, 0.0, 0.1]), *args[3:], **kw)
    np.testing.assert_array_equal(ok, ok_ref)
    assert np.abs(out[ok] - ref[ok]).max() <= TOL


@pytest.mark.parametrize("robot_name", ROBOTS)
def test_continuation_kernel_matches_reference(robot_name: str) -> None:
    from grnfactory.annotate.straight import StraightSearch

    robot = get_robot(robot_name)
    s = StraightSearch(robot, None, None, 0.1, 0.02)
    rng = np.random.default_rng(2)
    n_kept = 0
    for _ in range(10):
        q = robot.sample_configurations(60, rng)
        target = robot.tcp_pose(q[:1])[0]
        target[:3, 3] += rng.normal(0.0, 0.003, 3)
        # states near the target's branch and far from it
        q = np.concatenate([np.clip(q[:1] + rng.normal(0.0, 0.01, (30, robot.dof)), robot.lower, robot.upper), q])
        x, ok = s._continue_rows(q, target)
        xr, okr = s._continue_rows_reference(q, target)
        np.testing.assert_array_equal(ok, okr)
        assert s._near_pose(robot.tcp_pose(x[ok]), target).all()  # kept: within the continuation tolerances
        assert np.abs(x[ok] - xr[ok]).max(initial=0.0) <= TOL  # the kept states (rejected ones far off may
        assert np.abs(x - xr).max() <= 1e-5  # amplify rounding through their ill-conditioned extra steps)
        n_kept += int(ok.sum())
    assert n_kept > 50
    x, ok = s._continue_rows(np.zeros((0, robot.dof)), target)
    assert x.shape == (0, robot.dof) and ok.shape == (0,)


@pytest.mark.parametrize("robot_name", ROBOTS)
def test_polish_kernel_matches_reference(robot_name: str) -> None:
    from grnfactory.robots.ik import _polish, _polish_reference

    robot = get_robot(robot_name)
    rng = np.random.default_rng(4)
    q = robot.sample_configurations(30, rng)
    targets = robot.tcp_pose(q)
    owner = np.repeat(np.arange(len(q)), 3)
    # three seeds per target: near (verified early), farther, far (may never verify)
    scale = np.tile([0.02, 0.2, 1.0], len(q))[:, None]
    seeds = q[owner] + rng.normal(0.0, 1.0, (len(owner), robot.dof)) * scale
    qk, ok = _polish(robot, targets[owner], seeds, owner)
    qr, okr = _polish_reference(robot, targets[owner], seeds, owner)
    np.testing.assert_array_equal(ok, okr)
    assert 10 < ok.sum() < len(ok)
    assert np.abs(qk - qr).max() <= TOL


@pytest.mark.parametrize("robot_name", ROBOTS)
def test_fk_check_kernel_matches_reference(robot_name: str) -> None:
    # robots.ik._fk_ok (numba, the DLS geometry's FK) against _fk_ok_reference (robot.tcp_pose):
    # the same verdicts on targets moved by 0.5 to 1.5 times the tolerances
    from grnfactory.robots.ik import POS_TOL, ROT_TOL, _fk_ok, _fk_ok_reference

    robot = get_robot(robot_name)
    rng = np.random.default_rng(7)
    q = robot.sample_configurations(2000, rng)
    T = robot.tcp_pose(q)
    step = rng.normal(size=(len(q), 3))
    T[:, :3, 3] += step / np.linalg.norm(step, axis=1, keepdims=True) * rng.uniform(0.5, 1.5, (len(q), 1)) * POS_TOL
    ang = rng.uniform(0.5, 1.5, len(q)) * ROT_TOL * (rng.random(len(q)) < 0.5)
    c, s = np.cos(ang), np.sin(ang)
    Rz = np.zeros((len(q), 3, 3))
    Rz[:, 0, 0], Rz[:, 0, 1], Rz[:, 1, 0], Rz[:, 1, 1], Rz[:, 2, 2] = c, -s, s, c, 1.0
    T[:, :3, :3] = T[:, :3, :3] @ Rz
    got, ref = _fk_ok(robot, q, T), _fk_ok_reference(robot, q, T)
    np.testing.assert_array_equal(got, ref)
    assert 0.2 < ref.mean() < 0.8  # both verdicts exercised
    assert _fk_ok(robot, q[:0], T[:0]).shape == (0,)
