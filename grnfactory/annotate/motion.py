"""Straight-line TCP motions (approach, lift) by damped-least-squares Jacobian steps, batched.

The Jacobian is numerical (forward differences through ``robot.tcp_pose`` on one batch of
[M * (dof + 1)] configurations per iteration), so the code needs nothing from a robot but its FK.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from grnfactory.planning.result import JOINT_LIMIT_TOL

TcpFn = Callable[[np.ndarray], np.ndarray]  # [B, dof] -> [B, 4, 4]

_FD_STEP = 1e-6
_DAMPING = 1e-4


def rotation_error(r_target: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Axis-angle vector w (rad, base frame) with exp(w) r ~= r_target; [..., 3]. Small-angle accurate."""
    e = r_target @ np.swapaxes(r, -1, -2)
    v = 0.5 * np.stack([e[..., 2, 1] - e[..., 1, 2], e[..., 0, 2] - e[..., 2, 0], e[..., 1, 0] - e[..., 0, 1]], axis=-1)
    s = np.linalg.norm(v, axis=-1, keepdims=True)
    c = (np.trace(e, axis1=-2, axis2=-1)[..., None] - 1.0) / 2.0
    ang = np.arctan2(s, c)
    return np.where(s > 1e-12, v / np.maximum(s, 1e-12) * ang, v)


