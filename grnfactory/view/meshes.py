"""Triangle meshes for the viewer and the prediction picture: scene boxes and robot links.

Robot geometry is the URDF's collision geometry (meshes through trimesh, boxes/cylinders/spheres
generated), in each link's frame; the kinematic tree is exported joint by joint so that the page can
run forward kinematics itself (a trajectory then costs ``dof`` numbers per state, not a mesh).
Everything is in the scene frame (= the robot base frame, metres); no torch, no pybullet.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from grnfactory.errors import RobotError
from grnfactory.scene import SceneObject

#: corner signs of a box (8 corners) and its 12 triangles, outward-facing
_CORNERS = np.array([[sx, sy, sz] for sz in (-1, 1) for sy in (-1, 1) for sx in (-1, 1)], dtype=np.float64)
BOX_TRIANGLES = np.array(
    [
        [0, 2, 1],
        [1, 2, 3],
        [4, 5, 6],
        [5, 7, 6],
        [0, 1, 4],
        [1, 5, 4],
        [2, 6, 3],
        [3, 6, 7],
        [0, 4, 2],
        [2, 4, 6],
        [1, 3, 5],
        [3, 7, 5],
    ],
    dtype=np.int64,
)
#: the 12 edges of a box as corner index pairs
BOX_EDGES = np.array(
    [[0, 1], [1, 3], [3, 2], [2, 0], [4, 5], [5, 7], [7, 6], [6, 4], [0, 4], [1, 5], [2, 6], [3, 7]], dtype=np.int64
)


def pose_matrix(x: float, y: float, z: float, yaw: float) -> np.ndarray:
    """[4,4] transform of a planar pose (centre in m, yaw about +z in rad)."""
    c, s = math.cos(yaw), math.sin(yaw)
    T = np.eye(4)
    T[:3, :3] = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
    T[:3, 3] = (x, y, z)
    return T


def box_local_corners(dims: tuple[float, float, float] | np.ndarray) -> np.ndarray:
    """[8,3] corners of a box of full extents ``dims`` (m) centred at its own origin."""
    return _CORNERS * (np.asarray(dims, dtype=np.float64) / 2.0)


def box_corners(o: SceneObject) -> np.ndarray:
    """[8,3] corners of a scene object in the scene frame (m)."""
    T = pose_matrix(*o.abs_pose.as_tuple())
    return box_local_corners(o.dimensions) @ T[:3, :3].T + T[:3, 3]


@dataclass(frozen=True)
class LinkMesh:
    """One link's geometry in its own frame: vertices [V,3] (m), triangles [F,3] (indices)."""

    link: str
    vertices: np.ndarray
    faces: np.ndarray


def _primitive(kind: str, params: tuple[float, ...]) -> Any:
    import trimesh

    if kind == "box":
        return trimesh.creation.box(extents=params)
    if kind == "cylinder":
        return trimesh.creation.cylinder(radius=params[0], height=params[1], sections=16)
    if kind == "sphere":
        return trimesh.creation.icosphere(subdivisions=1, radius=params[0])
    raise RobotError(f"unsupported collision shape {kind!r}")


@functools.cache
def robot_link_meshes(robot_name: str) -> tuple[LinkMesh, ...]:
    """Collision geometry of every link of a registry robot, merged per link (link frame)."""
    import trimesh

    from grnfactory.robots.registry import get_robot

    model = get_robot(robot_name).tree.model
    out = []
    for link, shapes in model.links.items():
        verts, faces, n = [], [], 0
        for s in shapes:
            if s.kind == "mesh":
                try:
                    m: Any = trimesh.load(s.mesh_path, force="mesh")
                except (OSError, ValueError) as exc:
                    raise RobotError(f"cannot load mesh {s.mesh_path}: {exc}") from None
                # OBJ files repeat a vertex per face corner; merging them keeps the page small
                m = trimesh.Trimesh(m.vertices, m.faces, process=True)
                v = np.asarray(m.vertices, dtype=np.float64) * np.asarray(s.params, dtype=np.float64)
            else:
                m = _primitive(s.kind, s.params)
                v = np.asarray(m.vertices, dtype=np.float64)
            v = v @ s.origin[:3, :3].T + s.origin[:3, 3]
            verts.append(v)
            faces.append(np.asarray(m.faces, dtype=np.int64) + n)
            n += len(v)
        if verts:
            out.append(LinkMesh(link, np.concatenate(verts), np.concatenate(faces)))
    return tuple(out)


