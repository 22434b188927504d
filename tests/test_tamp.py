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
    a, b = next((a, b) for n, a, b in place.segments if n == "retreat")
    place.trajectory[a + 1 : b] += 0.4  # swing the retreat through the scene
    assert replay_plan(problem, bad)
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
    assert b.x == pytest.approx(0.5) and b.y == pytest.approx(-pos[0, 1]) and b.z == pytest.approx(pos[0, 2])
    res = handover_query(problem, ckpt, n=4, seed=0)
    assert res["grn_queries"] == 2 and len(res["truth"]) == 4 and 0.0 <= res["recall"] <= 1.0
    assert draw_handover(problem, res, tmp_path / "h.png").stat().st_size > 0
