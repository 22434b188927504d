"""Certified joint segments (robots.certify): a thin plate between two checked states is caught."""

from __future__ import annotations

import math

import numpy as np
import pytest

from grnfactory.annotate.motion import analytic_jacobian
from grnfactory.planning import densify
from grnfactory.robots import get_robot
from grnfactory.robots.certify import Segment, certify_path, certify_segments, link_radii, split_polyline
from grnfactory.robots.collision import CollisionWorld, Pads, sphere_model
from grnfactory.robots.exact import ExactChecker
from grnfactory.scene import ObjectKind, Pose, Scene, SceneObject


def _plate_scene(robot, centre: np.ndarray, yaw: float, dims=(0.002, 0.006, 0.006)) -> Scene:
    """A 2 mm plate (thin along its yaw direction) at ``centre`` (robot frame); no base."""
    p = Pose(float(centre[0]), float(centre[1]), float(centre[2]), yaw)
    plate = SceneObject("obstacle0", ObjectKind.OBSTACLE, dims, p, p, "world", True, False)
    return Scene("scene_0", "test", robot.name, "test", 0, 0, (plate,))


def _vertices(robot, q: np.ndarray) -> np.ndarray:
    """World positions [B, V, 3] of every collision-triangle vertex of the moving links at q [B, dof]."""
    m = sphere_model(robot)
    fr = np.repeat(np.repeat(m.s_frame, m.s_tcount), 3)
    v = m.tri.reshape(-1, 3)[fr != robot.dof]
    fr = fr[fr != robot.dof]
    F = robot.tree.frames(q)[:, fr]
    return np.einsum("bnij,nj->bni", F[:, :, :3, :3], v) + F[:, :, :3, 3]


def _plate_between(robot, dense: np.ndarray):
    """(scene, q between dense states 2 and 3) with a 2 mm plate that some vertex crosses between
    those two dense states while every dense state is free (searched over the fastest vertices)."""
    w = _vertices(robot, dense[2:4])
    q_mid = 0.5 * (dense[2] + dense[3])
    p_mid = _vertices(robot, q_mid[None])[0]
    move = w[1] - w[0]
    order = np.argsort(-np.hypot(move[:, 0], move[:, 1]))
    for k in order[:3000]:
        scene = _plate_scene(robot, p_mid[k], math.atan2(move[k, 1], move[k, 0]))
        world = CollisionWorld(robot, scene)
        if not world.collides(dense).any() and world.collides(q_mid[None])[0]:
            return scene, q_mid
    raise AssertionError("no plate position found")


@pytest.mark.parametrize("name", ["panda", "pr2_right"])
def test_thin_plate_between_dense_states_is_caught(name: str) -> None:
    robot = get_robot(name)
    qa = np.asarray(robot.home, dtype=np.float64).copy()
    # every joint 0.05 rad in the direction that moves the TCP fastest sideways (torso stays)
    _, jac = analytic_jacobian(robot)(qa[None])
    sign = np.sign(jac[0, 1])
    if name.startswith("pr2"):
        sign[0] = 0.0
    qb = np.clip(qa + 0.05 * sign, robot.lower, robot.upper)
    dense = densify(np.stack([qa, qb]), 0.01)  # what a 0.01 rad discrete check samples
    scene, q_mid = _plate_between(robot, dense)
    world = CollisionWorld(robot, scene)
    assert not world.collides(dense).any()  # the discrete check misses the plate ...
    assert not ExactChecker(robot, scene).check(dense).in_collision.any()  # ... and so does the mesh checker
    assert world.collides(q_mid[None])[0]  # ... but a configuration between two dense states collides
    assert certify_path(world, np.stack([qa, qb])) is Segment.COLLIDES
    assert certify_path(world, dense) is Segment.COLLIDES
    assert certify_path(world, np.stack([qa, qb]), piece=0.012) is Segment.COLLIDES  # cut into 5 pieces
    # the same plate 0.3 m higher: the segment is certified free
    plate = scene.objects[0].abs_pose
    up = Pose(plate.x, plate.y, plate.z + 0.3, plate.yaw)
    far = Scene(
        "scene_0",
        "test",
        robot.name,
        "test",
        0,
        0,
        (SceneObject("obstacle0", ObjectKind.OBSTACLE, (0.002, 0.006, 0.006), up, up, "world", True, False),),
    )
    assert certify_path(CollisionWorld(robot, far), np.stack([qa, qb])) is Segment.FREE
    assert certify_path(CollisionWorld(robot, far), np.stack([qa, qb]), piece=0.012) is Segment.FREE


