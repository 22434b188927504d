"""Geometry benchmark: FK, IK and collision checking, with pybullet baselines in the same run.

    /work/main/.venv/bin/python bench/geometry.py [--quick]

Prints: FK time per configuration (ours, batch 1/64/1024, vs pybullet resetJointState +
getLinkState); IK coverage on reachable targets (FK of random in-limit configurations) and time per
target; collision time per configuration at batch 1/64/1024 vs pybullet performCollisionDetection
(same robot, same 20 boxes); exactness vs the FCL mesh checker over >= 10 000 near-obstacle
configurations (false-free count, agreement). Runs a few minutes on 2 cores.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from grnfactory.robots import get_robot  # noqa: E402
from grnfactory.robots.collision import CollisionWorld  # noqa: E402
from grnfactory.robots.exact import ExactChecker  # noqa: E402
from grnfactory.robots.ik import solve_ik  # noqa: E402
from grnfactory.robots.quiet import quiet_stdout  # noqa: E402
from grnfactory.robots.registry import panda_urdf_path, pr2_description_dir  # noqa: E402
from grnfactory.robots.testing import near_obstacle_configurations, random_box_scene  # noqa: E402


def _timeit(fn, repeat: int) -> float:
    best = []
    for _ in range(3):
        t = time.perf_counter()
        for _ in range(repeat):
            fn()
        best.append((time.perf_counter() - t) / repeat)
    return float(np.median(best))


def _pybullet_robot(name: str, tmp: Path):
    import pybullet as p

    cid = p.connect(p.DIRECT)
    if name == "panda":
        urdf = panda_urdf_path()
    else:
        desc = pr2_description_dir()
        urdf = tmp / "pr2_abs.urdf"
        urdf.write_text(
            (desc / "urdf" / "pr2.urdf")
            .read_text()
            .replace("package://example-robot-data/robots/", str(desc.parent) + "/")
        )
    with quiet_stdout():
        body = p.loadURDF(str(urdf), useFixedBase=True, physicsClientId=cid)
    robot = get_robot(name)
    jn = [
        p.getJointInfo(body, i, physicsClientId=cid)[1].decode()
        for i in range(p.getNumJoints(body, physicsClientId=cid))
    ]
    idx = [jn.index(j) for j in robot.joint_names]
    for i, j in enumerate(jn):
        if j in robot.tree.frozen_values:
            p.resetJointState(body, i, robot.tree.frozen_values[j], physicsClientId=cid)
    return p, cid, body, idx


def bench_fk(name: str, tmp: Path) -> None:
    robot = get_robot(name)
    rng = np.random.default_rng(0)
    p, cid, body, idx = _pybullet_robot(name, tmp)
    q = robot.sample_configurations(1024, rng)
    nl = p.getNumJoints(body, physicsClientId=cid)

    def pb_one():
        for k, i in enumerate(idx):
            p.resetJointState(body, i, q[0, k], physicsClientId=cid)
        p.getLinkStates(body, list(range(nl)), computeForwardKinematics=True, physicsClientId=cid)

    t_pb = _timeit(pb_one, 200)
    print(f"FK {name}: pybullet {t_pb * 1e6:8.1f} us/config ({nl} links)")
    for B in (1, 64, 1024):
        t = _timeit(lambda: robot.link_poses(q[:B]), max(1, 2000 // B)) / B
        print(
            f"FK {name}: ours batch {B:5d} {t * 1e6:8.2f} us/config ({len(robot.link_names)} links)  speed-up x{t_pb / t:6.1f}"
        )
    p.disconnect(cid)


def bench_ik(name: str, n: int) -> None:
    robot = get_robot(name)
    rng = np.random.default_rng(1)
    targets = robot.tcp_pose(robot.sample_configurations(n, rng))
    t = time.perf_counter()
    ks = np.array([len(solve_ik(robot, T)) for T in targets])
    dt = (time.perf_counter() - t) / n
    print(
        f"IK {name}: {n} reachable targets: >=1 solution {np.mean(ks >= 1):.3f}, >=8 {np.mean(ks >= 8):.3f}, "
        f"mean {ks.mean():.2f} solutions, {dt * 1e3:.2f} ms/target"
    )


def bench_collision(name: str, tmp: Path, n_exact: int) -> None:
    robot = get_robot(name)
    rng = np.random.default_rng(2)
    scene = random_box_scene(robot, rng, n_boxes=20)
    world = CollisionWorld(robot, scene)
    t0 = time.perf_counter()
    q = near_obstacle_configurations(robot, scene, max(1024, n_exact), rng)
    world.check(q[:1])
    print(
        f"collision {name}: sphere model {len(world.model.s_rad)} spheres / {len(world.model.links)} links; "
        f"first call (numba compile or cache load) {time.perf_counter() - t0:.2f} s"
    )
    # pybullet baseline: robot + the 20 boxes as one multibody each, performCollisionDetection + contacts
    p, cid, body, idx = _pybullet_robot(name, tmp)
    c, R, h = world.box_c, world.box_R, world.box_h
    for k in range(1, len(c)):  # skip the ground base, as our checker does for the static base link
        col = p.createCollisionShape(p.GEOM_BOX, halfExtents=h[k].tolist(), physicsClientId=cid)
        yaw = float(np.arctan2(R[k, 1, 0], R[k, 0, 0]))
        p.createMultiBody(
            0,
            col,
            basePosition=c[k].tolist(),
            baseOrientation=p.getQuaternionFromEuler([0, 0, yaw]),
            physicsClientId=cid,
        )

    def pb_one(i=None):
        if i is None:
            i = [0]
        qq = q[i[0] % len(q)]
        i[0] += 1
        for kk, j in enumerate(idx):
            p.resetJointState(body, j, qq[kk], physicsClientId=cid)
        p.performCollisionDetection(physicsClientId=cid)
        p.getContactPoints(bodyA=body, physicsClientId=cid)

    t_pb = _timeit(pb_one, 300)
    print(f"collision {name}: pybullet performCollisionDetection {t_pb * 1e6:8.1f} us/config")
    coarse = CollisionWorld(robot, scene, narrow_phase=False)
    coarse.check(q[:1])
    qr = robot.sample_configurations(1024, rng)  # uniform configurations: a planner's usual workload
    for label, fn, qq in (
        ("spheres+triangles, near-obstacle", world.check, q),
        ("spheres only, near-obstacle", coarse.check, q),
        ("spheres+triangles, uniform q", world.check, qr),
        ("spheres only, uniform q", coarse.check, qr),
        ("spheres+triangles, verdict only (collides), near-obstacle", world.collides, q),
        ("spheres+triangles, verdict only (collides), uniform q", world.collides, qr),
    ):
        for B in (1, 64, 1024):
            t = _timeit(lambda: fn(qq[:B]), max(1, 2000 // B)) / B
            print(f"collision {name}: ours [{label}] batch {B:5d} {t * 1e6:8.2f} us/config  speed-up x{t_pb / t:6.1f}")
    p.disconnect(cid)
    if n_exact:
        exact = ExactChecker(robot, scene)
        qe = q[:n_exact]
        t = time.perf_counter()
        e = exact.check(qe)
        te = (time.perf_counter() - t) / len(qe)
        f = world.check(qe)
        ff_obj = int(np.sum(np.any(e.objects & ~f.objects, axis=1)))
        ff_self = int(np.sum(e.self_collision & ~f.self_collision))
        ff_any = int(np.sum(e.in_collision & ~f.in_collision))
        agree = float(np.mean(e.in_collision == f.in_collision))
        agree_obj = float(np.mean(e.objects == f.objects))
        print(
            f"exactness {name}: {len(qe)} near-obstacle configs, exact in collision {e.in_collision.mean():.3f} "
            f"(self {e.self_collision.mean():.3f}); false-free configs {ff_any} (objects {ff_obj}, self {ff_self}); "
            f"agreement {100 * agree:.2f} % (per object cell {100 * agree_obj:.2f} %); FCL {te * 1e6:.0f} us/config"
        )
        c = coarse.check(qe)
        print(
            f"exactness {name} [spheres only]: false-free configs {int(np.sum(e.in_collision & ~c.in_collision))}, "
            f"agreement {100 * np.mean(e.in_collision == c.in_collision):.2f} % "
            f"(per object cell {100 * np.mean(e.objects == c.objects):.2f} %, self {100 * np.mean(e.self_collision == c.self_collision):.2f} %)"
        )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="small samples (smoke run)")
    args = ap.parse_args()
    import tempfile

    n_exact = 1000 if args.quick else 10000
    n_ik = 30 if args.quick else 200
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        for name in ("panda", "pr2_right"):
            bench_fk(name, tmp)
        for name in ("panda", "pr2_right", "pr2_left"):
            bench_ik(name, n_ik)
        for name in ("panda", "pr2_right"):
            bench_collision(name, tmp, n_exact)


if __name__ == "__main__":
    main()
