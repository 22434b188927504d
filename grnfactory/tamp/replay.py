"""Verify-grade re-check of a plan: every trajectory replayed densely against the EXACT mesh checker.

Per step, in the state it acts on (states are rebuilt from the steps), segment by segment, at
``annotate.verify.REPLAY_RESOLUTION`` (0.005 rad) per joint:

- pick: ``transit`` (home -> pre-grasp, nothing may touch), ``approach`` (fingers may touch the
  object), ``lift`` (object attached; its support allowed while the TCP has risen less than
  ``lift_support_allowance``); it starts at home and its grasp configuration puts the TCP on the
  stated grasp pose (1 mm, 0.5°);
- place: ``carry`` (object attached, in the state without it), ``lower`` (attached, support allowed
  near the bottom), ``retreat`` (fingers may touch), ``transit`` (nothing may touch) in the state with
  the object at its placement; it starts where the pick ended, ends at home, and the grasp
  configuration holds the object exactly at the placement pose, which rests on its support and
  overlaps no other box;
- every configuration within the joint limits; the plan ends with the target placed.
"""

from __future__ import annotations

import numpy as np

from grnfactory.annotate.params import default_params
from grnfactory.scene import Pose, Scene
from grnfactory.tamp.geometry import Step, _grasp_indices, move_object, without
from grnfactory.tamp.placement import pose_is_free
from grnfactory.tamp.problems import Problem, top_of


def replay_plan(problem: Problem, steps: list[Step]) -> list[str]:
    """Problems found (empty: the plan re-verifies)."""
    from grnfactory.annotate.pipeline import _attachment
    from grnfactory.annotate.verify import REPLAY_RESOLUTION
    from grnfactory.planning import JOINT_LIMIT_TOL, densify
    from grnfactory.robots import get_robot
    from grnfactory.robots.exact import ExactChecker
    from grnfactory.robots.grasps import sample_grasps

    out: list[str] = []
    state = problem.scene
    if not steps or steps[-1].object != problem.target or steps[-1].action != "place":
        out.append("the plan does not end with the target placed")
    for k in range(0, len(steps) - 1, 2):
        pick, place = steps[k], steps[k + 1]
        tag = f"step {k} ({pick.object})"
        if (pick.action, place.action) != ("pick", "place") or pick.object != place.object or pick.robot != place.robot:
            out.append(f"{tag}: steps must come as pick + place of one object by one arm")
            continue
        robot = get_robot(pick.robot)
        p = default_params(pick.robot)
        lo, hi = np.asarray(robot.lower), np.asarray(robot.upper)
        obj = state.get(pick.object)
        if not np.allclose(obj.abs_pose.as_tuple(), pick.object_pose, atol=1e-6):
            out.append(f"{tag}: pick pose is not where the object is")
        new = move_object(state, pick.object, Pose(*place.object_pose), place.support)
        new_obj = new.get(pick.object)
        for st in (pick, place):
            t = st.trajectory
            if np.any(t < lo - JOINT_LIMIT_TOL) or np.any(t > hi + JOINT_LIMIT_TOL):
                out.append(f"{tag} {st.action}: leaves the joint limits")
        if not np.allclose(pick.trajectory[0], robot.home, atol=1e-9):
            out.append(f"{tag}: pick does not start at home")
        if not np.allclose(place.trajectory[0], pick.trajectory[-1], atol=1e-9):
            out.append(f"{tag}: place does not start where the pick ended")
        if not np.allclose(place.trajectory[-1], robot.home, atol=1e-6):
            out.append(f"{tag}: place does not end at home")
        g0 = sample_grasps(obj, robot)[pick.grasp_type]
        g1 = sample_grasps(new_obj, robot)[place.grasp_type]
        ig, ip = _grasp_indices(robot, pick.trajectory, g0.poses[pick.grasp_index], g0.pregrasp[pick.grasp_index])
        if not np.allclose(robot.tcp_pose(pick.trajectory[ig : ig + 1])[0], g0.poses[pick.grasp_index], atol=1e-3):
            out.append(f"{tag}: no pick configuration puts the TCP on the grasp pose")
        sup = new.get(place.support)
        if abs(new_obj.abs_pose.z - (top_of(sup) + new_obj.dimensions[2] / 2)) > 1e-6 or not pose_is_free(
            new, pick.object, new_obj.abs_pose, 0.0
        ):
            out.append(f"{tag}: placement does not rest free on {place.support}")
        ex_old, ex_new, ex_carry = ExactChecker(robot, state), ExactChecker(robot, new), None
        psegs = {n: (a, b) for n, a, b in place.segments}
        lower_end = psegs.get("lower", (0, 0))[1]
        if not np.allclose(robot.tcp_pose(place.trajectory[lower_end : lower_end + 1])[0],
                           g1.poses[place.grasp_index], atol=1e-3):  # fmt: skip
            out.append(f"{tag}: the place grasp configuration does not hold the object at the placement pose")

        def check(
            name: str,
            ex,
            seg: np.ndarray,
            attach=None,
            touch: str | None = None,
            base: float = 0.0,
            robot=robot,
            allowance: float = p.lift_support_allowance,
            tag: str = tag,
        ) -> None:
            if attach is None:
                bad = np.asarray(ex.check(seg, allow_touch=touch).in_collision, bool)
            else:
                o, grasp, sup_id = attach
                rise = robot.tcp_pose(seg)[:, 2, 3] - base
                near = rise < allowance
                bad = np.zeros(len(seg), bool)
                for mask, ignore in ((near, (o.id, sup_id)), (~near, (o.id,))):
                    if mask.any():
                        bad[mask] = np.asarray(
                            ex.check(seg[mask], attached=_attachment(o, grasp, ignore), allow_touch=touch).in_collision,
                            bool,
                        )
            if bad.any():
                out.append(f"{tag} {name}: collides at {int(bad.sum())} of {len(seg)} dense states (exact checker)")

        T0, T1 = g0.poses[pick.grasp_index], g1.poses[place.grasp_index]
        tr = pick.trajectory
        check("transit", ex_old, densify(tr[: ip + 1], REPLAY_RESOLUTION))
        check("approach", ex_old, densify(tr[ip : ig + 1], REPLAY_RESOLUTION), touch=obj.id)
        check("lift", ex_old, densify(tr[ig:], REPLAY_RESOLUTION), (obj, T0, obj.frame_id), obj.id, T0[2, 3])
        pt = place.trajectory
        for name, (a, b) in psegs.items():
            seg = densify(pt[a : b + 1], REPLAY_RESOLUTION)
            if name == "carry":
                ex_carry = ex_carry or ExactChecker(robot, without(state, obj.id))
                # attached as held since the pick; no support contact allowed in the air
                check(name, ex_carry, seg, (obj, T0, "__none__"), None, -1e9)
            elif name == "lower":
                check(name, ex_new, seg, (new_obj, T1, place.support), new_obj.id, T1[2, 3])
            elif name == "retreat":
                check(name, ex_new, seg, touch=obj.id)
            else:
                check(name, ex_new, seg)
        state = new
    return out


def final_state(problem: Problem, steps: list[Step]) -> Scene:
    state = problem.scene
    for st in steps:
        if st.action == "place":
            state = move_object(state, st.object, Pose(*st.object_pose), st.support)
    return state