def robot_joint_values(robot_name: str, q: np.ndarray | None = None) -> dict[str, float]:
    """Every non-fixed joint's value (rad or m): frozen ones as the registry freezes them, planning
    joints at ``q`` (default: home). Mimic joints are not listed (they follow their leader)."""
    from grnfactory.robots.registry import get_robot

    robot = get_robot(robot_name)
    values = {k: float(v) for k, v in robot.tree.frozen_values.items() if robot.tree.model.joints[k].mimic is None}
    q = robot.home if q is None else np.asarray(q, dtype=np.float64)
    values.update({j: float(v) for j, v in zip(robot.joint_names, q)})
    return values


@functools.cache
def kinematic_chain(robot_name: str) -> dict[str, Any]:
    """The URDF tree as JSON-able data for forward kinematics in the page.

    Returns ``{"root": link, "joints": [...]}``, joints in topological order (a joint's parent link
    is reached before it), each ``{name, type, parent, child, origin (16 floats, row-major),
    axis (3), mimic: [leader, multiplier, offset] | null}``.
    """
    from grnfactory.robots.registry import get_robot

    model = get_robot(robot_name).tree.model
    children: dict[str, list[str]] = {}
    for j in model.joints.values():
        children.setdefault(j.parent, []).append(j.name)
    order, stack = [], [model.root]
    while stack:
        link = stack.pop(0)
        for jn in children.get(link, []):
            order.append(model.joints[jn])
            stack.append(model.joints[jn].child)
    return {
        "root": model.root,
        "joints": [
            {
                "name": j.name,
                "type": j.type,
                "parent": j.parent,
                "child": j.child,
                "origin": [round(float(v), 6) for v in j.origin.reshape(-1)],
                "axis": [float(v) for v in j.axis],
                "mimic": list(j.mimic) if j.mimic is not None else None,
            }
            for j in order
        ],
    }


def chain_fk(chain: dict[str, Any], values: dict[str, float]) -> dict[str, np.ndarray]:
    """Link poses {link: [4,4]} of a :func:`kinematic_chain` at joint ``values`` (the same maths the
    page runs; missing joints are 0, mimic joints follow their leader)."""
    T = {chain["root"]: np.eye(4)}
    for j in chain["joints"]:
        v = values.get(j["name"], 0.0)
        if j["mimic"] is not None:
            lead, mult, off = j["mimic"]
            v = mult * values.get(lead, 0.0) + off
        M = np.eye(4)
        a = np.asarray(j["axis"], dtype=np.float64)
        if j["type"] in ("revolute", "continuous"):
            K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
            M[:3, :3] = np.eye(3) + math.sin(v) * K + (1 - math.cos(v)) * (K @ K)
        elif j["type"] == "prismatic":
            M[:3, 3] = a * v
        T[j["child"]] = T[j["parent"]] @ np.asarray(j["origin"]).reshape(4, 4) @ M
    return T


def robot_mesh_at(
    robot_name: str, values: dict[str, float], base: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """The whole robot as one mesh at joint ``values``: vertices [V,3] (scene frame), faces [F,3]."""
    chain = kinematic_chain(robot_name)
    T = chain_fk(chain, values)
    B = np.eye(4) if base is None else base
    verts, faces, n = [], [], 0
    for lm in robot_link_meshes(robot_name):
        M = B @ T[lm.link]
        verts.append(lm.vertices @ M[:3, :3].T + M[:3, 3])
        faces.append(lm.faces + n)
        n += len(lm.vertices)
    return np.concatenate(verts), np.concatenate(faces)
