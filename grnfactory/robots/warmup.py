"""Compile the collision and IK kernels once (numba ``cache=True`` keeps them on disk), e.g. at install.

``make install`` runs :func:`warm_up` so that the first ``annotate`` of a fresh clone does not pay
for the compilation. Every kernel entry point the annotator uses is called once with the argument
types it uses at run time (a different type signature would compile again).
"""

from __future__ import annotations

import numpy as np


def warm_up(robot_name: str = "panda") -> None:
    """Call each collision / held-box / certification kernel once on a small random scene."""
    from grnfactory.robots import get_robot
    from grnfactory.robots.certify import certify_segments
    from grnfactory.robots.collision import Attachment, CollisionWorld
    from grnfactory.robots.testing import random_box_scene

    robot = get_robot(robot_name)
    rng = np.random.default_rng(0)
    scene = random_box_scene(robot, rng)
    world = CollisionWorld(robot, scene)
    q = robot.sample_configurations(8, rng)
    oid = scene.objects[-1].id
    world.check(q)
    world.collides(q, allow_touch=oid)
    world.check_gripper(robot.tcp_pose(q), allow_touch=oid)
    world.edge_free(q[0], q[1], 0.05)  # the planners' one-call edge test (robots._certify_kernel)
    warm_up_bitrrt(world, q[0], q[1])
    att = Attachment(np.eye(4), np.full(3, 0.02), (oid,))
    world.tcp_blocked(robot.tcp_pose(q), allow_touch=oid, attached=att)
    world.collides(q, attached=att, allow_touch=oid)  # the held-box kernel (robots._attached_kernel)
    world.check(q, attached=att)
    # robots._certify_kernel, with and without a held box, endpoints checked or not
    certify_segments(world, q[:-1], q[1:], allow_touch=oid)
    certify_segments(world, q[:-1], q[1:], allow_touch=oid, attached=att, endpoints_checked=True)
    warm_up_joint_sets(robot.dof)
    warm_up_dls(robot_name)
    warm_up_ik(robot_name)


def warm_up_bitrrt(world, start: np.ndarray, goal: np.ndarray) -> None:
    """Run one BiTRRT iteration through its numba kernel (planning._bitrrt_kernel)."""
    from grnfactory.planning.bitrrt import BiTRRT, BiTRRTConfig
    from grnfactory.planning.path import CountingChecker
    from grnfactory.robots.collision import StateValidity

    robot = world.robot
    checker = CountingChecker(StateValidity(world))
    planner = BiTRRT(robot.lower, robot.upper, checker, 0.05, BiTRRTConfig(max_iterations=1))
    planner._solve_kernel(start, goal, 0.0, 0.0, float("inf"), np.random.default_rng(0))


def warm_up_joint_sets(dof: int) -> None:
    """Call the straight search's joint-set kernels (robots._joint_kernels) with their run-time types."""
    from grnfactory.robots._joint_kernels import max_abs_diff, near_any, nearest_max_abs_diff, nearest_sources

    a = np.zeros((2, dof))
    b = np.ones((3, dof))
    jump = max_abs_diff(a, b)
    nearest_max_abs_diff(a, b)
    near_any(a, b, 0.2)
    near = jump <= 0.2
    flags = np.zeros(3, dtype=bool)
    nearest_sources(jump, near, flags, flags, np.ones(2, dtype=bool))


def warm_up_dls(robot_name: str) -> None:
    """Call the damped-least-squares kernels (robots._dls_kernel: line follower, continuation,
    IK polish) with their run-time types."""
    from grnfactory.annotate.motion import analytic_jacobian, follow_line
    from grnfactory.annotate.straight import StraightSearch
    from grnfactory.robots import get_robot
    from grnfactory.robots.ik import _polish

    robot = get_robot(robot_name)
    q = robot.sample_configurations(2, np.random.default_rng(2))
    follow_line(robot.tcp_pose, q, np.array([0.0, 0.0, 0.02]), robot.lower, robot.upper, 0.01, 0.003, 0.02,
                jac=analytic_jacobian(robot))  # fmt: skip
    target = robot.tcp_pose(q[:1])[0]
    StraightSearch(robot, None, None, 0.1, 0.02)._continue_rows(q, target)
    _polish(robot, robot.tcp_pose(q), q, np.arange(2))


def warm_up_ik(robot_name: str) -> None:
    """Call the closed-form IK kernels of ``robot_name`` (robots.ik) on FK targets, batched and raw."""
    from grnfactory.robots import get_robot
    from grnfactory.robots.ik import free_parameters, raw_solutions_batch, solve_ik_batch

    robot = get_robot(robot_name)
    q = robot.sample_configurations(4, np.random.default_rng(1))
    targets = robot.tcp_pose(q)
    solve_ik_batch(robot, targets)
    raw_solutions_batch(robot, targets, free_parameters(robot))


if __name__ == "__main__":
    warm_up()
    warm_up_ik("pr2_right")  # the PR2 arms have their own closed-form kernel
