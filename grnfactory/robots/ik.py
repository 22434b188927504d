"""Inverse kinematics of the TCP: up to 8 distinct, in-limit, FK-verified solutions per pose.

Backends (imported lazily, their C-level stdout silenced):
- Panda: geofikpy's analytic ``franka_ik_q7`` with q7 sampled on a grid over its range. geofik's
  end-effector "E" is 0.1034 m past ``panda_link8``, 1.6 mm short of our TCP (0.105 m past the
  hand): the target is shifted by exactly ``Tz(-0.0016)`` in the TCP frame (measured constant).
- PR2: pr2-ikfast, which solves ``<side>_gripper_tool_frame`` in ``base_link`` (0.051 m above
  base_footprint) with free parameters (torso, upper_arm_roll), sampled on a grid.

Every raw solution is wrapped by multiples of 2 pi into the joint limits where possible, kept only
if in limits, then verified by our own FK (position <= 1 mm, rotation <= 0.5 deg). "Distinct":
selected greedily by farthest-point order, starting from the solution closest to ``home``, each
at Euclidean joint-space distance >= ``DISTINCT_DIST`` (0.25, rad or m) from every one kept.
"""

from __future__ import annotations

import math

import numpy as np

from grnfactory.robots.quiet import quiet_stdout
from grnfactory.robots.robot import Robot

DISTINCT_DIST = 0.25
POS_TOL = 1e-3  # m
ROT_TOL = math.radians(0.5)  # rad
PANDA_Q7_SAMPLES = 48
PR2_TORSO_SAMPLES = 6
PR2_ROLL_SAMPLES = 16
PR2_BASE_LINK_Z = 0.051
RANDOM_FREE_SAMPLES = 64  # extra uniform free-parameter draws when solve_ik gets an rng  # base_footprint -> base_link


def free_parameters(robot: Robot, rng: np.random.Generator | None = None, n_random: int = 0) -> np.ndarray:
    """Free-parameter samples [F, n_free] the analytic backend is called with.

    The fixed grid (Panda: PANDA_Q7_SAMPLES values of q7; PR2: PR2_TORSO_SAMPLES x PR2_ROLL_SAMPLES
    values of (torso, upper_arm_roll)) over the joints' ranges, followed by ``n_random`` uniform
    draws from ``rng`` over the same ranges (none when rng is None).
    """
    if robot.ik_backend == "geofik":
        cols = [6]
        grid = np.linspace(robot.lower[6], robot.upper[6], PANDA_Q7_SAMPLES)[:, None]
    else:
        cols = [0, 3]  # torso, upper_arm_roll in [torso, pan, lift, roll, ...]
        t, u = np.meshgrid(
            np.linspace(robot.lower[0], robot.upper[0], PR2_TORSO_SAMPLES),
            np.linspace(robot.lower[3], robot.upper[3], PR2_ROLL_SAMPLES),
            indexing="ij",
        )
        grid = np.stack([t.ravel(), u.ravel()], axis=1)
    if rng is None or n_random <= 0:
        return grid
    lo, hi = np.asarray(robot.lower)[cols], np.asarray(robot.upper)[cols]
    return np.concatenate([grid, rng.uniform(lo, hi, size=(n_random, len(cols)))])


def _panda_raw(robot: Robot, target: np.ndarray, free: np.ndarray) -> np.ndarray:
    import geofikpy

    E = target.copy()
    E[:3, 3] = target[:3, 3] - 0.0016 * target[:3, 2]  # TCP -> geofik "E" frame
    r = E[:3, 3].tolist()
    R = E[:3, :3].reshape(-1).tolist()  # row-major
    out = []
    with quiet_stdout():
        for (q7,) in free:
            sols, n = geofikpy.franka_ik_q7(r, R, float(q7))
            if n:
                out.extend(sols[:n])
    if not out:
        return np.zeros((0, 7))
    a = np.asarray(out, dtype=np.float64)
    return a[np.all(np.isfinite(a), axis=1)]


def _pr2_raw(robot: Robot, target: np.ndarray, free: np.ndarray) -> np.ndarray:
    if robot.ik_arm == "right":
        from pr2_ikfast.ikRight import rightIK as solve
    else:
        from pr2_ikfast.ikLeft import leftIK as solve
    T_tool = target @ np.linalg.inv(robot.gripper.tcp_offset)
    pos = [float(T_tool[0, 3]), float(T_tool[1, 3]), float(T_tool[2, 3]) - PR2_BASE_LINK_Z]
    rot = T_tool[:3, :3].tolist()
    out = []
    with quiet_stdout():
        for t, u in free:
            sols = solve(rot, pos, [float(t), float(u)])
            if sols:
                out.extend(sols)
    if not out:
        return np.zeros((0, 8))
    a = np.asarray(out, dtype=np.float64)
    return a[np.all(np.isfinite(a), axis=1)]


