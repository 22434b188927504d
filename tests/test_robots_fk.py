"""Forward kinematics against pybullet (independent reference), registry and import hygiene."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from grnfactory.errors import RobotError
from grnfactory.robots import get_robot, robot_names
from grnfactory.robots.registry import panda_urdf_path, pr2_description_dir


def _pybullet_link_poses(urdf: Path, robot, q: np.ndarray) -> dict[str, np.ndarray]:
    """Link frames from pybullet for each configuration: {link: [B,4,4]}."""
    import pybullet as p

    from grnfactory.robots.quiet import quiet_stdout

    cid = p.connect(p.DIRECT)
    try:
        with quiet_stdout():
            body = p.loadURDF(str(urdf), useFixedBase=True, physicsClientId=cid)
        n = p.getNumJoints(body, physicsClientId=cid)
        names = [p.getJointInfo(body, i, physicsClientId=cid)[12].decode() for i in range(n)]
        jnames = [p.getJointInfo(body, i, physicsClientId=cid)[1].decode() for i in range(n)]
        out = {nm: np.zeros((len(q), 4, 4)) for nm in names}
        frozen = robot.tree.frozen_values
        for b, qb in enumerate(q):
            for i, jn in enumerate(jnames):
                if jn in robot.joint_names:
                    v = qb[robot.joint_names.index(jn)]
                else:
                    v = frozen.get(jn, 0.0)
                p.resetJointState(body, i, v, physicsClientId=cid)
            for i, nm in enumerate(names):
                st = p.getLinkState(body, i, computeForwardKinematics=True, physicsClientId=cid)
                T = np.eye(4)
                T[:3, :3] = np.array(p.getMatrixFromQuaternion(st[5])).reshape(3, 3)
                T[:3, 3] = st[4]
                out[nm][b] = T
        return out
    finally:
        p.disconnect(cid)


def _check_against_pybullet(robot, urdf: Path, rng: np.random.Generator, n: int = 6) -> None:
    q = robot.sample_configurations(n, rng)
    ref = _pybullet_link_poses(urdf, robot, q)
    mine = robot.fk(q)
    assert set(ref) <= set(mine)
    for link, T in ref.items():
        np.testing.assert_allclose(mine[link][:, :3, 3], T[:, :3, 3], atol=1e-6, err_msg=link)
        np.testing.assert_allclose(mine[link][:, :3, :3], T[:, :3, :3], atol=1e-6, err_msg=link)


def test_panda_fk_matches_pybullet() -> None:
    _check_against_pybullet(get_robot("panda"), panda_urdf_path(), np.random.default_rng(1))


def _pr2_urdf_for_pybullet(tmp: Path) -> Path:
    desc = pr2_description_dir()
    text = (desc / "urdf" / "pr2.urdf").read_text()
    text = text.replace("package://example-robot-data/robots/", str(desc.parent) + "/")
    out = tmp / "pr2_abs.urdf"
    out.write_text(text)
    return out


@pytest.mark.parametrize("name", ["pr2_right", "pr2_left"])
def test_pr2_fk_matches_pybullet(name: str, tmp_path: Path) -> None:
    _check_against_pybullet(get_robot(name), _pr2_urdf_for_pybullet(tmp_path), np.random.default_rng(2), n=3)


def test_fk_batch_shapes_and_tcp() -> None:
    robot = get_robot("panda")
    q = robot.sample_configurations(5, np.random.default_rng(3))
    P = robot.link_poses(q)
    assert P.shape == (5, len(robot.link_names), 4, 4)
    tcp = robot.tcp_pose(q)
    hand = robot.fk(q)["panda_hand"]
    # the TCP is 0.105 m along the hand's z axis, same orientation (pybullet's panda_grasptarget)
    np.testing.assert_allclose(tcp[:, :3, 3], hand[:, :3, 3] + 0.105 * hand[:, :3, 2], atol=1e-12)
    np.testing.assert_allclose(tcp, robot.fk(q)["panda_grasptarget"], atol=1e-12)


def test_registry_names_and_unknown() -> None:
    assert robot_names() == ["panda", "pr2_left", "pr2_right"]
    with pytest.raises(RobotError, match=re.escape("unknown robot 'x'; known: panda, pr2_left, pr2_right")):
        get_robot("x")


def test_robot_limits_home_and_frames() -> None:
    for name in robot_names():
        r = get_robot(name)
        assert r.lower.shape == r.upper.shape == r.home.shape == (r.dof,)
        assert np.all(np.isfinite(r.lower)) and np.all(np.isfinite(r.upper))
        assert r.in_limits(r.home[None])[0]
    pr, pl = get_robot("pr2_right"), get_robot("pr2_left")
    assert pr.joint_names[0] == pl.joint_names[0] == "torso_lift_joint"
    # the two arm frames differ by the shoulder offset only (2 x 0.188 m along y)
    d = pl.scene_to_planning_frame @ np.linalg.inv(pr.scene_to_planning_frame)
    np.testing.assert_allclose(d[:3, :3], np.eye(3), atol=1e-12)
    np.testing.assert_allclose(d[:3, 3], [0.0, -0.376, 0.0], atol=1e-12)
    np.testing.assert_allclose(get_robot("panda").scene_to_planning_frame, np.eye(4))


def test_geometry_layer_imports_no_heavy_backend() -> None:
    code = (
        "import sys\n"
        "import grnfactory.robots, grnfactory.robots.kinematics, grnfactory.robots.grasps\n"
        "import grnfactory.robots.collision, grnfactory.robots.ik\n"
        "from grnfactory.robots import get_robot\n"
        "get_robot('panda'); get_robot('pr2_right')\n"
        "bad = [m for m in ('pybullet', 'fcl', 'ompl', 'torch', 'geofikpy', 'pr2_ikfast', 'trimesh') if m in sys.modules]\n"
        "print(','.join(bad))\n"
    )
    env = dict(os.environ)
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=Path(__file__).parents[1], env=env
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == ""


def test_numba_frames_equal_numpy_reference() -> None:
    robot = get_robot("pr2_left")
    q = robot.sample_configurations(50, np.random.default_rng(4))
    fast = robot.tree.frames(q)
    robot.tree.use_numba = False
    try:
        ref = robot.tree.frames(q)
    finally:
        robot.tree.use_numba = True
    np.testing.assert_allclose(fast, ref, atol=1e-12)
