"""Grasps checked geometrically; every IK solution checked by FK; permutation under pi/2."""

from __future__ import annotations

import math

import numpy as np
import pytest

from grnfactory.labels import GRASP_TYPES
from grnfactory.robots import get_robot
from grnfactory.robots.grasps import GRASP_AXES, object_pose_matrix, sample_grasps
from grnfactory.robots.ik import DISTINCT_DIST, rotation_angle, solve_ik
from grnfactory.scene import ObjectKind, Pose, SceneObject


def _obj(dims, pose: Pose) -> SceneObject:
    return SceneObject("object0", ObjectKind.MOVABLE, dims, pose, pose, "base", False, False)


@pytest.mark.parametrize("name", ["panda", "pr2_right"])
def test_grasp_geometry(name: str) -> None:
    robot = get_robot(name)
    rng = np.random.default_rng(11)
    for _ in range(5):
        dims = tuple(rng.uniform(0.03, 0.25, 3))
        o = _obj(dims, Pose(*rng.uniform(0.3, 0.8, 3), rng.uniform(-math.pi, math.pi)))
        T_obj = object_pose_matrix(o)
        inv = np.linalg.inv(T_obj)
        gs = sample_grasps(o, robot)
        assert list(gs) == list(GRASP_TYPES)
        for g, s in gs.items():
            ax, sign = GRASP_AXES[g]
            assert len(s) >= 1
            loc = inv[None] @ s.poses
            # approach axis = TCP z = -(face normal), in the object frame
            np.testing.assert_allclose(loc[:, :3, 2], np.tile(-sign * np.eye(3)[ax], (len(s), 1)), atol=1e-12)
            np.testing.assert_allclose(s.poses[:, :3, 2], np.tile(s.approach, (len(s), 1)), atol=1e-12)
            # closing direction along one of the two face axes; rotation proper
            assert np.all(np.abs(np.linalg.det(loc[:, :3, :3]) - 1) < 1e-9)
            assert np.all(np.abs(loc[:, ax, 1]) < 1e-12)
            # TCP inside the object's face region, at the grasp depth below the face
            p = loc[:, :3, 3]
            half = np.asarray(dims) / 2
            assert np.all(np.abs(p) <= half + 1e-12)
            np.testing.assert_allclose(sign * p[:, ax], half[ax] - s.depth, atol=1e-12)
            assert s.depth <= robot.gripper.palm_depth - robot.grasp_params.depth_margin + 1e-12
            # pre-grasp: same orientation, standoff back along the approach
            np.testing.assert_allclose(s.pregrasp[:, :3, :3], s.poses[:, :3, :3], atol=1e-12)
            np.testing.assert_allclose(
                s.poses[:, :3, 3] - s.pregrasp[:, :3, 3],
                np.tile(robot.grasp_params.standoff * s.approach, (len(s), 1)),
                atol=1e-12,
            )


def test_grasp_count_scales_with_size() -> None:
    robot = get_robot("panda")
    small = sample_grasps(_obj((0.03, 0.03, 0.03), Pose(0.5, 0, 0.1, 0)), robot)
    large = sample_grasps(_obj((0.3, 0.3, 0.3), Pose(0.5, 0, 0.1, 0)), robot)
    assert len(small["Top"]) == 2  # one position, two finger orientations
    assert len(large["Top"]) > len(small["Top"])


def test_pi_over_2_permutation() -> None:
    """Rotating the object by +pi/2 and swapping l, w maps grasps as Front<-Left, Rear<-Right,
    Right<-Front, Left<-Rear: the same physical approach directions."""
    robot = get_robot("panda")
    a = sample_grasps(_obj((0.05, 0.12, 0.1), Pose(0.5, 0.1, 0.2, 0.4)), robot)
    b = sample_grasps(_obj((0.12, 0.05, 0.1), Pose(0.5, 0.1, 0.2, 0.4 + math.pi / 2)), robot)
    for new, old in (("Front", "Left"), ("Rear", "Right"), ("Right", "Front"), ("Left", "Rear"), ("Top", "Top")):
        np.testing.assert_allclose(b[new].approach, a[old].approach, atol=1e-12)
        pa = np.sort(a[old].poses[:, :3, 3].round(9), axis=0)
        pb = np.sort(b[new].poses[:, :3, 3].round(9), axis=0)
        np.testing.assert_allclose(pa, pb, atol=1e-9)


@pytest.mark.parametrize("name", ["panda", "pr2_right", "pr2_left"])
def test_ik_solutions_verified_by_fk(name: str) -> None:
    robot = get_robot(name)
    rng = np.random.default_rng(21)
    q = robot.sample_configurations(8, rng)
    targets = robot.tcp_pose(q)
    found = 0
    for T in targets:
        sols = solve_ik(robot, T)
        assert sols.shape[1] == robot.dof and len(sols) <= 8
        if len(sols) == 0:
            continue
        found += 1
        assert np.all(robot.in_limits(sols))
        F = robot.tcp_pose(sols)
        assert np.all(np.linalg.norm(F[:, :3, 3] - T[:3, 3], axis=1) <= 1e-3)
        assert np.all(np.degrees(rotation_angle(F[:, :3, :3], T[None, :3, :3])) <= 0.5)
        d = np.linalg.norm(sols[:, None] - sols[None], axis=-1) + np.eye(len(sols)) * 1e9
        assert np.all(d >= DISTINCT_DIST)
    assert found >= 6  # reachable by construction; the grid finds nearly all


def test_ik_unreachable_gives_empty() -> None:
    robot = get_robot("panda")
    T = np.eye(4)
    T[:3, 3] = [3.0, 0.0, 0.5]
    assert solve_ik(robot, T).shape == (0, 7)
