"""A small URDF reader: joints, links and collision geometry, as plain numpy data.

Pure Python + numpy (xml.etree); no pybullet. Only what kinematics and collision need is kept:
joint type, parent/child, origin (4x4), axis, limits, mimic; per link its collision shapes.
Mesh URIs ``package://...`` are resolved against a caller-given package root map.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from grnfactory.errors import RobotError


def _attr(el: ET.Element | None, name: str) -> str:
    """Attribute ``name`` of URDF element ``el``; a RobotError when the element or attribute is missing."""
    v = None if el is None else el.get(name)
    if v is None:
        raise RobotError(f"URDF: <{getattr(el, 'tag', '?')}> lacks the attribute {name!r}")
    return v


def rpy_to_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """URDF fixed-axis roll-pitch-yaw -> 3x3 rotation, R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def origin_matrix(elem: ET.Element | None) -> np.ndarray:
    """The 4x4 transform of an ``<origin xyz rpy>`` element (identity if absent)."""
    T = np.eye(4)
    if elem is None:
        return T
    xyz = [float(v) for v in (elem.get("xyz") or "0 0 0").split()]
    rpy = [float(v) for v in (elem.get("rpy") or "0 0 0").split()]
    T[:3, :3] = rpy_to_matrix(*rpy)
    T[:3, 3] = xyz
    return T


@dataclass(frozen=True)
class CollisionShape:
    """One ``<collision>`` element: kind in {mesh, box, cylinder, sphere}, its pose in the link frame.

    ``params``: box -> (sx, sy, sz) full sizes; cylinder -> (radius, length); sphere -> (radius,);
    mesh -> scale (sx, sy, sz). ``mesh_path`` is the resolved file for meshes.
    """

    kind: str
    origin: np.ndarray
    params: tuple[float, ...]
    mesh_path: Path | None = None


@dataclass(frozen=True)
class UrdfJoint:
    name: str
    type: str  # revolute, continuous, prismatic, fixed
    parent: str
    child: str
    origin: np.ndarray  # 4x4, child joint frame in the parent link frame
    axis: np.ndarray  # [3] unit, in the joint frame
    lower: float | None
    upper: float | None
    mimic: tuple[str, float, float] | None  # (joint, multiplier, offset)


@dataclass
class UrdfModel:
    name: str
    joints: dict[str, UrdfJoint]
    links: dict[str, list[CollisionShape]]
    root: str
    child_joint_of: dict[str, str] = field(default_factory=dict)  # link -> joint whose child it is

    def chain_to(self, link: str) -> list[str]:
        """Joint names from the root to ``link``, root first."""
        out: list[str] = []
        while link in self.child_joint_of:
            j = self.child_joint_of[link]
            out.append(j)
            link = self.joints[j].parent
        return out[::-1]


def _resolve(uri: str, package_roots: dict[str, Path], urdf_dir: Path) -> Path:
    if uri.startswith("package://"):
        rest = uri[len("package://") :]
        for prefix, root in package_roots.items():
            if rest.startswith(prefix):
                return root / rest[len(prefix) :].lstrip("/")
        raise RobotError(f"cannot resolve mesh URI {uri!r}")
    return (urdf_dir / uri).resolve()


def load_urdf(path: Path, package_roots: dict[str, Path]) -> UrdfModel:
    """Parse a URDF file. ``package_roots`` maps a ``package://`` prefix to a directory."""
    try:
        root_el = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise RobotError(f"cannot read URDF {path}: {exc}") from None
    links: dict[str, list[CollisionShape]] = {}
    for link in root_el.findall("link"):
        shapes = []
        for col in link.findall("collision"):
            geom = col.find("geometry")
            if geom is None or len(geom) == 0:
                continue
            g = geom[0]
            T = origin_matrix(col.find("origin"))
            if g.tag == "mesh":
                scale = tuple(float(v) for v in (g.get("scale") or "1 1 1").split())
                shapes.append(
                    CollisionShape("mesh", T, scale, _resolve(g.get("filename", ""), package_roots, path.parent))
                )
            elif g.tag == "box":
                shapes.append(CollisionShape("box", T, tuple(float(v) for v in g.get("size", "").split())))
            elif g.tag == "cylinder":
                shapes.append(CollisionShape("cylinder", T, (float(_attr(g, "radius")), float(_attr(g, "length")))))
            elif g.tag == "sphere":
                shapes.append(CollisionShape("sphere", T, (float(_attr(g, "radius")),)))
        links[_attr(link, "name")] = shapes
    joints: dict[str, UrdfJoint] = {}
    child_joint_of: dict[str, str] = {}
    for j in root_el.findall("joint"):
        lim = j.find("limit")
        mim = j.find("mimic")
        ax = j.find("axis")
        axis = np.array([float(v) for v in (_attr(ax, "xyz") if ax is not None else "1 0 0").split()])
        n = np.linalg.norm(axis)
        axis = axis / n if n > 0 else np.array([1.0, 0.0, 0.0])
        lower = float(_attr(lim, "lower")) if lim is not None and lim.get("lower") is not None else None
        upper = float(_attr(lim, "upper")) if lim is not None and lim.get("upper") is not None else None
        joint = UrdfJoint(
            name=_attr(j, "name"),
            type=_attr(j, "type"),
            parent=_attr(j.find("parent"), "link"),
            child=_attr(j.find("child"), "link"),
            origin=origin_matrix(j.find("origin")),
            axis=axis,
            lower=lower,
            upper=upper,
            mimic=(_attr(mim, "joint"), float(mim.get("multiplier", 1.0)), float(mim.get("offset", 0.0)))
            if mim is not None
            else None,
        )
        joints[joint.name] = joint
        child_joint_of[joint.child] = joint.name
    roots = [l for l in links if l not in child_joint_of]
    if len(roots) != 1:
        raise RobotError(f"URDF {path} has {len(roots)} root links")
    return UrdfModel(
        name=root_el.get("name", ""), joints=joints, links=links, root=roots[0], child_joint_of=child_joint_of
    )
