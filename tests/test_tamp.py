"""The GRN planner (paper Alg. 1) and the baseline on hand-made corridor problems, the problem
families, the plan file and its exact replay. The model is a tiny one trained on rule labels: the
planner verifies everything geometrically, so these results must hold whatever the model's quality."""

import json

import numpy as np
import pytest
import torch
from click.testing import CliRunner

from grnfactory.cli import main
from grnfactory.tamp.planfile import steps_from_dict
from grnfactory.tamp.problems import FAMILIES, ProblemError, make_problem
from grnfactory.tamp.replay import replay_plan
from tests.learn_fixtures import write_dataset


@pytest.fixture(scope="module")
def ckpt(tmp_path_factory):
    root = write_dataset(tmp_path_factory.mktemp("tamp") / "ds", {"train": 8, "val": 2, "test": 2}, seed=3)
    out = root.parent / "ck"
    threads = torch.get_num_threads()
    args = ["train", str(root), "--robot", "panda", "--out", str(out), "--epochs", "1", "--threads", "1", "--quiet"]
    r = CliRunner().invoke(main, args)
    assert r.exit_code == 0, r.output
    yield out / "grn.pt"
    torch.set_num_threads(threads)


def _plan(ckpt, tmp_path, family, seed, *extra):
    out = tmp_path / "plan.json"
    r = CliRunner().invoke(main, ["plan", str(ckpt), "--problem", family, "--seed", str(seed), "--out", str(out),
                                  "--budget", "120", *extra])  # fmt: skip
    return r, (json.loads(out.read_text()) if out.exists() else None)


def _objects(d):
    return [(s["action"], s["object"]) for s in d["steps"]]


def test_chain_a_blocks_b_blocks_target_moves_a_then_b_then_target(ckpt, tmp_path):
    r, d = _plan(ckpt, tmp_path, "corridor", 2, "--png", str(tmp_path / "r.png"), "--json")
    assert r.exit_code == 0, r.output
    assert json.loads(r.output)["status"] == "solved"
    assert [o for a, o in _objects(d) if a == "pick"] == ["object2", "object1", "object0"]
    assert [a for a, _ in _objects(d)] == ["pick", "place"] * 3
    assert d["format"] == "grnfactory.plan" and d["stats"]["grn_queries"] >= 1 and d["stats"]["geometric_calls"] >= 3
    assert (tmp_path / "r.png").stat().st_size > 0
    problem = make_problem("corridor", 2)
    assert replay_plan(problem, steps_from_dict(d)) == []


def test_only_the_free_side_is_freed(ckpt, tmp_path):
    r, d = _plan(ckpt, tmp_path, "corridor-extra", 0)
    assert r.exit_code == 0, r.output
    picks = [s for s in d["steps"] if s["action"] == "pick"]
    assert [s["object"] for s in picks] == ["object1", "object0"]  # the unrelated object2 stays
    assert picks[-1]["grasp_type"] == "Rear"  # the only side without a fixed blocker
    assert replay_plan(make_problem("corridor-extra", 0), steps_from_dict(d)) == []


def test_unsolvable_problem_ends_with_no_plan_exit_1(ckpt, tmp_path):
    r, d = _plan(ckpt, tmp_path, "corridor-closed", 1)
    assert r.exit_code == 1
    assert r.output.splitlines()[-1].startswith("Error: no plan")
    assert d["status"] == "no_plan" and d["steps"] == []


def test_baseline_solves_the_chain_with_the_same_geometry(tmp_path):
    out = tmp_path / "b.json"
    r = CliRunner().invoke(main, ["plan", "--problem", "corridor", "--seed", "1", "--baseline", "--out", str(out)])
    assert r.exit_code == 0, r.output
    d = json.loads(out.read_text())
    assert d["planner"] == "baseline" and d["stats"]["grn_queries"] == 0
    assert [s["object"] for s in d["steps"] if s["action"] == "pick"] == ["object1", "object0"]
    assert replay_plan(make_problem("corridor", 1), steps_from_dict(d)) == []


