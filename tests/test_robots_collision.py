"""Sphere checker vs the exact FCL mesh checker: conservative, and in close agreement."""

from __future__ import annotations

import numpy as np
import pytest

from grnfactory.errors import RobotError
from grnfactory.robots import get_robot
from grnfactory.robots.collision import Attachment, CollisionWorld, sphere_model
from grnfactory.robots.exact import ExactChecker
from grnfactory.robots.grasps import sample_grasps
from grnfactory.robots.testing import near_obstacle_configurations, random_box_scene
from grnfactory.scene import ObjectKind, Pose, Scene, SceneObject


@pytest.mark.parametrize("name,n", [("panda", 400), ("pr2_right", 150)])
def test_conservative_and_agreeing(name: str, n: int) -> None:
    robot = get_robot(name)
    rng = np.random.default_rng(31)
    scene = random_box_scene(robot, rng)
    q = near_obstacle_configurations(robot, scene, n, rng)
    fast = CollisionWorld(robot, scene).check(q)
    exact = ExactChecker(robot, scene).check(q)
    assert exact.objects.any(axis=1).mean() > 0.1  # the sample really is near obstacles
    assert not np.any(exact.objects & ~fast.objects)  # never free where the meshes touch
    assert not np.any(exact.self_collision & ~fast.self_collision)
    assert not np.any(exact.in_collision & ~fast.in_collision)
    assert np.mean(exact.in_collision == fast.in_collision) >= 0.99


def test_home_free_in_empty_scene() -> None:
    for name in ("panda", "pr2_right", "pr2_left"):
        robot = get_robot(name)
        scene = random_box_scene(robot, np.random.default_rng(0), n_boxes=0)
        assert not CollisionWorld(robot, scene).check(robot.home[None]).in_collision[0]
        assert not ExactChecker(robot, scene).check(robot.home[None]).in_collision[0]


def _one_object_scene(robot, dims, pose) -> Scene:
    base = SceneObject(
        "base", ObjectKind.BASE, (3.0, 3.0, 0.1), Pose(0, 0, -0.05, 0), Pose(0, 0, -0.05, 0), "world", True, True
    )
    rel = Pose(pose.x, pose.y, pose.z + 0.05, pose.yaw)
    obj = SceneObject("object0", ObjectKind.MOVABLE, dims, rel, pose, "base", False, False)
    return Scene("scene_0", "test", robot.name, "test", 0, 0, (base, obj))


@pytest.mark.parametrize("name", ["panda", "pr2_right"])
def test_gripper_check_and_allow_touch(name: str) -> None:
    robot = get_robot(name)
    # a box wider than the opening: the fingers must touch it, the palm must not
    dims = (0.12, 0.12, 0.12)
    pose = Pose(0.6, -0.2, 0.5, 0.3)
    scene = _one_object_scene(robot, dims, pose)
    fast, exact = CollisionWorld(robot, scene), ExactChecker(robot, scene)
    gs = sample_grasps(scene.get("object0"), robot)
    poses = np.concatenate([g.poses for g in gs.values()])
    pre = np.concatenate([g.pregrasp for g in gs.values()])
    k = scene.index_of("object0")
    assert exact.check_gripper(poses)[:, k].all()  # fingers in the box
    assert not exact.check_gripper(poses, allow_touch="object0")[:, k].any()  # palm clear of it
    assert not fast.check_gripper(pre, allow_touch="object0")[:, k].any()  # pre-grasp clear
    f = fast.check_gripper(poses, allow_touch="object0")
    e = exact.check_gripper(poses, allow_touch="object0")
    assert not np.any(e & ~f)
    with pytest.raises(RobotError, match="no object 'nope'"):
        fast.check_gripper(poses, allow_touch="nope")


def test_attached_box() -> None:
    robot = get_robot("panda")
    q = robot.home[None]
    tcp = robot.tcp_pose(q)[0]
    T = np.eye(4)
    T[2, 3] = 0.06  # a 4 cm cube held 6 cm beyond the TCP, along the approach axis
    centre = (tcp @ T)[:3, 3]
    scene = _one_object_scene(
        robot, (0.03, 0.03, 0.03), Pose(float(centre[0]), float(centre[1]), float(centre[2]), 0.0)
    )
    world, exact = CollisionWorld(robot, scene), ExactChecker(robot, scene)
    k = scene.index_of("object0")
    assert not world.check(q).in_collision[0]  # the robot alone does not reach it
    att = Attachment(T, np.array([0.02, 0.02, 0.02]))
    assert exact.check(q, attached=att).objects[0, k]
    assert world.check(q, attached=att).objects[0, k]
    ign = Attachment(T, np.array([0.02, 0.02, 0.02]), ignore=("object0",))
    assert not world.check(q, attached=ign).in_collision[0]
    assert not exact.check(q, attached=ign).in_collision[0]
    # the held box swung into the arm counts as self-collision
    into_arm = Attachment(
        np.linalg.inv(tcp) @ robot.fk(q)["panda_link4"][0], np.array([0.03, 0.03, 0.03]), ignore=("object0",)
    )
    assert world.check(q, attached=into_arm).self_collision[0]
    assert exact.check(q, attached=into_arm).self_collision[0]


