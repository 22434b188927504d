"""Random box scenes and near-obstacle configurations for tests and benchmarks (deterministic
given the rng)."""

from __future__ import annotations

import dataclasses

import numpy as np

from grnfactory.robots.robot import Robot
from grnfactory.scene import ObjectKind, Pose, Scene, SceneObject


def random_box_scene(robot: Robot, rng: np.random.Generator, n_boxes: int = 20) -> Scene:
    """A ground ``base`` plus ``n_boxes`` fixed boxes (2-30 cm sides) in the robot's workspace."""
    objs = [
        SceneObject(
            "base", ObjectKind.BASE, (3.0, 3.0, 0.1), Pose(0, 0, -0.05, 0), Pose(0, 0, -0.05, 0), "world", True, True
        )
    ]
    z0 = 0.0 if robot.base_frame == "panda_link0" else 0.5
    for k in range(n_boxes):
        d = (float(rng.uniform(0.02, 0.3)), float(rng.uniform(0.02, 0.3)), float(rng.uniform(0.02, 0.3)))
        r = rng.uniform(0.3, 0.9) if robot.name == "panda" else rng.uniform(0.5, 1.1)  # outside the PR2 base
        a = rng.uniform(-np.pi, np.pi)
        p = Pose(
            float(r * np.cos(a)),
            float(r * np.sin(a)),
            float(z0 + rng.uniform(0.05, 1.0)),
            float(rng.uniform(-np.pi, np.pi)),
        )
        rel = Pose(p.x, p.y, p.z + 0.05, p.yaw)
        objs.append(SceneObject(f"obstacle{k}", ObjectKind.OBSTACLE, d, rel, p, "base", True, False))
    return Scene("scene_0", "test", robot.name, "test", 0, 0, tuple(objs))


def near_obstacle_configurations(
    robot: Robot, scene: Scene, n: int, rng: np.random.Generator, margin: float = 0.05
) -> np.ndarray:
    """[n, dof] in-limit configurations whose robot comes within ``margin`` m of some object
    (spheres inflated by ``margin`` touch a box) -- the hard cases for a collision checker."""
    from grnfactory.robots.collision import CollisionWorld
    from grnfactory.robots.kernel_contract import check_spheres

    w = CollisionWorld(robot, scene)
    m = w.model
    out: list[np.ndarray] = []
    while sum(len(o) for o in out) < n:
        q = robot.sample_configurations(4 * n, rng)
        F = robot.tree.frames(q)
        # spheres (and link balls) grown by margin, sphere phase only, no self-collision
        g = m.geometry
        grown = dataclasses.replace(g, s_rad=g.s_rad + margin, l_br=g.l_br + margin, pairs=g.pairs[:0])
        oo, _ = check_spheres(grown, F, w._allowed, w._boxes, exact=False)
        out.append(q[oo.any(axis=1)])
    return np.concatenate(out)[:n]
