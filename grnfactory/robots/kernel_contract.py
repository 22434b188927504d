"""The contract of the collision kernel (``_sphere_kernels.check_spheres``), named.

The numba kernel takes its arrays positionally (numba compiles one signature per argument layout);
this module is the one place that knows that order. Callers describe the robot side once as a
:class:`KernelGeometry` (the arm's :class:`~grnfactory.robots.collision.SphereModel`, or the hand
alone for gripper checks), the obstacles as :class:`KernelBoxes`, and call :func:`check_spheres`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class KernelGeometry:
    """Robot spheres and collision triangles grouped by collision link, in the kernel's layout.

    S spheres, T triangle entries, L links, P self-collision pairs; "moving frame" is the frame index
    into the ``frames`` array given to :func:`check_spheres` (dof = root).
    """

    s_frame: np.ndarray  # [S] int64 moving frame of each sphere
    s_local: np.ndarray  # [S,3] sphere centres in their moving frame (m)
    s_rad: np.ndarray  # [S] radii (m)
    s_tfirst: np.ndarray  # [S] int64 first triangle entry of the sphere in ``tri``
    s_tcount: np.ndarray  # [S] int64 its number of triangle entries
    tri: np.ndarray  # [T,3,3] triangles in the sphere's moving frame (m)
    tc: np.ndarray  # [T,3] triangle bounding-sphere centres (moving frame)
    tr: np.ndarray  # [T] their radii
    tid: np.ndarray  # [T] int64 robot-wide id of the mesh face (a face listed under several spheres)
    l_first: np.ndarray  # [L] int64 first sphere of each link
    l_count: np.ndarray  # [L] int64 its number of spheres
    l_bc: np.ndarray  # [L,3] link bounding-ball centre (moving frame)
    l_br: np.ndarray  # [L] link bounding-ball radius
    l_frame: np.ndarray  # [L] int64 moving frame of each link
    pairs: np.ndarray  # [P,2] int64 self-collision link pairs ([0,2]: no self-collision phase)
    s_lo: np.ndarray  # [S,3] bounding box of each sphere's triangles ([0,3]: no filter)
    s_hi: np.ndarray  # [S,3]

    @property
    def n_links(self) -> int:
        return len(self.l_first)


@dataclass(frozen=True)
class KernelBoxes:
    """N oriented boxes: centres [N,3], rotations [N,3,3], half extents [N,3] (robot base frame, m)."""

    centre: np.ndarray
    rotation: np.ndarray
    half_extents: np.ndarray


def check_spheres(
    geom: KernelGeometry,
    frames: np.ndarray,
    allowed: np.ndarray,
    boxes: KernelBoxes,
    exact: bool,
    first_hit: bool = False,
    pad: np.ndarray | None = None,
    pad_pair: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Per-object collisions [B,N] and self-collision [B] of the robot at ``frames`` [B,F,4,4].

    ``allowed`` [L,N]: link-object pairs that are checked. ``exact``: sphere hits are confirmed on the
    triangles. ``first_hit``: stop a configuration at its first collision (only the verdict "any" is
    then exact). ``pad`` [B,L] / ``pad_pair`` [B,P] (m): swept-volume bounds (robots.certify); None
    for none, which gives verdicts bit-identical to the unpadded kernel.
    """
    from grnfactory.robots import _sphere_kernels

    B, N = len(frames), len(boxes.centre)
    out_obj = np.zeros((B, N), dtype=np.bool_)
    out_self = np.zeros(B, dtype=np.bool_)
    _sphere_kernels.check_spheres(
        frames,
        geom.s_frame,
        geom.s_local,
        geom.s_rad,
        geom.s_tfirst,
        geom.s_tcount,
        geom.tri,
        geom.tc,
        geom.tr,
        geom.tid,
        geom.l_first,
        geom.l_count,
        geom.l_bc,
        geom.l_br,
        geom.l_frame,
        allowed,
        boxes.centre,
        boxes.rotation,
        boxes.half_extents,
        geom.pairs,
        geom.s_lo,
        geom.s_hi,
        exact,
        out_obj,
        out_self,
        first_hit,
        np.zeros((0, geom.n_links)) if pad is None else pad,
        np.zeros((0, len(geom.pairs))) if pad_pair is None else pad_pair,
    )
    return out_obj, out_self