def test_sphere_phase_alone_is_conservative() -> None:
    """Without the triangle narrow phase the spheres alone must still never miss a collision."""
    robot = get_robot("panda")
    rng = np.random.default_rng(41)
    scene = random_box_scene(robot, rng)
    q = near_obstacle_configurations(robot, scene, 300, rng)
    coarse = CollisionWorld(robot, scene, narrow_phase=False).check(q)
    exact = ExactChecker(robot, scene).check(q)
    assert not np.any(exact.objects & ~coarse.objects)
    assert not np.any(exact.self_collision & ~coarse.self_collision)


def test_home_clear_of_generated_scenes() -> None:
    """The Panda home and each PR2 planning arm's tucked home stay out of the volume the built-in
    recipes fill. (The PR2's stowed OTHER arm reaches |y| <= 0.64 m behind the shoulders, beyond
    the pr2 recipes' keep-out box; that is checked by the annotator as an invalid start.)"""
    from grnfactory.generate import generate_scene
    from grnfactory.recipes import load_recipe

    panda = get_robot("panda")
    rec = load_recipe("panda-3d-4")
    for i in range(8):
        scene = generate_scene(rec, "train", i)
        assert not CollisionWorld(panda, scene).check(panda.home[None]).in_collision[0], scene.scene_id
    rec = load_recipe("pr2-3d-4")
    for name in ("pr2_right", "pr2_left"):
        robot = get_robot(name)
        arm = [i for i, l in enumerate(sphere_model(robot).links) if l.startswith(name[4] + "_")]
        for i in range(8):
            scene = generate_scene(rec, "train", i)
            world = CollisionWorld(robot, scene)
            allowed = world._allowed
            world._allowed = np.zeros_like(allowed)
            world._allowed[arm] = allowed[arm]  # the planning arm's links only
            assert not world.check(robot.home[None]).objects.any(), (name, scene.scene_id)


@pytest.mark.parametrize("name", ["panda", "pr2_right"])
def test_collides_is_checks_verdict(name: str) -> None:
    # the early-exit verdict (planners, path re-checks) equals check().in_collision, with and
    # without allow_touch and an attached box
    robot = get_robot(name)
    rng = np.random.default_rng(8)
    scene = random_box_scene(robot, rng)
    world = CollisionWorld(robot, scene)
    q = np.concatenate([near_obstacle_configurations(robot, scene, 300, rng), robot.sample_configurations(100, rng)])
    full = world.check(q)
    assert 0.2 < full.in_collision.mean() < 0.95 and full.self_collision.any()
    np.testing.assert_array_equal(world.collides(q), full.in_collision)
    oid = world.object_ids[-1]
    np.testing.assert_array_equal(world.collides(q, allow_touch=oid), world.check(q, allow_touch=oid).in_collision)
    att = Attachment(np.eye(4), np.array([0.03, 0.03, 0.05]), ignore=(oid,))
    np.testing.assert_array_equal(world.collides(q, attached=att), world.check(q, attached=att).in_collision)


@pytest.mark.parametrize("name,recipe", [("panda", "panda-3d-4"), ("pr2_right", "pr2-3d-4")])
def test_the_one_call_edge_test_is_the_batched_one(name: str, recipe: str) -> None:
    # CollisionWorld.edge_free (the planners' edges in one kernel call) against CountingChecker's
    # own two batches over collides: the same verdict and the same number of configurations checked,
    # on edges of every length (one state, fewer than 2 x coarse_every, many) in a generated scene
    from grnfactory.generate import generate_scene
    from grnfactory.planning.path import CountingChecker
    from grnfactory.recipes import load_recipe
    from grnfactory.robots.collision import StateValidity

    robot = get_robot(name)
    rng = np.random.default_rng(12)
    scene = generate_scene(load_recipe(recipe), "test", 3)
    world = CollisionWorld(robot, scene)
    valid = StateValidity(world)
    lo, hi = np.asarray(robot.lower), np.asarray(robot.upper)
    around_home = np.clip(np.asarray(robot.home) + rng.normal(0.0, 0.4, (400, robot.dof)), lo, hi)
    q = np.concatenate([near_obstacle_configurations(robot, scene, 400, rng), around_home])
    ends = q[valid(q)][:240]  # edges leave a free state (edge_valid leaves a out)
    assert len(ends) >= 100
    fast, slow = CountingChecker(valid), CountingChecker(lambda q: ~world.collides(q))
    verdicts = []
    for i in range(0, len(ends) - 1, 2):
        a = ends[i]
        b = a + (ends[i + 1] - a) * rng.choice([0.004, 0.05, 0.3, 1.0])
        for res in (0.05, 0.01):
            got, n0 = fast.edge_valid(a, b, res), fast.n_checks
            want, n1 = slow.edge_valid(a, b, res), slow.n_checks
            assert got == want and n0 == n1, (i, res)
            verdicts.append(got)
    assert 10 <= sum(verdicts) <= len(verdicts) - 10  # both kinds of edge, many times
    np.testing.assert_array_equal(valid(q), ~world.check(q).in_collision)


