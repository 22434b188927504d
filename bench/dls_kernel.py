"""The damped-least-squares kernels (robots._dls_kernel) against their numpy references, same run.

Per robot (panda, pr2_right): CPU time of the straight-line follower (annotate.motion.follow_line vs
follow_line_reference: approach-like random lines of 2-15 cm from random in-limit starts, batches
of ``--batch``), of the straight search's continuation (StraightSearch._continue_rows vs
_continue_rows_reference) and of the IK polish (robots.ik._polish vs _polish_reference), the ratio
reference / kernel, and whether the decisions agree (followable, kept, verified) with the largest
state difference over the accepted rows.

Usage: python bench/dls_kernel.py [--batch 16] [--reps 30]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from grnfactory.annotate import default_params  # noqa: E402
from grnfactory.annotate.motion import analytic_jacobian, follow_line, follow_line_reference  # noqa: E402
from grnfactory.annotate.straight import StraightSearch  # noqa: E402
from grnfactory.robots import get_robot  # noqa: E402
from grnfactory.robots.ik import _polish, _polish_reference  # noqa: E402
from grnfactory.robots.warmup import warm_up_dls  # noqa: E402


def _time(fn, reps: int) -> tuple[float, object]:
    out = fn()  # untimed (compiles / warms)
    c = time.process_time()
    for _ in range(reps):
        out = fn()
    return (time.process_time() - c) / reps, out


def _row(name: str, t_ref: float, t_new: float, same: bool, dev: float) -> None:
    print(
        f"  {name:<13} kernel {1e3 * t_new:8.3f} ms  numpy {1e3 * t_ref:8.3f} ms  ratio {t_ref / t_new:6.1f}x"
        f"  decisions equal: {same}  max state diff {dev:.2g}"
    )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--batch", type=int, default=16, help="configurations per call")
    ap.add_argument("--reps", type=int, default=30, help="timed calls per case")
    args = ap.parse_args()
    if args.batch < 1 or args.reps < 1:
        sys.exit("Error: --batch and --reps must be >= 1")
    for robot_name in ("panda", "pr2_right"):
        warm_up_dls(robot_name)
        robot, p = get_robot(robot_name), default_params(robot_name)
        jac = analytic_jacobian(robot)
        rng = np.random.default_rng(0)
        q0 = robot.sample_configurations(args.batch, rng)
        delta = rng.normal(0.0, 1.0, (args.batch, 3))
        delta *= rng.uniform(0.02, 0.15, (args.batch, 1)) / np.linalg.norm(delta, axis=1, keepdims=True)
        line = (robot.tcp_pose, q0, delta, robot.lower, robot.upper, p.cartesian_step, p.line_pos_tol, p.line_rot_tol)
        kw = {"corrections": p.line_corrections, "jac": jac}
        print(f"{robot_name}: batch {args.batch}, {args.reps} calls each (CPU time per call)")
        t_new, (out, ok) = _time(lambda: follow_line(*line, **kw), args.reps)
        t_ref, (ref, ok_ref) = _time(lambda: follow_line_reference(*line, **kw), args.reps)
        dev = float(np.abs(out[ok] - ref[ok]).max(initial=0))
        _row("follow_line", t_ref, t_new, bool(np.array_equal(ok, ok_ref)), dev)

        s = StraightSearch(robot, None, None, 0.1, 0.02)
        target = robot.tcp_pose(q0[:1])[0]
        qc = np.clip(q0[:1] + rng.normal(0.0, 0.01, (args.batch, robot.dof)), robot.lower, robot.upper)
        t_new, (x, kept) = _time(lambda: s._continue_rows(qc, target), args.reps)
        t_ref, (xr, kept_ref) = _time(lambda: s._continue_rows_reference(qc, target), args.reps)
        dev = float(np.abs(x[kept] - xr[kept]).max(initial=0))
        _row("continuation", t_ref, t_new, bool(np.array_equal(kept, kept_ref)), dev)

        targets = robot.tcp_pose(q0)
        owner = np.repeat(np.arange(args.batch), 2)
        seeds = q0[owner] + rng.normal(0.0, 1.0, (len(owner), robot.dof)) * np.tile([0.05, 0.3], args.batch)[:, None]
        t_new, (qk, vk) = _time(lambda: _polish(robot, targets[owner], seeds, owner), args.reps)
        t_ref, (qr, vr) = _time(lambda: _polish_reference(robot, targets[owner], seeds, owner), args.reps)
        dev = float(np.abs(qk[vk] - qr[vk]).max(initial=0))
        _row("IK polish", t_ref, t_new, bool(np.array_equal(vk, vr)), dev)


if __name__ == "__main__":
    main()