def pose_error(target: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """[..., 6]: position error (m) then rotation error (rad), both in the base frame."""
    return np.concatenate(
        [target[..., :3, 3] - pose[..., :3, 3], rotation_error(target[..., :3, :3], pose[..., :3, :3])], axis=-1
    )


def jacobian(tcp: TcpFn, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(TCP poses [M,4,4], geometric Jacobians [M,6,dof]) by forward differences."""
    m, dof = q.shape
    qs = np.repeat(q[:, None, :], dof + 1, axis=1)
    qs[:, 1:, :] += np.eye(dof)[None] * _FD_STEP
    poses = tcp(qs.reshape(-1, dof)).reshape(m, dof + 1, 4, 4)
    base = poses[:, 0]
    dp = (poses[:, 1:, :3, 3] - base[:, None, :3, 3]) / _FD_STEP  # [M, dof, 3]
    dr = rotation_error(poses[:, 1:, :3, :3], np.repeat(base[:, None, :3, :3], dof, axis=1)) / _FD_STEP
    return base, np.concatenate([dp, dr], axis=2).transpose(0, 2, 1)


JacFn = Callable[[np.ndarray], "tuple[np.ndarray, np.ndarray]"]  # q [M,dof] -> (poses [M,4,4], J [M,6,dof])


class AnalyticJacobian:
    """The geometric TCP Jacobian from ONE forward-kinematics pass (``robot.tree.frames``).

    For planning joint k with world axis a_k and origin o_k (frame k of ``frames``, which a
    revolute motion about its own axis leaves in place): revolute columns [a_k x (p - o_k); a_k],
    prismatic [a_k; 0]; joints that are not ancestors of the TCP link get zero columns.
    Calling it, ``jac(q [M, dof]) -> (poses [M,4,4], J [M,6,dof])``, is the numpy computation
    (tested against :func:`jacobian`, finite differences); ``geom`` is the same geometry for the
    numba kernels of robots._dls_kernel (``kernel``: they apply, the tree computes frames with
    its numba FK).
    """

    def __init__(self, robot) -> None:
        tree = robot.tree
        tcp_i = tree.link_index[robot.gripper.tcp_link]
        self.tree = tree
        self.tcp_frame = int(tree.link_frame[tcp_i])
        self.tcp_off = tree.link_offset[tcp_i] @ robot.gripper.tcp_offset
        ancestors = set()
        f = self.tcp_frame
        while f >= 0:
            ancestors.add(f)
            f = int(tree.joint_parent_frame[f])
        joints = [tree.model.joints[n] for n in tree.planning_joints]
        self.axes = np.array([np.asarray(j.axis, dtype=np.float64) / np.linalg.norm(j.axis) for j in joints])
        self.prismatic = np.array([j.type == "prismatic" for j in joints])
        self.active = np.array([k in ancestors for k in range(len(joints))])
        dof = len(joints)
        self.geom = (
            np.asarray(tree._prismatic, dtype=np.bool_),
            np.ascontiguousarray(tree._axes_arr, dtype=np.float64),
            np.ascontiguousarray(tree.joint_offset, dtype=np.float64),
            np.ascontiguousarray(tree.joint_parent_frame, dtype=np.int64),
            self.tcp_frame if self.tcp_frame >= 0 else dof,
            np.ascontiguousarray(self.tcp_off, dtype=np.float64),
            np.ascontiguousarray(self.axes),
            np.ascontiguousarray(self.active, dtype=np.bool_),
        )

    @property
    def kernel(self) -> bool:
        """The numba kernels apply: the tree's frames come from the numba FK they call too."""
        return bool(getattr(self.tree, "use_numba", False))

    def __call__(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        frames = self.tree.frames(q)  # [M, dof+1, 4, 4]
        pose = frames[:, self.tcp_frame] @ self.tcp_off
        a = np.einsum("mkij,kj->mki", frames[:, :-1, :3, :3], self.axes)  # world axes [M, dof, 3]
        o = frames[:, :-1, :3, 3]
        pr = self.prismatic[None, :, None]
        lin = np.where(pr, a, np.cross(a, pose[:, None, :3, 3] - o))
        ang = np.where(pr, 0.0, a)
        j = np.concatenate([lin, ang], axis=2) * self.active[None, :, None]
        return pose, j.transpose(0, 2, 1)


def analytic_jacobian(robot) -> AnalyticJacobian:
    """:class:`AnalyticJacobian` of ``robot`` (needs ``robot.tree``)."""
    return AnalyticJacobian(robot)


def dls_step(j: np.ndarray, err: np.ndarray) -> np.ndarray:
    """dq [M, dof] = J^T (J J^T + lambda^2 I)^-1 err."""
    jjt = j @ np.swapaxes(j, 1, 2) + _DAMPING**2 * np.eye(6)[None]
    return np.einsum("mji,mj->mi", j, np.linalg.solve(jjt, err[..., None])[..., 0])


def line_steps(delta: np.ndarray, step: float) -> np.ndarray:
    """[M] waypoint count of each line of TCP translations delta [M, 3]: ceil(|delta_i| / step), at
    least 1. :func:`follow_line` gives every line of a batch the largest count of the batch."""
    return np.maximum(1, np.ceil(np.linalg.norm(delta, axis=1) / step)).astype(np.int64)


def follow_line(
    tcp: TcpFn,
    q0: np.ndarray,
    delta: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    step: float,
    pos_tol: float,
    rot_tol: float,
    corrections: int = 2,
    max_joint_step: float = 0.3,
    jac: JacFn | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Move the TCP of each start configuration in a straight line by ``delta`` at fixed orientation.

    Args:
        q0: [M, dof] start configurations; delta: [3] or [M, 3] TCP translation (m, base frame).
        step: TCP distance per waypoint (m); pos_tol / rot_tol: max deviation from the line (m, rad)
            at every waypoint; the final pose must be within 1 mm and 0.5 deg of the line's end.
        max_joint_step: a larger joint change between waypoints means a branch flip: rejected.
        jac: (poses, Jacobians) of q [M, dof]; default finite differences through ``tcp``. An
            :class:`AnalyticJacobian` runs the whole follower in one numba call
            (robots._dls_kernel.follow_line; equal to the numpy reference to rounding).

    Returns (Q [M, S+1, dof] waypoints with Q[:, 0] = q0, ok [M] bool: followable within limits).
    """
    if not (isinstance(jac, AnalyticJacobian) and jac.kernel):
        return follow_line_reference(
            tcp, q0, delta, lower, upper, step, pos_tol, rot_tol, corrections, max_joint_step, jac
        )
    from grnfactory.robots._dls_kernel import follow_line as follow_line_kernel

    q0 = np.atleast_2d(np.asarray(q0, dtype=np.float64))
    m, dof = q0.shape
    delta = np.array(np.broadcast_to(np.asarray(delta, dtype=np.float64), (m, 3)), order="C")  # writable, C
    n_steps = int(np.max(line_steps(delta, step)))
    lower = np.asarray(lower, dtype=np.float64)
    upper = np.asarray(upper, dtype=np.float64)
    q0 = np.ascontiguousarray(np.clip(q0, lower, upper))  # IK solutions are in limits to JOINT_LIMIT_TOL
    out = np.empty((m, n_steps + 1, dof))
    ok = np.zeros(m, dtype=np.bool_)
    follow_line_kernel(
        q0, delta, lower, upper, n_steps, float(pos_tol), float(rot_tol), max(1, int(corrections)),
        float(max_joint_step), float(JOINT_LIMIT_TOL), _DAMPING, jac.geom, out, ok,
    )  # fmt: skip
    return out, ok


def follow_line_reference(
    tcp: TcpFn,
    q0: np.ndarray,
    delta: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    step: float,
    pos_tol: float,
    rot_tol: float,
    corrections: int = 2,
    max_joint_step: float = 0.3,
    jac: JacFn | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`follow_line` in numpy (the reference of the numba kernel; used without an
    :class:`AnalyticJacobian`).
    """
    q0 = np.atleast_2d(np.asarray(q0, dtype=np.float64))
    m, dof = q0.shape
    delta = np.broadcast_to(np.asarray(delta, dtype=np.float64), (m, 3))
    n_steps = int(np.max(line_steps(delta, step)))
    jac_fn = jac if jac is not None else (lambda qq: jacobian(tcp, qq))
    out = np.empty((m, n_steps + 1, dof))
    q0 = np.clip(q0, lower, upper)  # IK solutions are in limits to JOINT_LIMIT_TOL
    out[:, 0] = q0
    ok = np.ones(m, dtype=bool)
    q = q0.copy()
    pose, jm = jac_fn(q)
    start_pose = pose.copy()
    # One FK pass per iteration: the pose that the next DLS iteration linearises at is also the
    # pose that checks the previous waypoint.
    for s in range(1, n_steps + 1):
        target = start_pose.copy()
        target[:, :3, 3] += delta * (s / n_steps)
        for _ in range(max(1, corrections) + (2 if s == n_steps else 0)):
            q = q + dls_step(jm, pose_error(target, pose))
            pose, jm = jac_fn(q)
        err = pose_error(target, pose)
        pos_err = np.linalg.norm(err[:, :3], axis=1)
        rot_err = np.linalg.norm(err[:, 3:], axis=1)
        ok &= (pos_err <= pos_tol) & (rot_err <= rot_tol)
        ok &= np.all((q >= lower - JOINT_LIMIT_TOL) & (q <= upper + JOINT_LIMIT_TOL), axis=1)
        q = np.clip(q, lower, upper)  # within tolerance: onto the limits, so plan() sees them in bounds
        ok &= np.max(np.abs(q - out[:, s - 1]), axis=1) <= max_joint_step
        if s == n_steps:
            ok &= (pos_err <= 1e-3) & (rot_err <= math.radians(0.5))
        out[:, s] = q
    return out, ok