def _wrap_into_limits(robot: Robot, q: np.ndarray) -> np.ndarray:
    """Shift revolute joints by multiples of 2 pi towards their limits' interval."""
    q = q.copy()
    for k, jn in enumerate(robot.joint_names):
        if robot.tree.model.joints[jn].type == "prismatic":
            continue
        lo = robot.lower[k]
        # bring into [lo, lo + 2 pi)
        q[:, k] = lo + np.mod(q[:, k] - lo, 2 * math.pi)
    return q


def rotation_angle(Ra: np.ndarray, Rb: np.ndarray) -> np.ndarray:
    """Angle (rad) of Ra^T Rb for batches [...,3,3]."""
    tr = np.einsum("...ij,...ij->...", Ra, Rb)
    return np.arccos(np.clip((tr - 1.0) / 2.0, -1.0, 1.0))


def verify_solutions(robot: Robot, q: np.ndarray, target: np.ndarray) -> np.ndarray:
    """[K] bool: FK of each q [K,dof] matches target [4,4] within POS_TOL / ROT_TOL and in limits."""
    if len(q) == 0:
        return np.zeros(0, dtype=bool)
    T = robot.tcp_pose(q)
    pos_ok = np.linalg.norm(T[:, :3, 3] - target[None, :3, 3], axis=1) <= POS_TOL
    rot_ok = rotation_angle(T[:, :3, :3], target[None, :3, :3]) <= ROT_TOL
    return pos_ok & rot_ok & robot.in_limits(q)


def select_distinct(
    q: np.ndarray, reference: np.ndarray, max_solutions: int, min_dist: float = DISTINCT_DIST
) -> np.ndarray:
    """Greedy farthest-point subset of q [K,dof]: first the one nearest ``reference``, then the one
    farthest from the kept set, while that distance >= min_dist; at most max_solutions rows."""
    if len(q) == 0 or max_solutions <= 0:
        return q[:0]
    keep = [int(np.argmin(np.linalg.norm(q - reference, axis=1)))]
    dmin = np.linalg.norm(q - q[keep[0]], axis=1)
    while len(keep) < max_solutions:
        i = int(np.argmax(dmin))
        if dmin[i] < min_dist:
            break
        keep.append(i)
        dmin = np.minimum(dmin, np.linalg.norm(q - q[i], axis=1))
    return q[keep]


def raw_solutions(robot: Robot, target: np.ndarray, free: np.ndarray | None = None) -> np.ndarray:
    """All in-limit, FK-verified solutions [K,dof] the backend finds at the free-parameter samples
    ``free`` [F, n_free] (default: the fixed grid of :func:`free_parameters`)."""
    target = np.asarray(target, dtype=np.float64)
    free = free_parameters(robot) if free is None else free
    raw = _panda_raw(robot, target, free) if robot.ik_backend == "geofik" else _pr2_raw(robot, target, free)
    if len(raw) == 0:
        return raw
    raw = _wrap_into_limits(robot, raw)
    raw = np.clip(raw[robot.in_limits(raw)], robot.lower, robot.upper)  # within JOINT_LIMIT_TOL: onto the limits
    return raw[verify_solutions(robot, raw, target)]


def solve_ik(
    robot: Robot,
    target: np.ndarray,
    max_solutions: int = 8,
    rng: np.random.Generator | None = None,
    n_random: int = RANDOM_FREE_SAMPLES,
) -> np.ndarray:
    """Up to ``max_solutions`` distinct solutions [k, dof] of tcp_pose(q) == target [4,4].

    rng None (what the annotator uses): the free parameters are sampled on the fixed grid only, so
    the result is a pure function of the target. rng given: the grid plus ``n_random`` uniform
    free-parameter draws from rng (a superset of the grid's solutions). k = 0 when no in-limit,
    FK-verified solution is found.
    """
    sols = raw_solutions(robot, target, free_parameters(robot, rng, n_random))
    return select_distinct(sols, robot.home, max_solutions)


def solve_ik_batch(robot: Robot, targets: np.ndarray, max_solutions: int = 8) -> list[np.ndarray]:
    """:func:`solve_ik` for each of targets [N,4,4]; FK verification runs batched per target."""
    return [solve_ik(robot, T, max_solutions) for T in np.asarray(targets, dtype=np.float64)]
