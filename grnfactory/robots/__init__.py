"""Robots and the geometric core: registry, FK, grasps, IK, collision checking.

The kinematics, grasp and collision modules are numpy (+ numba) only; pybullet, fcl and the IK
libraries are imported lazily inside the functions that need them.
"""

from grnfactory.robots.registry import get_robot, robot_names
from grnfactory.robots.robot import GraspParams, GripperParams, Robot

__all__ = ["GraspParams", "GripperParams", "Robot", "get_robot", "robot_names"]
