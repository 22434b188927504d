"""The held-box kernel (robots._attached_kernel) against the numpy code it replaced
(robots.collision.check_attached_reference): the same verdicts on many random configurations,
held boxes, pads and scenes, for both robots."""

from __future__ import annotations

import numpy as np
import pytest

from grnfactory.robots import get_robot
from grnfactory.robots.certify import segment_pads
from grnfactory.robots.collision import Attachment, CollisionWorld, check_attached_reference
from grnfactory.robots.testing import near_obstacle_configurations, random_box_scene


def _attachment(rng: np.random.Generator, ignore: tuple[str, ...]) -> Attachment:
    T = np.eye(4)
    a = rng.uniform(-np.pi, np.pi)
    T[:2, :2] = [[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]]
    T[:3, 3] = rng.uniform(-0.06, 0.06, 3)
    return Attachment(T, rng.uniform(0.01, 0.15, 3), ignore)


@pytest.mark.parametrize("robot_name", ["panda", "pr2_right"])
def test_attached_kernel_matches_numpy_reference(robot_name: str) -> None:
    robot = get_robot(robot_name)
    rng = np.random.default_rng(11)
    positives = {"object": 0, "self": 0}
    for trial in range(5):
        scene = random_box_scene(robot, rng)
        world = CollisionWorld(robot, scene)
        ids = [o.id for o in scene.objects]
        q = np.concatenate(
            [robot.sample_configurations(150, rng), near_obstacle_configurations(robot, scene, 150, rng, margin=0.1)]
        )
        F = robot.tree.frames(q)
        att = _attachment(rng, (ids[-1], ids[trial % len(ids)]))
        pads = segment_pads(robot, rng.uniform(-0.05, 0.05, q.shape), att) if trial % 2 else None
        ref_obj, ref_self = check_attached_reference(world, q, F, att, pads)
        obj, self_hit = world._check_attached(q, F, att, pads)
        np.testing.assert_array_equal(obj, ref_obj)
        np.testing.assert_array_equal(self_hit, ref_self)
        positives["object"] += int(ref_obj.any(axis=1).sum())
        positives["self"] += int(ref_self.sum())
        # first-hit mode with a skip mask: the same "any" verdict on every configuration not skipped
        skip = rng.random(len(q)) < 0.3
        o1, s1 = world._check_attached(q, F, att, pads, skip=skip, first_hit=True)
        any_ref = ref_obj.any(axis=1) | ref_self
        np.testing.assert_array_equal((o1.any(axis=1) | s1)[~skip], any_ref[~skip])
        assert not (o1.any(axis=1) | s1)[skip].any()
    # the comparison is not vacuous: both kinds of hit occur, and free configurations too
    assert positives["object"] > 50 and positives["self"] > 20, positives


def test_collides_with_attachment_matches_reference_composition() -> None:
    """CollisionWorld.collides(attached=...) == robot kernel verdict | the numpy held-box verdict."""
    robot = get_robot("panda")
    rng = np.random.default_rng(5)
    scene = random_box_scene(robot, rng)
    world = CollisionWorld(robot, scene)
    q = near_obstacle_configurations(robot, scene, 300, rng, margin=0.1)
    att = _attachment(rng, (scene.objects[-1].id,))
    o, s = check_attached_reference(world, q, robot.tree.frames(q), att)
    expected = np.asarray(world.collides(q), bool) | o.any(axis=1) | s
    got = np.asarray(world.collides(q, attached=att), bool)
    np.testing.assert_array_equal(got, expected)
    assert 0 < got.sum() < len(q)
    rep = world.check(q, attached=att)
    np.testing.assert_array_equal(rep.in_collision, expected)
