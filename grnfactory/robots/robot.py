"""The Robot: planning joints, limits, home, frames, gripper and grasp parameters, and FK.

Frames: all poses are in the SCENE frame of the robot (``base_frame``): ``panda_link0`` for the
Panda, ``base_footprint`` (ground z = 0) for both PR2 arms. ``scene_to_planning_frame`` maps scene
coordinates into the frame the learning/export code expresses a scene in (identity for the Panda;
for a PR2 arm the frame of that arm's shoulder at torso height 0, axes parallel to base_footprint).

The TCP (tool centre point, the grasp frame) is between the fingertips with the convention
z = approach direction (from the palm towards the object), y = finger closing direction,
x = y cross z.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from grnfactory.planning.result import JOINT_LIMIT_TOL
from grnfactory.robots.kinematics import KinematicTree


@dataclass(frozen=True)
class GripperParams:
    """Gripper geometry (metres).

    Attributes:
        max_opening: distance between the finger pads when fully open.
        opening: the opening the fingers are frozen at for planning.
        finger_length: length of the fingers along the approach axis, from the palm face to the tips.
        palm_depth: distance along +z_tcp from the palm face to the TCP (the palm is at
            z_tcp = -palm_depth); the grasp depth stays below it so the palm never touches the target.
        tcp_link: the URDF link the TCP is rigidly attached to; tcp_offset [4,4] its pose there.
        finger_links: links that may touch the grasped object (``allow_touch``).
        hand_links: the links of the hand (palm + fingers), for ``check_gripper``.
    """

    max_opening: float
    opening: float
    finger_length: float
    palm_depth: float
    tcp_link: str
    tcp_offset: np.ndarray
    finger_links: tuple[str, ...]
    hand_links: tuple[str, ...]


@dataclass(frozen=True)
class GraspParams:
    """Grasp sampling parameters (metres).

    Attributes:
        spacing: nominal distance between neighbouring grasp positions on a face; the grid has
            ceil(extent / spacing) cells per face axis (at least 1), capped at ``max_per_axis``,
            so the number of candidates grows with the object size.
        max_per_axis: cap on positions per face axis.
        edge_margin: TCP positions stay this far inside the face edges (when the face allows).
        orientations: finger orientations about the approach axis (1 or 2: closing along each of the
            two face axes).
        standoff: pre-grasp distance from the grasp pose, backwards along the approach axis.
        depth_margin: the grasp depth is at most palm_depth - depth_margin.
    """

    spacing: float = 0.04
    max_per_axis: int = 3
    edge_margin: float = 0.01
    orientations: int = 2
    standoff: float = 0.10
    depth_margin: float = 0.01


@dataclass(eq=False)  # identity hash: robots are cached singletons and used as cache keys
class Robot:
    """A robot arm as the annotator sees it. See the module docstring for frames.

    Attributes:
        name: registry name.
        joint_names: planning joints (PR2 arms: torso_lift_joint first).
        lower, upper: [dof] joint limits (rad or m); continuous joints get explicit bounds.
        home: [dof] home configuration, collision-free in an empty scene.
        base_frame: URDF link the scene is expressed in.
        scene_to_planning_frame: [4,4], p_planning = T @ p_scene.
        gripper, grasp_params: see their classes.
        tree: the kinematic tree (link_names, FK).
        sphere_file: name of the sphere model in grnfactory/robots/spheres/.
        ik_backend: "geofik" or "pr2-ikfast"; ik_arm: "right"/"left" for the PR2.
        self_collision_disabled: link pairs never checked against each other.
        static_ground_links: links that stand on the ground (not checked against the ``base`` object).
    """

    name: str
    joint_names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    home: np.ndarray
    base_frame: str
    scene_to_planning_frame: np.ndarray
    gripper: GripperParams
    grasp_params: GraspParams
    tree: KinematicTree
    sphere_file: str
    ik_backend: str
    ik_arm: str = ""
    self_collision_disabled: frozenset[frozenset[str]] = field(default_factory=frozenset)
    static_ground_links: tuple[str, ...] = ()
    description: str = ""

    @property
    def dof(self) -> int:
        return len(self.joint_names)

    @property
    def link_names(self) -> tuple[str, ...]:
        return self.tree.link_names

    def link_index(self, link: str) -> int:
        return self.tree.link_index[link]

    def link_poses(self, q: np.ndarray, links: list[str] | None = None) -> np.ndarray:
        """Poses [B, L, 4, 4] of ``links`` (default: all of ``link_names``) for q [B, dof]."""
        idx = None if links is None else np.array([self.tree.link_index[n] for n in links])
        return self.tree.link_poses(q, idx)

    def fk(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """Every link's pose: {link name: [B, 4, 4]} for q [B, dof]."""
        P = self.tree.link_poses(q)
        return {n: P[:, i] for i, n in enumerate(self.tree.link_names)}

    def tcp_pose(self, q: np.ndarray) -> np.ndarray:
        """TCP poses [B, 4, 4] (scene frame) for q [B, dof]."""
        i = self.tree.link_index[self.gripper.tcp_link]
        return self.tree.link_poses(q, np.array([i]))[:, 0] @ self.gripper.tcp_offset

    def in_limits(self, q: np.ndarray, tol: float = JOINT_LIMIT_TOL) -> np.ndarray:
        """[B] bool: every joint within [lower, upper] (+- tol)."""
        q = np.atleast_2d(q)
        return np.all((q >= self.lower - tol) & (q <= self.upper + tol), axis=1)

    def sample_configurations(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """[n, dof] uniform in the joint limits."""
        return rng.uniform(self.lower, self.upper, size=(n, self.dof))