@pytest.mark.parametrize("name,recipe", [("panda", "panda-3d-4"), ("pr2_right", "pr2-3d-4")])
def test_a_blocked_tcp_pose_blocks_every_configuration_within_tolerance(name: str, recipe: str) -> None:
    # tcp_blocked (the straight search's rigid-part refutation) claims: every configuration whose
    # TCP is within the tolerances (default 1 mm / 0.5 deg) of a blocked pose collides. Checked on configurations near the
    # scene's objects, at their own TCP pose moved by a random error within that tolerance, with and
    # without a held box
    from grnfactory.generate import generate_scene
    from grnfactory.recipes import load_recipe

    robot = get_robot(name)
    rng = np.random.default_rng(5)
    scene = generate_scene(load_recipe(recipe), "test", 6)
    world = CollisionWorld(robot, scene)
    oid = scene.movable[0].id
    q = near_obstacle_configurations(robot, scene, 2000, rng)
    T = robot.tcp_pose(q)
    att = Attachment(
        np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0.03], [0, 0, 0, 1.0]]), np.array([0.03, 0.04, 0.05]), (oid,)
    )
    # the IK tolerance (the default) and the straight search's continuation tolerance
    for p_tol, r_tol in ((1e-3, np.radians(0.5)), (1e-5, 1e-5)):
        err = T.copy()
        axis = rng.normal(size=(len(q), 3))
        axis /= np.linalg.norm(axis, axis=1, keepdims=True)
        ang = rng.uniform(0, r_tol, len(q))
        K = np.zeros((len(q), 3, 3))  # Rodrigues: rotations by ang about axis
        K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -axis[:, 2], axis[:, 1], -axis[:, 0]
        K -= K.transpose(0, 2, 1)
        rot = np.eye(3) + np.sin(ang)[:, None, None] * K + (1 - np.cos(ang))[:, None, None] * (K @ K)
        err[:, :3, :3] = T[:, :3, :3] @ rot
        step = rng.normal(size=(len(q), 3))
        err[:, :3, 3] += step / np.linalg.norm(step, axis=1, keepdims=True) * rng.uniform(0, p_tol, (len(q), 1))
        for kw in ({"allow_touch": oid}, {"allow_touch": oid, "attached": att}):
            blocked = world.tcp_blocked(err, pos_tol=p_tol, rot_tol=r_tol, **kw)
            assert blocked.sum() >= 10, int(blocked.sum())  # the claim is exercised
            assert world.collides(q[blocked], **kw).all()
            assert not blocked[~world.collides(q, **kw)].any()
    # the margin only removes hits: nothing blocked with the tolerance is free without it
    assert (
        world.tcp_blocked(T, allow_touch=oid) <= world.tcp_blocked(T, allow_touch=oid, pos_tol=0.0, rot_tol=0.0)
    ).all()


def test_kernel_contract_names_the_kernels_positional_arguments():
    """robots.kernel_contract is the one place that knows check_spheres' argument order: every
    KernelGeometry / KernelBoxes field maps to the kernel parameter of the same meaning, in order."""
    import dataclasses
    import inspect

    from grnfactory.robots import _sphere_kernels
    from grnfactory.robots.kernel_contract import KernelGeometry

    params = list(inspect.signature(_sphere_kernels.check_spheres.py_func).parameters)
    fields = [f.name for f in dataclasses.fields(KernelGeometry)]
    geom_params = [p for p in params if p in fields]
    assert geom_params == fields  # in the order the kernel takes them
    assert params == ["frames", *fields[:14], "allowed", "box_c", "box_R", "box_h", *fields[14:],
                      "exact", "out_obj", "out_self", "first_hit", "pad", "pad_pair"]  # fmt: skip
