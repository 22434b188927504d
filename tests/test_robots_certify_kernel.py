"""Whole-segment certification in one kernel call (robots._certify_kernel) against the numpy
bisection it replaced (robots.certify.certify_segments_reference): the same verdicts and the same
number of configurations checked, on many random segments, with and without a held box, both robots."""

from __future__ import annotations

import numpy as np
import pytest

from grnfactory.robots import get_robot
from grnfactory.robots.certify import Segment, certify_kernel, certify_segments, certify_segments_reference
from grnfactory.robots.collision import Attachment, CollisionWorld
from grnfactory.robots.testing import near_obstacle_configurations, random_box_scene


class _Counting:
    """A world that counts the configurations ``collides`` checks (no ``certify``: the reference path)."""

    def __init__(self, world: CollisionWorld) -> None:
        self.w, self.robot, self.n = world, world.robot, 0

    def collides(self, q: np.ndarray, **kw) -> np.ndarray:
        self.n += len(np.atleast_2d(q))
        return self.w.collides(q, **kw)


@pytest.mark.parametrize("robot_name", ["panda", "pr2_right"])
def test_certify_kernel_matches_reference(robot_name: str) -> None:
    robot = get_robot(robot_name)
    rng = np.random.default_rng(3)
    seen = np.zeros(3, dtype=int)
    for _trial in range(4):
        scene = random_box_scene(robot, rng)
        world = CollisionWorld(robot, scene)
        oid = scene.objects[-1].id
        qa = near_obstacle_configurations(robot, scene, 40, rng, margin=0.08)
        step = rng.uniform(-1.0, 1.0, qa.shape) * rng.choice([0.002, 0.02, 0.1], size=(len(qa), 1))
        qb = np.clip(qa + step, robot.lower, robot.upper)
        T = np.eye(4)
        T[:3, 3] = rng.uniform(-0.05, 0.05, 3)
        att = Attachment(T, rng.uniform(0.02, 0.1, 3), (oid,))
        for attached in (None, att):
            for endpoints_checked, min_step in ((False, 2e-4), (True, 2e-3)):
                if endpoints_checked:  # the caller's promise: endpoints free under the same rules
                    ok = ~world.collides(qa, attached=attached, allow_touch=oid)
                    ok &= ~world.collides(qb, attached=attached, allow_touch=oid)
                    a, b = qa[ok], qb[ok]
                else:
                    a, b = qa, qb
                counting = _Counting(world)
                ref = certify_segments_reference(counting, a, b, oid, attached, min_step, endpoints_checked)
                got, n = certify_kernel(world, a, b, oid, attached, min_step, endpoints_checked)
                np.testing.assert_array_equal(got, ref)
                assert n == counting.n
                np.testing.assert_array_equal(
                    certify_segments(world, a, b, oid, attached, min_step, endpoints_checked), ref
                )
                seen += np.bincount(ref, minlength=3)
    # every verdict occurs (an uncertain one needs a state grazing an obstacle: rare, not required)
    assert seen[Segment.FREE] > 20 and seen[Segment.COLLIDES] > 20, seen


def test_certify_kernel_empty_batch() -> None:
    robot = get_robot("panda")
    world = CollisionWorld(robot, random_box_scene(robot, np.random.default_rng(0)))
    v, n = certify_kernel(world, np.zeros((0, robot.dof)), np.zeros((0, robot.dof)))
    assert v.shape == (0,) and n == 0


@pytest.mark.parametrize("robot_name", ["panda", "pr2_right"])
def test_kernel_pads_match_segment_pads(robot_name: str) -> None:
    """The kernel's configuration-dependent midpoint pads equal robots.certify.segment_pads (the
    definition that test_robots_certify checks against dense motion), to rounding."""
    from grnfactory.robots._certify_kernel import _pads
    from grnfactory.robots.certify import _attached_kernel_args, _kernel_args, segment_pads

    robot = get_robot(robot_name)
    rng = np.random.default_rng(5)
    world = CollisionWorld(robot, random_box_scene(robot, rng))
    mid = robot.sample_configurations(30, rng)
    dq = rng.uniform(-0.1, 0.1, mid.shape)
    T = np.eye(4)
    T[:3, 3] = (0.01, -0.02, 0.05)
    attached = Attachment(T, (0.03, 0.04, 0.05), ())
    fk, geom, _boxes, no_att, radii = _kernel_args(world)
    F = robot.tree.frames(mid)
    for att in (None, attached):
        if att is None:
            got = _pads(F, dq, fk, geom, radii, False, no_att)
        else:
            kernel_att, kernel_radii = _attached_kernel_args(world, att)
            got = _pads(F, dq, fk, geom, kernel_radii, True, kernel_att)
        ref = segment_pads(robot, dq, att, mid)
        np.testing.assert_allclose(got[0], ref.links, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(got[1], ref.pairs, rtol=1e-12, atol=1e-15)
        if att is not None:
            np.testing.assert_allclose(got[2], ref.attached, rtol=1e-12, atol=1e-15)
            np.testing.assert_allclose(got[3], ref.attached_links, rtol=1e-12, atol=1e-15)
