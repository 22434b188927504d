"""The place sampler shared by the GRN planner and the baseline: where may a held box be put down?

A held box keeps its grasp, so a placement is only useful where the arm can hold it with that grasp.
The sampler proposes **the pick pose rotated about the arm's pan axis** (the first joint that turns
the arm about a vertical axis: Panda joint 1, the PR2 shoulder pan): rotating the object and the
whole arm together by θ about that axis keeps the grasp's pose relative to the arm, so the pick's
grasp configuration with the pan joint turned by θ is an IK solution of the placement (exactly when
the new support top has the pick's height, nearly otherwise), and the lift and retreat lines rotate
with it. Candidates on the pick's circle come first, then on circles 4 and 8 cm inside and outside
it (a box that must leave its ring); each must lie in a placement region, keep
:data:`PLACE_CLEARANCE` from every other box, and the pan angle must stay within the joint limits.
They are ranked **clearest first** (footprint distance to the nearest box standing at that height,
capped at :data:`CLEAR_ENOUGH`: beyond it every candidate counts as clear and the exact rotation and
the smaller turn win) and spread out (no two within :data:`MIN_SPACING`). When the rings give fewer
than asked, uniform samples in the regions fill up (the former sampler: the yaw points a side
grasp's approach away from the robot). Deterministic for a state and a pick. Units: m, rad.
"""

from __future__ import annotations

from functools import cache

import numpy as np

from grnfactory.scene import Pose, Scene, SceneObject
from grnfactory.tamp.problems import Region, top_of

#: clearance kept between a placed box and every other box (m)
PLACE_CLEARANCE = 0.015
#: clearance above which candidates rank as equally clear (m)
CLEAR_ENOUGH = 0.06
#: smallest distance between two proposed placement centres (m)
MIN_SPACING = 0.05
#: radial offsets of the candidate rings from the pick's circle, in the order they are preferred (m)
RING_OFFSETS = (0.0, -0.04, 0.04, -0.08, 0.08)
#: (length, width) of a side grasp's approach corridor behind the placed box (m): the hand and forearm
CORRIDOR = (0.25, 0.12)
#: angular step of the ring candidates (rad)
THETA_STEP = 0.01


def corners(o: SceneObject, pose: Pose | None = None, pad: float = 0.0) -> np.ndarray:
    """[4,2] footprint corners of box ``o`` at ``pose`` (default its own), grown by ``pad`` (m)."""
    p = pose or o.abs_pose
    l, w = o.dimensions[0] / 2 + pad, o.dimensions[1] / 2 + pad
    c, s = np.cos(p.yaw), np.sin(p.yaw)
    local = np.array([[l, w], [-l, w], [-l, -w], [l, -w]])
    return local @ np.array([[c, s], [-s, c]]) + [p.x, p.y]


def _overlap_2d(a: np.ndarray, b: np.ndarray) -> bool:
    """Separating-axis test of two convex quadrilaterals [4,2]."""
    for poly in (a, b):
        for k in range(4):
            e = poly[(k + 1) % 4] - poly[k]
            n = np.array([-e[1], e[0]])
            pa, pb = a @ n, b @ n
            if pa.max() < pb.min() or pb.max() < pa.min():
                return False
    return True


def pose_is_free(scene: Scene, oid: str, pose: Pose, clearance: float = PLACE_CLEARANCE) -> bool:
    """True when box ``oid`` at ``pose`` (grown by ``clearance``) overlaps no other box of ``scene``
    except along the z interval it rests on (oriented boxes standing upright)."""
    o = scene.get(oid)
    lo, hi = pose.z - o.dimensions[2] / 2 + 1e-6, pose.z + o.dimensions[2] / 2 + clearance
    mine = corners(o, pose, clearance)
    for other in scene.objects:
        if other.id == oid:
            continue
        olo, ohi = other.abs_pose.z - other.dimensions[2] / 2, top_of(other)
        if ohi <= lo or olo >= hi:
            continue
        if _overlap_2d(mine, corners(other)):
            return False
    return True