def test_split_polyline_keeps_the_vertices_and_bounds_the_pieces() -> None:
    path = np.array([[0.0, 0.0], [0.3, -0.1], [0.3, -0.1], [0.31, 0.0], [-1.0, 2.0]])
    cut = split_polyline(path, 0.05)
    assert np.max(np.abs(np.diff(cut, axis=0))) <= 0.05 + 1e-12
    # ceil(0.3 / 0.05) pieces, the zero segment, ceil(0.1 / 0.05), ceil(2.0 / 0.05), plus the start
    assert len(cut) == 1 + 6 + 1 + 2 + 40
    # the path's vertices are rows of the cut path, in order
    at = [0, 6, 7, 9, 49]
    np.testing.assert_array_equal(cut[at], path)
    # every cut point lies on its segment
    for i in range(len(at) - 1):
        a, b = path[i], path[i + 1]
        for q in cut[at[i] : at[i + 1] + 1]:
            assert np.allclose(np.cross(np.append(q - a, 0), np.append(b - a, 0)), 0, atol=1e-12)
    np.testing.assert_array_equal(split_polyline(path[:2], 1.0), path[:2])  # short enough: unchanged


def test_radii_bound_point_speeds() -> None:
    """r_jk bounds |dp/dq_j| of every collision vertex, checked by finite differences."""
    robot = get_robot("panda")
    m = sphere_model(robot)
    R = link_radii(robot)
    rng = np.random.default_rng(0)
    tri_frame = np.repeat(m.s_frame, m.s_tcount)
    link_of_sphere = np.repeat(np.arange(len(m.links)), m.l_count)
    tri_link = np.repeat(link_of_sphere, m.s_tcount)
    v = m.tri[:, 0]
    for q in robot.sample_configurations(20, rng):
        for j in range(robot.dof):
            dq = np.zeros(robot.dof)
            dq[j] = 1e-6
            F0, F1 = robot.tree.frames(np.stack([q, q + dq]))
            w0 = np.einsum("nij,nj->ni", F0[tri_frame, :3, :3], v) + F0[tri_frame, :3, 3]
            w1 = np.einsum("nij,nj->ni", F1[tri_frame, :3, :3], v) + F1[tri_frame, :3, 3]
            speed = np.linalg.norm(w1 - w0, axis=1) / 1e-6
            assert np.all(speed <= R[j, tri_link] + 1e-6)


def test_pad_none_and_zero_agree() -> None:
    """pad=None and an all-zero pad give the same verdicts (no pad = the unpadded kernel)."""
    from grnfactory.robots.testing import near_obstacle_configurations, random_box_scene

    robot = get_robot("panda")
    rng = np.random.default_rng(3)
    scene = random_box_scene(robot, rng)
    q = near_obstacle_configurations(robot, scene, 400, rng)
    w = CollisionWorld(robot, scene)
    zero = Pads(np.zeros((len(q), len(w.model.links))), np.zeros((len(q), len(w.model.pairs))))
    assert np.array_equal(w.collides(q), w.collides(q, pads=zero))
    v = certify_segments(w, q[:-1], q[1:])
    assert set(np.unique(v)) <= {int(s) for s in Segment}


def _link_points(robot, per_link: int = 40) -> list[tuple[int, np.ndarray]]:
    """Per collision link (moving frame, [V, 3] triangle vertices and sphere centres in that frame),
    at most ``per_link`` points (an evenly spaced subset)."""
    m = sphere_model(robot)
    out = []
    for k in range(len(m.links)):
        s = slice(m.l_first[k], m.l_first[k] + m.l_count[k])
        tris = [m.tri[m.s_tfirst[i] : m.s_tfirst[i] + m.s_tcount[i]].reshape(-1, 3) for i in range(s.start, s.stop)]
        pts = np.concatenate([m.s_local[s], *tris]) if m.l_count[k] else np.zeros((0, 3))
        if len(pts) > per_link:
            pts = pts[np.linspace(0, len(pts) - 1, per_link).astype(int)]
        out.append((int(m.l_frame[k]), pts))
    return out


