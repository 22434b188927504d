"""Exact collision checking on the URDF collision meshes with python-fcl (slow, reference).

Same API and rules as :class:`grnfactory.robots.collision.CollisionWorld` (static ground links vs
``base`` skipped, ``allow_touch`` for the fingers, disabled self-collision pairs, rigid link pairs
skipped); used by tests, benchmarks and ``grnfactory verify``. fcl and trimesh are imported here.
"""

from __future__ import annotations

import functools

import numpy as np

from grnfactory.errors import RobotError
from grnfactory.robots.collision import Attachment, CollisionReport, scene_boxes, sphere_model
from grnfactory.robots.robot import Robot
from grnfactory.scene import BASE_ID, Scene


@functools.cache
def _link_meshes(robot: Robot) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """{collision link: (vertices [V,3], faces [F,3])} in the link frame."""
    from grnfactory.robots.spheres.generate import link_mesh

    out = {}
    for link in sphere_model(robot).links:
        m = link_mesh(robot, link)
        out[link] = (np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces, dtype=np.int64))
    return out


def _bvh(verts: np.ndarray, faces: np.ndarray):
    import fcl

    m = fcl.BVHModel()
    m.beginModel(len(verts), len(faces))
    m.addSubModel(verts, faces)
    m.endModel()
    return m


def _tf(T: np.ndarray):
    import fcl

    return fcl.Transform(T[:3, :3], T[:3, 3])


