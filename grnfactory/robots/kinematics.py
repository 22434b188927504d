"""Vectorised forward kinematics over a URDF tree (numpy only).

The tree is collapsed once: every link pose is ``M[k] @ C`` where ``M[k]`` is the frame right after
planning joint ``k`` (or the root for links that no planning joint moves) and ``C`` a constant.
Non-planning joints (fingers, the other arm, the head) are frozen at given values, mimic joints
follow their leader. So FK of B configurations costs ``dof`` batched 4x4 products plus one batched
product per requested link.
"""

from __future__ import annotations

import numpy as np

from grnfactory.errors import RobotError
from grnfactory.robots.urdf import UrdfJoint, UrdfModel


def _joint_motion(joint: UrdfJoint, value: float) -> np.ndarray:
    """4x4 motion of one joint at ``value`` (rad or m), in the joint frame."""
    return _joint_motion_batch(joint.type, joint.axis, np.array([value]))[0]


def _joint_motion_batch(jtype: str, axis: np.ndarray, values: np.ndarray) -> np.ndarray:
    """[B,4,4] motions of a joint for values [B]."""
    B = values.shape[0]
    T = np.zeros((B, 4, 4))
    T[:, 3, 3] = 1.0
    if jtype in ("revolute", "continuous"):
        x, y, z = axis
        c, s = np.cos(values), np.sin(values)
        C = 1.0 - c
        T[:, 0, 0] = c + x * x * C
        T[:, 0, 1] = x * y * C - z * s
        T[:, 0, 2] = x * z * C + y * s
        T[:, 1, 0] = y * x * C + z * s
        T[:, 1, 1] = c + y * y * C
        T[:, 1, 2] = y * z * C - x * s
        T[:, 2, 0] = z * x * C - y * s
        T[:, 2, 1] = z * y * C + x * s
        T[:, 2, 2] = c + z * z * C
    elif jtype == "prismatic":
        T[:, 0, 0] = T[:, 1, 1] = T[:, 2, 2] = 1.0
        T[:, :3, 3] = axis[None, :] * values[:, None]
    elif jtype == "fixed":
        T[:, 0, 0] = T[:, 1, 1] = T[:, 2, 2] = 1.0
    else:
        raise RobotError(f"unsupported joint type {jtype!r}")
    return T