def _world(F: np.ndarray, frame: int, pts: np.ndarray) -> np.ndarray:
    """[B, V, 3] points ``pts`` of moving ``frame`` at the frames F [B, dof+1, 4, 4]."""
    return np.einsum("bij,vj->bvi", F[:, frame, :3, :3], pts) + F[:, frame, None, :3, 3]


@pytest.mark.parametrize("name", ["panda", "pr2_right"])
def test_configuration_dependent_pads_bound_every_point_of_the_segment(name: str) -> None:
    """The midpoint pads of certification bound, for every state of a segment (sampled densely),
    how far each link's points move from the midpoint, how much the distance between two links of a
    self-collision pair changes, and how far the held box's corners move; and they are tighter than
    the configuration-independent pads (never looser)."""
    from grnfactory.robots.certify import segment_pads
    from grnfactory.robots.collision import Attachment

    robot = get_robot(name)
    m = sphere_model(robot)
    rng = np.random.default_rng(11)
    pts = _link_points(robot)
    T = np.eye(4)
    T[:3, 3] = (0.0, 0.0, 0.06)
    att = Attachment(T, (0.04, 0.05, 0.06), ())
    corners = (
        np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * 0.5 * np.array([0.08, 0.1, 0.12])
    )
    tcp_li = robot.tree.link_index[robot.gripper.tcp_link]
    box_frame = int(robot.tree.link_frame[tcp_li])
    frame_T_box = robot.tree.link_offset[tcp_li] @ robot.gripper.tcp_offset @ T
    box_pts = corners @ frame_T_box[:3, :3].T + frame_T_box[:3, 3]
    ts = np.linspace(0.0, 1.0, 41)
    ratios = []
    for trial, q in enumerate(robot.sample_configurations(8, rng)):
        step = 0.15 if trial % 2 else 0.02
        dq = rng.uniform(-step, step, robot.dof)
        qa = np.clip(q - dq / 2, robot.lower, robot.upper)
        qb = np.clip(q + dq / 2, robot.lower, robot.upper)
        mid, d = 0.5 * (qa + qb), qb - qa
        pads = segment_pads(robot, d[None], att, mid[None])
        old = segment_pads(robot, d[None], att)
        for got, bound in ((pads.links, old.links), (pads.pairs, old.pairs), (pads.attached, old.attached)):
            assert np.all(got <= bound * (1 + 1e-9) + 1e-12)
        ratios.append(pads.links.sum() / old.links.sum())
        F = robot.tree.frames(np.concatenate([mid[None], qa + ts[:, None] * d]))
        world = [_world(F, f, p) for f, p in pts]  # per link [1 + len(ts), V, 3]
        for k, w in enumerate(world):
            move = np.linalg.norm(w[1:] - w[:1], axis=2)
            assert move.size == 0 or move.max() <= pads.links[0, k], (k, move.max(), pads.links[0, k])
        for p, (i, k) in enumerate(m.pairs):
            a, b = world[i], world[k]
            if not a.shape[1] or not b.shape[1]:
                continue
            dist = np.linalg.norm(a[:, :, None] - b[:, None], axis=3)  # [S, Vi, Vk]
            change = np.abs(dist[1:] - dist[:1]).max()
            assert change <= pads.pairs[0, p], (i, k, change, pads.pairs[0, p])
        box = _world(F, box_frame, box_pts)
        assert np.linalg.norm(box[1:] - box[:1], axis=2).max() <= pads.attached[0]
        for k, w in enumerate(world):
            if not w.shape[1]:
                continue
            dist = np.linalg.norm(box[:, :, None] - w[:, None], axis=3)
            assert np.abs(dist[1:] - dist[:1]).max() <= pads.attached_links[0, k]
    assert np.mean(ratios) < 0.9, ratios  # the midpoint's geometry tightens the bound