def footprint_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """[K,M] distance (m) between convex quadrilaterals a [K,4,2] and b [M,4,2]; 0 where they overlap."""
    a, b = a[:, None], b[None]  # [K,1,4,2], [1,M,4,2]

    def point_seg(p: np.ndarray, poly: np.ndarray) -> np.ndarray:
        # min over the 4 points of p and the 4 edges of poly: [K,M]
        s0, s1 = poly, np.roll(poly, -1, axis=-2)
        d = (s1 - s0)[..., None, :, :]  # [.., 1, 4(edges), 2]
        rel = p[..., :, None, :] - s0[..., None, :, :]  # [.., 4(points), 4(edges), 2]
        t = np.clip((rel * d).sum(-1) / np.maximum((d * d).sum(-1), 1e-12), 0.0, 1.0)
        return np.linalg.norm(rel - t[..., None] * d, axis=-1).min(axis=(-1, -2))

    dist = np.minimum(point_seg(a, b), point_seg(b, a))
    separated = np.zeros(dist.shape, dtype=bool)
    for poly in (a, b):
        e = np.roll(poly, -1, axis=-2) - poly  # [..,4,2]
        n = np.stack([-e[..., 1], e[..., 0]], axis=-1)  # [..,4,2]
        pa = np.einsum(
            "kmpi,kmei->kmpe", np.broadcast_to(a, (*dist.shape, 4, 2)), np.broadcast_to(n, (*dist.shape, 4, 2))
        )
        pb = np.einsum(
            "kmpi,kmei->kmpe", np.broadcast_to(b, (*dist.shape, 4, 2)), np.broadcast_to(n, (*dist.shape, 4, 2))
        )
        separated |= ((pa.max(-2) < pb.min(-2)) | (pb.max(-2) < pa.min(-2))).any(-1)
    return np.where(separated, dist, 0.0)


@cache
def pan_axis(robot_name: str) -> tuple[int, float, float]:
    """(joint index, x, y): the first joint of ``robot_name`` that turns the TCP about a vertical axis,
    and where that axis crosses the scene frame's xy plane (m; FK poses are in the scene frame). Found from FK at home: turning the
    joint by ±0.2 rad moves the TCP on a horizontal circle, whose centre is the axis."""
    from grnfactory.robots import get_robot

    robot = get_robot(robot_name)
    q = np.asarray(robot.home, dtype=np.float64)
    for j in range(len(q)):
        qs = np.repeat(q[None], 3, axis=0)
        qs[:, j] += (-0.2, 0.0, 0.2)
        p = robot.tcp_pose(qs)[:, :3, 3]  # FK is in the scene frame (robots.robot)
        if np.ptp(p[:, 2]) > 1e-6 or np.linalg.norm(p[0, :2] - p[2, :2]) < 1e-4:
            continue
        (x1, y1), (x2, y2), (x3, y3) = p[:, :2]
        d = 2 * (x1 * (y2 - y3) + x2 * (y3 - y1) + x3 * (y1 - y2))
        if abs(d) < 1e-12:
            continue
        s1, s2, s3 = x1 * x1 + y1 * y1, x2 * x2 + y2 * y2, x3 * x3 + y3 * y3
        cx = (s1 * (y2 - y3) + s2 * (y3 - y1) + s3 * (y1 - y2)) / d
        cy = (s1 * (x3 - x2) + s2 * (x1 - x3) + s3 * (x2 - x1)) / d
        return j, float(cx), float(cy)
    raise ValueError(f"{robot_name}: no joint turns the arm about a vertical axis")