class ExactChecker:
    """FCL mesh-vs-box and mesh-vs-mesh checker for one robot and scene (see module docstring)."""

    def __init__(self, robot: Robot, scene: Scene) -> None:
        import fcl

        self._fcl = fcl
        self.robot = robot
        self.scene = scene
        self.object_ids = tuple(o.id for o in scene.objects)
        model = sphere_model(robot)
        self.links = model.links
        meshes = _link_meshes(robot)
        self._geoms = [_bvh(*meshes[l]) for l in self.links]
        self._objs = [fcl.CollisionObject(g, fcl.Transform()) for g in self._geoms]
        c, R, h = scene_boxes(scene)
        self._boxes = []
        for k in range(len(c)):
            T = np.eye(4)
            T[:3, :3], T[:3, 3] = R[k], c[k]
            self._boxes.append(fcl.CollisionObject(fcl.Box(*(2 * h[k])), _tf(T)))
        self._box_c, self._box_h = c, h
        self._box_r = np.linalg.norm(h, axis=1)
        self._link_r = np.array([np.max(np.linalg.norm(meshes[l][0], axis=1)) for l in self.links])
        pairs = np.array([tuple(p) for p in model.pairs], dtype=np.int64).reshape(-1, 2)
        self._pair_i, self._pair_j = pairs[:, 0], pairs[:, 1]  # self-collision link pairs
        self._pair_r = self._link_r[self._pair_i] + self._link_r[self._pair_j]
        base_k = self.object_ids.index(BASE_ID) if BASE_ID in self.object_ids else -1
        # link-box pairs never tested: the static ground links against ``base``
        self._never = np.zeros((len(self.links), len(self._boxes)), dtype=bool)
        if base_k >= 0:
            self._never[[i for i, l in enumerate(self.links) if l in robot.static_ground_links], base_k] = True
        self._finger = [i for i, l in enumerate(self.links) if l in robot.gripper.finger_links]
        self._hand = [i for i, l in enumerate(self.links) if l in robot.gripper.hand_links]
        self._req = fcl.CollisionRequest()

    def _collide(self, a, b) -> bool:
        res = self._fcl.CollisionResult()
        return self._fcl.collide(a, b, self._req, res) > 0

    def _touch_index(self, allow_touch: str | None) -> int:
        if allow_touch is None:
            return -1
        if allow_touch not in self.object_ids:
            raise RobotError(f"allow_touch: no object {allow_touch!r} in {self.scene.scene_id}")
        return self.object_ids.index(allow_touch)

    def _skip(self, touch: int) -> np.ndarray:
        """[L, N] bool: link-box pairs not tested (static ground links vs ``base``, and the fingers
        vs the allow_touch object ``touch``, -1 for none)."""
        if touch < 0:
            return self._never
        skip = self._never.copy()
        skip[self._finger, touch] = True
        return skip

    def _links_vs_boxes(self, P: np.ndarray, rows: list[int], touch: int) -> np.ndarray:
        """Links ``rows`` at poses P [B, L, 4, 4] against every box: hit [B, N]. One bounding-sphere
        reject for every (state, link, box) at once; only the pairs it leaves get the mesh test."""
        B, L, N = len(P), len(self.links), len(self._boxes)
        hit = np.zeros((B, N), dtype=bool)
        near = np.zeros((B, L, N), dtype=bool)
        if N and rows:
            pos = P[:, rows][:, :, :3, 3]  # [B, R, 3]
            d = np.linalg.norm(pos[:, :, None, :] - self._box_c[None, None], axis=-1)
            reach = self._link_r[rows][None, :, None] + self._box_r[None, None, :]
            near[:, rows] = (d <= reach) & ~self._skip(touch)[rows][None]
        for b in range(B):
            for i in np.flatnonzero(near[b].any(axis=1)):
                self._objs[i].setTransform(_tf(P[b, i]))
            for k in np.flatnonzero(near[b].any(axis=0)):
                hit[b, k] = any(self._collide(self._objs[i], self._boxes[k]) for i in np.flatnonzero(near[b, :, k]))
        return hit

    def check(
        self, q: np.ndarray, attached: Attachment | None = None, allow_touch: str | None = None
    ) -> CollisionReport:
        q = np.atleast_2d(np.asarray(q, dtype=np.float64))
        touch = self._touch_index(allow_touch)
        P = self.robot.link_poses(q, list(self.links))
        B = len(q)
        selfc = np.zeros(B, dtype=bool)
        rows = list(range(len(self.links)))
        objs = self._links_vs_boxes(P, rows, touch)
        # self-collision: the same bounding-sphere reject for every (state, link pair) at once
        pos = P[..., :3, 3]  # [B, L, 3]
        pi, pj = self._pair_i, self._pair_j
        near_pair = np.linalg.norm(pos[:, pi] - pos[:, pj], axis=-1) <= self._pair_r[None]  # [B, M]
        for b in range(B):
            ii, jj = pi[near_pair[b]], pj[near_pair[b]]
            for i in {*ii.tolist(), *jj.tolist()}:
                self._objs[i].setTransform(_tf(P[b, i]))
            selfc[b] = any(self._collide(self._objs[i], self._objs[j]) for i, j in zip(ii, jj, strict=True))
        if attached is not None:
            fcl = self._fcl
            T = self.robot.tcp_pose(q) @ attached.tcp_T_box
            box = fcl.CollisionObject(fcl.Box(*(2 * np.asarray(attached.half_extents))), fcl.Transform())
            arm = [i for i in rows if i not in self._hand]
            for b in range(B):
                box.setTransform(_tf(T[b]))
                for k, other in enumerate(self._boxes):
                    if self.object_ids[k] not in attached.ignore and self._collide(box, other):
                        objs[b, k] = True
                for i in arm:
                    self._objs[i].setTransform(_tf(P[b, i]))
                    if self._collide(box, self._objs[i]):
                        selfc[b] = True
                        break
        return CollisionReport(objs.any(axis=1) | selfc, objs, selfc)

    def check_gripper(self, tcp_poses: np.ndarray, allow_touch: str | None = None) -> np.ndarray:
        T = np.asarray(tcp_poses, dtype=np.float64).reshape(-1, 4, 4)
        touch = self._touch_index(allow_touch)
        home = self.robot.home[None]
        Ph = self.robot.link_poses(home, list(self.links))[0]
        inv = np.linalg.inv(self.robot.tcp_pose(home)[0])
        rel = {i: inv @ Ph[i] for i in self._hand}
        poses = np.tile(np.eye(4), (len(T), len(self.links), 1, 1))
        for i in self._hand:
            poses[:, i] = T @ rel[i]
        return self._links_vs_boxes(poses, self._hand, touch)