class KinematicTree:
    """FK of a URDF with some joints planned and the others frozen.

    Args:
        model: the parsed URDF.
        planning_joints: names of the planned joints, in configuration order.
        frozen: values (rad/m) of other movable joints; absent ones are 0 clipped into limits.
            Mimic joints follow their leader's (planned or frozen) value.

    Attributes:
        link_names: every link of the URDF, in topological order (root first).
        link_frame: [L] index of the moving frame each link hangs from (-1 = root/static).
        link_offset: [L,4,4] constant transform from that moving frame to the link.
        joint_parent_frame: [dof] moving frame each planning joint hangs from (-1 = root).
        joint_offset: [dof,4,4] constant transform from that frame to the joint origin.
    """

    def __init__(self, model: UrdfModel, planning_joints: tuple[str, ...], frozen: dict[str, float]) -> None:
        self.model = model
        self.planning_joints = tuple(planning_joints)
        for pj in planning_joints:
            if pj not in model.joints or model.joints[pj].type == "fixed":
                raise RobotError(f"{model.name}: no movable joint {pj!r}")
        pidx = {j: i for i, j in enumerate(planning_joints)}
        values: dict[str, float] = {}
        for name, j in model.joints.items():
            if j.type == "fixed" or name in pidx or j.mimic is not None:
                continue
            v = float(frozen.get(name, 0.0))
            if j.type != "continuous" and j.lower is not None and j.upper is not None and j.lower <= j.upper:
                v = min(max(v, j.lower), j.upper)
            values[name] = v
        for name, j in model.joints.items():
            if j.mimic is not None:
                lead, mult, off = j.mimic
                if lead in pidx:
                    raise RobotError(f"{model.name}: mimic of a planning joint {lead!r} is not supported")
                values[name] = mult * values.get(lead, 0.0) + off
        self.frozen_values = values

        # topological order
        children: dict[str, list[str]] = {}
        for j in model.joints.values():
            children.setdefault(j.parent, []).append(j.name)
        order = [model.root]
        frame_of = {model.root: -1}
        offset_of = {model.root: np.eye(4)}
        jp_frame = [0] * len(planning_joints)
        jp_off = [np.eye(4)] * len(planning_joints)
        stack = [model.root]
        while stack:
            link = stack.pop(0)
            for jn in children.get(link, []):
                j = model.joints[jn]
                base_off = offset_of[link] @ j.origin
                if jn in pidx:
                    k = pidx[jn]
                    jp_frame[k] = frame_of[link]
                    jp_off[k] = base_off
                    frame_of[j.child] = k
                    offset_of[j.child] = np.eye(4)
                else:
                    motion = _joint_motion(j, values.get(jn, 0.0)) if j.type != "fixed" else np.eye(4)
                    frame_of[j.child] = frame_of[link]
                    offset_of[j.child] = base_off @ motion
                order.append(j.child)
                stack.append(j.child)
        # planning joints must come in an order where each one's parent frame is computed first
        for k, f in enumerate(jp_frame):
            if f >= k:
                raise RobotError(f"{model.name}: planning joints must be listed root to tip")
        self.link_names: tuple[str, ...] = tuple(order)
        self.link_index = {n: i for i, n in enumerate(order)}
        self.link_frame = np.array([frame_of[n] for n in order], dtype=np.int64)
        self.link_offset = np.stack([offset_of[n] for n in order])
        self.joint_parent_frame = np.array(jp_frame, dtype=np.int64)
        self.joint_offset = np.stack(jp_off)
        self._types = [model.joints[j].type for j in planning_joints]
        self._axes = [model.joints[j].axis for j in planning_joints]
        # Rodrigues terms per joint: R = c I + s [a]x + (1 - c) a a^T
        self._K = np.stack([np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]]) for a in self._axes])
        self._aaT = np.stack([np.outer(a, a) for a in self._axes])
        self._prismatic = np.array([t == "prismatic" for t in self._types])
        self._axes_arr = np.stack(self._axes).astype(np.float64)
        #: compute frames with the numba kernel (same maths; the numpy path is kept as reference)
        self.use_numba = True

    @property
    def dof(self) -> int:
        return len(self.planning_joints)

    def frames(self, q: np.ndarray) -> np.ndarray:
        """Moving frames [B, dof+1, 4, 4] in the root frame: entry k (< dof) is the frame right after
        planning joint k; the last entry is the root (identity), so frame index -1 selects it."""
        q = np.atleast_2d(np.asarray(q, dtype=np.float64))
        if q.ndim != 2 or q.shape[1] != self.dof:
            raise RobotError(f"configuration has {q.shape[-1]} values, robot has {self.dof} joints")
        B = q.shape[0]
        F = np.empty((B, self.dof + 1, 4, 4))
        if self.use_numba:
            from grnfactory.robots._fk_kernel import fk_frames

            fk_frames(
                np.ascontiguousarray(q), self._prismatic, self._axes_arr, self.joint_offset, self.joint_parent_frame, F
            )
            return F
        F[:, self.dof] = np.eye(4)
        eye3 = np.eye(3)
        for k in range(self.dof):
            parent = F[:, self.joint_parent_frame[k]]
            M = np.zeros((B, 4, 4))
            M[:, 3, 3] = 1.0
            v = q[:, k, None, None]
            if self._types[k] == "prismatic":
                M[:, :3, :3] = eye3
                M[:, :3, 3] = self._axes[k][None, :] * q[:, k, None]
            else:
                c, s_ = np.cos(v), np.sin(v)
                M[:, :3, :3] = c * eye3 + s_ * self._K[k] + (1.0 - c) * self._aaT[k]
            F[:, k] = parent @ (self.joint_offset[k] @ M)
        return F

    def link_poses(self, q: np.ndarray, links: np.ndarray | None = None) -> np.ndarray:
        """Poses [B, L, 4, 4] of ``links`` (indices into link_names; all by default)."""
        F = self.frames(q)
        idx = np.arange(len(self.link_names)) if links is None else np.asarray(links)
        return F[:, self.link_frame[idx]] @ self.link_offset[idx][None]
