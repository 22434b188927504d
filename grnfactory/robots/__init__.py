"""Robots and the geometric core: registry, FK, grasps, IK, collision checking.

Pick-pipeline API (all poses 4x4 in the robot's scene frame, arrays float64):

    robot = get_robot("panda")                       # or "pr2_right", "pr2_left"
    robot.fk(q) / robot.link_poses(q) / robot.tcp_pose(q)      # q [B, dof]
    grasps = sample_grasps(obj, robot)               # grnfactory.robots.grasps: {type: GraspSet}
    world = CollisionWorld(robot, scene)             # grnfactory.robots.collision, once per scene
    world.check_gripper(grasps["Top"].poses, allow_touch=obj.id)   # stage 1: [N, n_objects]
    sols = solve_ik(robot, grasps["Top"].poses[i])   # grnfactory.robots.ik: [k <= 8, dof]
    rep = world.check(sols, allow_touch=obj.id)      # stage 3: in_collision / objects / self_collision
    world.check(q_path, attached=Attachment(tcp_T_box, half_extents, ignore=(obj.id, obj.frame_id)))

The kinematics, grasp and collision modules need numpy (+ numba for the kernels, imported on first
use); pybullet, fcl, trimesh and the IK libraries are imported lazily inside the functions using them.
"""

from grnfactory.robots.registry import get_robot, robot_names
from grnfactory.robots.robot import GraspParams, GripperParams, Robot

__all__ = ["GraspParams", "GripperParams", "Robot", "get_robot", "robot_names"]