def test_replay_rejects_a_corrupted_plan(ckpt, tmp_path):
    _, d = _plan(ckpt, tmp_path, "corridor", 1)
    steps = steps_from_dict(d)
    problem = make_problem("corridor", 1)
    assert replay_plan(problem, steps) == []
    bad = steps_from_dict(d)
    place = bad[1]
    a, b = next((a, b) for n, a, b in place.segments if n == "transit")
    # route the way home through a configuration the exact checker finds in collision there
    from grnfactory.robots import get_robot
    from grnfactory.robots.exact import ExactChecker
    from grnfactory.tamp.replay import final_state

    robot = get_robot("panda")
    ex = ExactChecker(robot, final_state(problem, bad[:2]))
    qs = robot.sample_configurations(200, np.random.default_rng(4))
    hit = qs[np.asarray(ex.check(qs).in_collision, bool)]
    assert len(hit)
    place.trajectory[(a + b) // 2] = hit[0]
    issues = replay_plan(problem, bad)
    assert any("transit" in i and "collides" in i for i in issues), issues
    moved = steps_from_dict(d)
    moved[1].object_pose = (moved[1].object_pose[0], -0.15, *moved[1].object_pose[2:])  # into the corridor
    assert replay_plan(problem, moved)


def test_problem_families_are_seeded_and_valid():
    for family in FAMILIES:
        seen = set()
        for seed in range(10):
            p = make_problem(family, seed)
            again = make_problem(family, seed)
            assert p.scene.to_dict() == again.scene.to_dict()
            p.scene.check_conventions()
            seen.add(json.dumps(p.scene.to_dict()["objects"]))
        assert len(seen) == 10, family
    assert len(make_problem("access-27", 0).scene.movable) == 28  # the target and 27 blockers
    assert make_problem("clutter", 0).robots == ("pr2_right", "pr2_left")
    with pytest.raises(ProblemError, match="unknown problem"):
        make_problem("nope", 0)


def test_plan_cli_errors(ckpt, tmp_path):
    r = CliRunner().invoke(main, ["plan", str(ckpt), "--problem", "clutter", "--out", str(tmp_path / "p.json")])
    assert r.exit_code == 1 and r.output.startswith("Error: no checkpoint for robot(s) pr2_right, pr2_left")
    r = CliRunner().invoke(main, ["plan", str(ckpt), "--problem", "nope", "--out", str(tmp_path / "p.json")])
    assert r.exit_code == 1 and "unknown problem" in r.output and "Traceback" not in r.output


def test_handover_one_query_equals_one_query_per_candidate(ckpt, tmp_path):
    from grnfactory.learn.checkpoint import load_checkpoint
    from grnfactory.tamp.handover import (
        candidates_scene,
        draw_handover,
        grn_candidate_probs,
        handover_query,
        in_robot_frame,
        sample_positions,
    )

    problem = make_problem("handover", 1)
    model, _ = load_checkpoint(ckpt)
    pos = sample_positions(problem, 6, np.random.default_rng(0))
    for bp in problem.base_poses:
        together = grn_candidate_probs(model, in_robot_frame(candidates_scene(problem, pos), bp), "panda")
        alone = [grn_candidate_probs(model, in_robot_frame(candidates_scene(problem, pos[k : k + 1]), bp), "panda")[0]
                 for k in range(len(pos))]  # fmt: skip
        np.testing.assert_allclose(together, alone, rtol=1e-5, atol=1e-6)
    # panda_b stands at x = 1.0 facing -x: the wall plane is 0.5 m in front of it as well
    b = in_robot_frame(candidates_scene(problem, pos[:1]), problem.base_poses[1]).get("object0").abs_pose
    assert (
        b.x == pytest.approx(1.0 - pos[0, 0]) and b.y == pytest.approx(-pos[0, 1]) and b.z == pytest.approx(pos[0, 2])
    )
    res = handover_query(problem, ckpt, n=4, seed=0)
    assert res["grn_queries"] == 2 and len(res["truth"]) == 4 and 0.0 <= res["recall"] <= 1.0
    assert draw_handover(problem, res, tmp_path / "h.png").stat().st_size > 0


def test_handover_positions_near_the_wall_never_inside_it():
    from grnfactory.tamp.handover import WALL_BAND, candidates_scene, sample_positions

    problem = make_problem("handover", 2)
    pos = sample_positions(problem, 200, np.random.default_rng(5))
    assert np.all(np.abs(pos[:, 0] - 0.5) <= WALL_BAND) and len(np.unique(pos, axis=0)) == 200
    scene = candidates_scene(problem, pos)
    walls = [o for o in scene.fixed_objects if o.id != "base"]
    for k in range(len(pos)):
        o = scene.get(f"object{k}")
        lo = np.asarray(o.abs_pose.as_tuple()[:3]) - np.asarray(o.dimensions) / 2
        hi = lo + np.asarray(o.dimensions)
        for w in walls:
            wlo = np.asarray(w.abs_pose.as_tuple()[:3]) - np.asarray(w.dimensions) / 2
            assert np.any(hi <= wlo + 1e-9) or np.any(lo >= wlo + np.asarray(w.dimensions) - 1e-9), (k, w.id)
    # both sides of the wall and the windows are all represented
    assert (pos[:, 0] < 0.48).any() and (pos[:, 0] > 0.52).any() and (np.abs(pos[:, 0] - 0.5) < 0.02).any()


def test_pan_axis_of_the_registered_arms():
    from grnfactory.tamp.placement import pan_axis

    assert pan_axis("panda")[0] == 0 and np.allclose(pan_axis("panda")[1:], 0.0, atol=1e-9)
    j, x, y = pan_axis("pr2_right")
    assert j == 1 and x == pytest.approx(-0.05) and y == pytest.approx(-0.188)  # shoulder pan, not the torso lift
    assert pan_axis("pr2_left")[2] == pytest.approx(0.188)


def test_footprint_distance_matches_a_brute_force_sampling():
    from grnfactory.tamp.placement import footprint_distance

    rng = np.random.default_rng(1)

    def quad(cx, cy, l, w, yaw):
        c, s = np.cos(yaw), np.sin(yaw)
        return np.array([[l, w], [-l, w], [-l, -w], [l, -w]]) @ np.array([[c, s], [-s, c]]) + [cx, cy]

    a = np.stack([quad(*rng.uniform(-0.3, 0.3, 2), *rng.uniform(0.02, 0.1, 2), rng.uniform(-3, 3)) for _ in range(12)])
    b = np.stack([quad(*rng.uniform(-0.3, 0.3, 2), *rng.uniform(0.02, 0.1, 2), rng.uniform(-3, 3)) for _ in range(9)])
    d = footprint_distance(a, b)

    def boundary(q, n=400):
        t = np.linspace(0, 1, n, endpoint=False)[:, None]
        return np.concatenate([q[k] + t * (q[(k + 1) % 4] - q[k]) for k in range(4)])

    def inside(q, p):
        e = np.roll(q, -1, axis=0) - q
        cross = e[:, 0] * (p[:, None, 1] - q[:, 1]) - e[:, 1] * (p[:, None, 0] - q[:, 0])
        return np.all(cross >= 0, axis=1) | np.all(cross <= 0, axis=1)

    for i in range(len(a)):
        for j in range(len(b)):
            pa, pb = boundary(a[i]), boundary(b[j])
            overlap = inside(b[j], pa).any() or inside(a[i], pb).any()
            if overlap:
                assert d[i, j] == 0.0
            else:
                brute = np.linalg.norm(pa[:, None] - pb[None], axis=-1).min()
                assert d[i, j] == pytest.approx(brute, abs=2e-3)


def test_ring_placements_turn_the_pick_pose_about_the_pan_axis():
    """The shared sampler's first proposals lie on the object's circle about the Panda's first joint,
    with its yaw turned by the same angle, inside a region, free, and spaced; and at such a pose
    the pick's grasp configuration with joint 1 turned is an exact IK solution."""
    from grnfactory.robots.grasps import sample_grasps
    from grnfactory.tamp.geometry import GeometricPlanner, _turned_grasp, move_object
    from grnfactory.tamp.placement import MIN_SPACING, pose_is_free

    problem = make_problem("corridor", 0)  # the target alone: pickable with its Rear grasp
    geo = GeometricPlanner(problem, 8)
    rng = np.random.default_rng(0)
    a = geo.pick(problem.scene, "panda", "object0", rng)
    assert a.action_feasible
    pick = geo.pick_step(problem.scene, "panda", a)
    cands = geo.placements(problem.scene, pick, problem.regions, rng)
    assert len(cands) == 8
    p0 = problem.scene.get("object0").abs_pose
    r0 = np.hypot(p0.x, p0.y)
    on_ring = [(p, s) for p, s in cands if abs(np.hypot(p.x, p.y) - r0) < 1e-9]
    assert on_ring, "no proposal on the pick's own circle"
    for p, s in cands:
        reg = [r for r in problem.regions if r.support == s]
        assert any(r.x[0] <= p.x <= r.x[1] and r.y[0] <= p.y <= r.y[1] for r in reg)
        assert pose_is_free(problem.scene, "object0", p)
    xy = np.array([[p.x, p.y] for p, _ in cands])
    assert np.min(np.linalg.norm(xy[:, None] - xy[None], axis=-1) + np.eye(len(xy))) >= MIN_SPACING - 1e-9
    p, s = on_ring[0]
    theta = np.arctan2(p.y, p.x) - np.arctan2(p0.y, p0.x)
    assert np.angle(np.exp(1j * (p.yaw - p0.yaw - theta))) == pytest.approx(0.0, abs=1e-9)
    new = move_object(problem.scene, "object0", p, s)
    T = np.asarray(sample_grasps(new.get("object0"), geo.robots["panda"])[pick.grasp_type].poses[pick.grasp_index])
    if abs(new.get("object0").abs_pose.z - p0.z) < 1e-9:  # same support height: the turn is exact
        q = _turned_grasp(geo.robots["panda"], pick, p, T)
        assert q is not None and q[0] != pytest.approx(pick.trajectory[0][0])


def _verdict(p_action, ik=1.0, rho=None, p_type=0.0):
    from grnfactory.labels import GRASP_TYPES
    from grnfactory.tamp.planner import Verdict

    rho = rho or {}
    return Verdict(p_action, dict.fromkeys(GRASP_TYPES, p_type), dict.fromkeys(GRASP_TYPES, ik),
                   {g: dict(rho.get(g, {})) for g in GRASP_TYPES})  # fmt: skip


def test_alg1_keeps_the_candidate_with_the_shortest_complete_sub_plan():
    """T's Right type has one blocker (A) that needs two more moves (B, C) before it; its Rear type
    has two blockers that are free: the full sub-plans are 3 and 2 moves, and Rear wins although
    Right has fewer direct blockers. A type predicted infeasible with nothing movable to blame
    (Left: only a fixed ratio below T_FIXED) is no candidate."""
    from grnfactory.tamp.planner import alg1

    fixed = {"wall"}
    v = {
        "T": _verdict(
            0.1,
            rho={
                "Right": {"A": 1.0},
                "Rear": {"D": 0.9, "E": 0.6},
                "Left": {"wall": 0.5},
                "Top": {"wall": 1.0},
                "Front": {"wall": 1.0},
            },
        ),  # fmt: skip
        "A": _verdict(0.1, rho={g: {"B": 0.8, "C": 0.7} for g in ("Top", "Front", "Rear", "Right", "Left")}),
        "B": _verdict(0.9),
        "C": _verdict(0.9),
        "D": _verdict(0.9),
        "E": _verdict(0.8),
    }
    moves = alg1("T", {"panda": v}, fixed, 0.5, 0.5, 0.9)
    assert [(m.object, m.grasp_types) for m in moves] == [("D", ()), ("E", ()), ("T", ("Rear",))]
    # without Rear, Right's chain is the plan; with Right's blocker unfreeable, no plan at all
    v["T"].rho["Rear"] = {"wall": 0.95}
    moves = alg1("T", {"panda": v}, fixed, 0.5, 0.5, 0.9)
    assert [m.object for m in moves] == ["B", "C", "A", "T"] and moves[-1].grasp_types == ("Right",)
    v["B"] = _verdict(0.1)
    assert alg1("T", {"panda": v}, fixed, 0.5, 0.5, 0.9) is None


def test_settings_clock_and_the_call_log(tmp_path):
    from grnfactory.errors import GrnFactoryError
    from grnfactory.tamp.planner import Settings, baseline_plan

    with pytest.raises(GrnFactoryError, match="clock must be cpu or wall"):
        Settings(clock="sun").timer()
    res = baseline_plan(make_problem("corridor", 1), Settings(clock="wall"), seed=0)
    assert res.status == "solved" and res.geometric_calls == len(res.calls) >= 4
    assert [c.kind for c in res.calls].count("pick") >= 2 and all(c.time_s >= 0 for c in res.calls)
    assert res.calls[-1].kind == "place" and res.calls[-1].feasible and res.calls[-1].object == "object0"
