"""Axis-aligned grasp candidates of a box (paper §3.1; formats.md §3).

Convention (decided here, used everywhere): a grasp type's axis names the FACE ENTERED, i.e. the
side of the object the gripper comes from -- "the side from which the object is grasped" (paper
§3.1). In the object frame:

    Top  +z face   approach direction -z (downwards)
    Front +x face  approach -x          Rear  -x face  approach +x
    Left  +y face  approach -y          Right -y face  approach +y

The approach direction is the TCP's +z axis (palm -> fingertips). Because the types are tied to
the object frame, a yaw of +pi/2 (the published augmentation) maps the new +x face onto the old +y
face, etc., which is exactly the published label permutation Front<-Left, Rear<-Right,
Right<-Front, Left<-Rear (Top unchanged). For an object at yaw 0 in front of the robot (robot
facing +x) the face looking at the robot is -x, i.e. ``Rear``.

Candidates: TCP positions on a grid over the face (``ceil(extent / spacing)`` cells per face axis,
at least 1, at most ``max_per_axis``, kept ``edge_margin`` inside the face edges), times
``orientations`` finger directions (closing along each face axis). The TCP sits at depth
``d = min(extent_along_axis / 2, palm_depth - depth_margin)`` inside the face, so the palm stays
outside the object for objects up to the finger length; the fingers may touch the object
(``allow_touch``). The pre-grasp is the grasp moved back by ``standoff`` against the approach.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from grnfactory.labels import GRASP_TYPES
from grnfactory.robots.robot import Robot
from grnfactory.scene import SceneObject

#: grasp type -> (index of the face-normal axis in the object frame, sign)
GRASP_AXES: dict[str, tuple[int, int]] = {
    "Top": (2, +1),
    "Front": (0, +1),
    "Rear": (0, -1),
    "Right": (1, -1),
    "Left": (1, +1),
}


@dataclass(frozen=True)
class GraspSet:
    """Candidates of one grasp type of one object (robot scene frame).

    Attributes:
        grasp_type: one of GRASP_TYPES.
        poses: [N,4,4] TCP poses at the grasp.
        pregrasp: [N,4,4] TCP poses at the standoff (poses shifted by -standoff * approach).
        approach: [3] unit approach direction (the TCP z axis of every candidate).
        depth: grasp depth (m) of the TCP below the entered face.
    """

    grasp_type: str
    poses: np.ndarray
    pregrasp: np.ndarray
    approach: np.ndarray
    depth: float

    def __len__(self) -> int:
        return len(self.poses)


def object_pose_matrix(obj: SceneObject) -> np.ndarray:
    """[4,4] pose of the object's box frame in the scene frame (centre, yaw about +z)."""
    p = obj.abs_pose
    c, s = math.cos(p.yaw), math.sin(p.yaw)
    T = np.eye(4)
    T[:3, :3] = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
    T[:3, 3] = (p.x, p.y, p.z)
    return T


def _axis_positions(extent: float, spacing: float, max_n: int, margin: float) -> np.ndarray:
    n = int(min(max(1, math.ceil(extent / spacing - 1e-9)), max_n))
    usable = max(extent - 2 * margin, 0.0)
    if n == 1 or usable == 0.0:
        return np.zeros(1)
    # cell centres of n equal cells over the usable span
    return -usable / 2 + usable * (np.arange(n) + 0.5) / n


def sample_grasps(obj: SceneObject, robot: Robot) -> dict[str, GraspSet]:
    """Grasp candidates of every type for ``obj`` (deterministic), keyed in GRASP_TYPES order."""
    gp = robot.grasp_params
    dims = np.asarray(obj.dimensions, dtype=np.float64)
    T_obj = object_pose_matrix(obj)
    out: dict[str, GraspSet] = {}
    for gtype in GRASP_TYPES:
        ax, sign = GRASP_AXES[gtype]
        n = np.zeros(3)
        n[ax] = sign  # outward face normal, object frame
        tangents = [k for k in range(3) if k != ax]
        depth = float(min(dims[ax] / 2.0, robot.gripper.palm_depth - gp.depth_margin))
        pu = _axis_positions(dims[tangents[0]], gp.spacing, gp.max_per_axis, gp.edge_margin)
        pv = _axis_positions(dims[tangents[1]], gp.spacing, gp.max_per_axis, gp.edge_margin)
        z = -n  # approach
        local = []
        for closing_axis in tangents[: max(1, min(2, gp.orientations))]:
            y = np.zeros(3)
            y[closing_axis] = 1.0
            x = np.cross(y, z)
            R = np.stack([x, y, z], axis=1)
            for a in pu:
                for b in pv:
                    p = n * (dims[ax] / 2.0 - depth)
                    p[tangents[0]] += a
                    p[tangents[1]] += b
                    T = np.eye(4)
                    T[:3, :3] = R
                    T[:3, 3] = p
                    local.append(T)
        poses = T_obj[None] @ np.stack(local)
        approach = T_obj[:3, :3] @ z
        pre = poses.copy()
        pre[:, :3, 3] -= gp.standoff * approach[None, :]
        out[gtype] = GraspSet(gtype, poses, pre, approach, depth)
    return out


def approach_path(grasp_set: GraspSet, index: int, step: float = 0.01) -> np.ndarray:
    """TCP poses [T,4,4] from pre-grasp to grasp of candidate ``index``, at most ``step`` m apart."""
    a, b = grasp_set.pregrasp[index], grasp_set.poses[index]
    dist = float(np.linalg.norm(b[:3, 3] - a[:3, 3]))
    n = max(2, int(math.ceil(dist / step)) + 1)
    t = np.linspace(0.0, 1.0, n)
    P = np.repeat(a[None], n, axis=0)
    P[:, :3, 3] = a[:3, 3][None] + t[:, None] * (b[:3, 3] - a[:3, 3])[None]
    return P