def ring_placements(
    scene: Scene,
    oid: str,
    regions: tuple[Region, ...],
    axis: tuple[float, float],
    theta_range: tuple[float, float],
    n: int,
    approach_xy: tuple[float, float] | None = None,
) -> list[tuple[Pose, str]]:
    """Up to ``n`` free placements of ``oid`` on rings about ``axis`` (module docstring), ranked
    clearest first; pose = the current one turned by θ ∈ ``theta_range`` about the axis.

    ``approach_xy``: the held grasp's horizontal approach direction at the current pose (unit [2],
    None for a grasp from above); a candidate whose approach corridor (:data:`CORRIDOR` long and
    wide, behind the box, turned with it) meets another box ranks after every clear one: the hand
    and forearm come down that corridor."""
    o = scene.get(oid)
    p0 = o.abs_pose
    cx, cy = axis
    r0, a0 = float(np.hypot(p0.x - cx, p0.y - cy)), float(np.arctan2(p0.y - cy, p0.x - cx))
    thetas = np.arange(theta_range[0], theta_range[1] + 1e-9, THETA_STEP)
    cands: list[tuple[bool, float, int, float, Pose, str]] = []  # (corridor hit, clearance, ring, |θ|, pose, support)
    for reg in regions:
        sup = scene.get(reg.support)
        z = top_of(sup) + o.dimensions[2] / 2
        others = [
            q
            for q in scene.objects
            if q.id != oid
            and not (
                top_of(q) <= z - o.dimensions[2] / 2 + 1e-6
                or q.abs_pose.z - q.dimensions[2] / 2 >= z + o.dimensions[2] / 2
            )
        ]
        for rank, dr in enumerate(RING_OFFSETS):
            r = r0 + dr
            if r <= 0.05:
                continue
            x, y = cx + r * np.cos(a0 + thetas), cy + r * np.sin(a0 + thetas)
            inside = (x >= reg.x[0]) & (x <= reg.x[1]) & (y >= reg.y[0]) & (y <= reg.y[1])
            if not inside.any():
                continue
            poses = [
                Pose(float(xx), float(yy), z, p0.yaw + float(t))
                for xx, yy, t in zip(x[inside], y[inside], thetas[inside])
            ]
            mine = np.stack([corners(o, p) for p in poses])
            clear = (
                footprint_distance(mine, np.stack([corners(q) for q in others])).min(axis=1)
                if others
                else np.full(len(poses), np.inf)
            )
            hit = np.zeros(len(poses), dtype=bool)
            if approach_xy is not None and others:
                hit = (
                    footprint_distance(
                        _corridors(o, poses, thetas[inside], approach_xy), np.stack([corners(q) for q in others])
                    ).min(axis=1)
                    <= 0.0
                )
            for c, h, p, t in zip(clear, hit, poses, thetas[inside]):
                if c >= PLACE_CLEARANCE * 1.5:
                    cands.append((bool(h), min(float(c), CLEAR_ENOUGH), rank, abs(float(t)), p, reg.support))
    cands.sort(key=lambda c: (c[0], -c[1], c[2], c[3]))
    out: list[tuple[Pose, str]] = []
    for _, _, _, _, p, support in cands:
        if len(out) >= n:
            break
        if any(np.hypot(p.x - q.x, p.y - q.y) < MIN_SPACING for q, _ in out):
            continue
        if pose_is_free(scene, oid, p):  # the exact test the replay applies
            out.append((p, support))
    return out


def _corridors(o: SceneObject, poses: list[Pose], thetas: np.ndarray, approach_xy: tuple[float, float]) -> np.ndarray:
    """[K,4,2] approach corridors: rectangles CORRIDOR[0] long and CORRIDOR[1] wide behind each
    pose's box, along the approach direction turned by its θ."""
    length, width = CORRIDOR
    a = np.arctan2(approach_xy[1], approach_xy[0]) + thetas  # [K] approach angle
    d = np.stack([np.cos(a), np.sin(a)], axis=1)  # approach direction (towards the box)
    n = np.stack([-d[:, 1], d[:, 0]], axis=1)
    c = np.array([[p.x, p.y] for p in poses])
    start = c - d * (max(o.dimensions[:2]) / 2 + 0.005)  # just off the box face
    end = start - d * length
    w = n * width / 2
    return np.stack([start + w, end + w, end - w, start - w], axis=1)


def uniform_placements(
    scene: Scene,
    oid: str,
    regions: tuple[Region, ...],
    rng: np.random.Generator,
    n: int,
    grasp_type: str = "Top",
    max_draws: int = 200,
) -> list[tuple[Pose, str]]:
    """Up to ``n`` free placement poses (and their support) for ``oid``: uniform in a random region,
    resting on its support top. The yaw keeps the held grasp reachable: for a side grasp the
    approach direction points away from the robot base (radially, ± 0.3 rad); for Top the yaw is
    the object's current one."""
    from grnfactory.robots.grasps import GRASP_AXES

    o = scene.get(oid)
    ax, sign = GRASP_AXES[grasp_type]
    # angle of the approach direction (-sign * e_ax) in the object frame
    local = (0.0 if ax == 0 else np.pi / 2) + (np.pi if sign > 0 else 0.0)
    out: list[tuple[Pose, str]] = []
    for _ in range(max_draws):
        if len(out) >= n or not regions:
            break
        r = regions[int(rng.integers(len(regions)))]
        sup = scene.get(r.support)
        x, y = float(rng.uniform(*r.x)), float(rng.uniform(*r.y))
        yaw = o.abs_pose.yaw if ax == 2 else float(np.arctan2(y, x) - local + rng.uniform(-0.3, 0.3))
        p = Pose(x, y, top_of(sup) + o.dimensions[2] / 2, yaw)
        if pose_is_free(scene, oid, p):
            out.append((p, r.support))
    return out
