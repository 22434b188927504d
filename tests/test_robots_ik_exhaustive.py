"""Exhaustive IK: closed forms against FK and the libraries, the reach proof, adaptive refinement."""

from __future__ import annotations

import numpy as np
import pytest

from grnfactory.robots import get_robot, ik
from grnfactory.robots._ik_kernels import CLAMP

ROBOTS = ["panda", "pr2_right", "pr2_left"]


@pytest.fixture(scope="module", params=ROBOTS)
def robot(request):
    return get_robot(request.param)


def _near_limits(robot, n: int, rng: np.random.Generator) -> np.ndarray:
    """Configurations with several joints within 2 % of a limit: their targets' in-limit solution
    sets are narrow in the free parameters (what a coarse grid misses)."""
    q = robot.sample_configurations(n, rng)
    lo, hi = np.asarray(robot.lower), np.asarray(robot.upper)
    for row in q:
        for j in rng.choice(robot.dof, size=3, replace=False):
            f = rng.uniform(0.0, 0.02)
            row[j] = lo[j] + f * (hi[j] - lo[j]) if rng.random() < 0.5 else hi[j] - f * (hi[j] - lo[j])
    return q


def test_closed_form_reproduces_fk_configurations(robot):
    rng = np.random.default_rng(3)
    q = robot.sample_configurations(300, rng)
    T = robot.tcp_pose(q)
    Q, v, m = ik.branches(robot, T, np.arange(len(q)), q[:, list(ik.free_columns(robot))])
    d = np.nan_to_num(np.abs(Q - q[:, None, :]), nan=9.0).max(axis=-1)
    assert np.all(d.min(axis=1) < 1e-6)  # the configuration itself is one of the 8 branches
    assert np.all(v[np.arange(len(q)), d.argmin(axis=1)] == 0.0)
    fin = np.isfinite(Q[..., 1])
    assert np.all(m[~fin] < -CLAMP) and np.all(m[fin] >= -CLAMP)
    exact = fin & (m >= 0)  # (branches with a clamped domain argument are only near the target)
    Tq = robot.tcp_pose(Q[exact])  # every exact branch reaches the target, in limits or not
    tg = np.repeat(T[:, None], 8, axis=1)[exact]
    assert np.linalg.norm(Tq[:, :3, 3] - tg[:, :3, 3], axis=1).max() < 1e-9
    assert ik.rotation_angle(Tq[:, :3, :3], tg[:, :3, :3]).max() < 1e-6


def test_closed_form_finds_every_library_solution(robot):
    rng = np.random.default_rng(4)
    T = robot.tcp_pose(robot.sample_configurations(40, rng))
    n_lib = 0
    for t in T:
        lib = ik.library_raw_solutions(robot, t)
        ours = ik.raw_solutions(robot, t)
        n_lib += len(lib)
        err = np.linalg.norm(robot.tcp_pose(lib)[:, :3, 3] - t[:3, 3], axis=1) if len(lib) else []
        for x, e in zip(lib, err, strict=True):
            # exact library solutions are among ours (approximate ones, a clamped acos near a fold
            # within the 1 mm tolerance, are not: the target is then still solved, below)
            if e < 1e-7:
                assert len(ours) and np.abs(ours - x).max(axis=1).min() < 1e-6
        if len(lib):
            assert len(ik.solve_ik(robot, t)) > 0
    assert n_lib > 40


def test_reach_proof_never_rejects_a_reachable_target(robot):
    rng = np.random.default_rng(5)
    q = np.concatenate([robot.sample_configurations(2000, rng), _near_limits(robot, 500, rng)])
    assert not ik.reach_excluded(robot, robot.tcp_pose(q)).any()
    far = robot.tcp_pose(robot.sample_configurations(50, rng))
    u = rng.normal(size=(50, 3))
    far[:, :3, 3] = 3.0 * u / np.linalg.norm(u, axis=1)[:, None]  # 3 m from the base: out of reach
    assert ik.reach_excluded(robot, far).all()


def test_every_fk_target_is_solved_including_narrow_ones(robot):
    """A target made by FK of an in-limit configuration has a solution, so the exhaustive search
    must never say no_ik for it; near-limit configurations give narrow solution intervals, and
    for some of them the old fixed grid (the libraries at 48 / 6 x 16 samples) finds nothing."""
    rng = np.random.default_rng(6)
    q = _near_limits(robot, 300, rng)
    T = robot.tcp_pose(q)
    sols = ik.solve_ik_batch(robot, T)
    assert all(len(s) >= 1 for s in sols)
    for s, t in zip(sols, T, strict=True):
        assert len(s) <= 8 and ik.verify_solutions(robot, s, t).all()
    grid = np.array([len(ik.raw_solutions(robot, t)) for t in T])  # the coarse grid alone
    assert (grid == 0).any(), "no narrow case in the sample: the refinement is not exercised"


def test_issue_case_missed_by_the_48_grid_is_found():
    """panda-3d-4 test scene_11/object0 Left candidate 5 (issue 9): the old 48-value q7 grid left it
    no_ik; it has the solution quoted in the issue."""
    panda = get_robot("panda")
    q = np.array([-0.031, -1.59363, 2.08091, -0.42853, -2.88083, 2.80777, 1.6051])
    T = panda.tcp_pose(q[None])[0]
    assert len(ik.solve_ik_library(panda, T)) == 0
    s = ik.solve_ik(panda, T)
    assert len(s) >= 1 and ik.verify_solutions(panda, s, T).all()


def test_deterministic_and_batch_equals_single(robot):
    rng = np.random.default_rng(7)
    T = robot.tcp_pose(np.concatenate([robot.sample_configurations(20, rng), _near_limits(robot, 20, rng)]))
    T[::3, :3, 3] += 0.2  # some unreachable / refined ones
    a = ik.solve_ik_batch(robot, T)
    b = ik.solve_ik_batch(robot, T)
    for x, y, t in zip(a, b, T, strict=True):
        np.testing.assert_array_equal(x, y)
        np.testing.assert_array_equal(x, ik.solve_ik(robot, t))
        assert x.shape[1] == robot.dof
        assert ik.verify_solutions(robot, x, t).all()
        if len(x) > 1:
            d = np.linalg.norm(x[:, None] - x[None], axis=-1)[np.triu_indices(len(x), 1)]
            assert d.min() >= ik.DISTINCT_DIST


def test_refined_solutions_are_checked_against_their_own_target():
    # panda-3d-4 test seed 20261221 scene_56/object1, Top candidates 0 and 1: 0 is solved on the
    # coarse grid, 1 has no solution and goes to the adaptive search. That search once FK-checked
    # its branches against targets[i] instead of targets[todo[i]] (here: candidate 0's pose), so
    # the batch returned 2 solutions for candidate 1 that miss its pose (verify found the label).
    panda = get_robot("panda")
    rot = np.array([[-0.2943130452109351, 0.955709072583632, 0.0], [0.955709072583632, 0.2943130452109351, 0.0],
                    [0.0, 0.0, -1.0]])  # fmt: skip
    T = np.tile(np.eye(4), (2, 1, 1))
    T[:, :3, :3] = rot
    T[0, :3, 3] = [0.708618526589881, 0.37580532568291497, 0.05566530046587497]
    T[1, :3, 3] = [0.703195229186996, 0.3934161472744001, 0.05566530046587497]
    batch = ik.solve_ik_batch(panda, T)
    for s, t in zip(batch, T, strict=True):
        assert ik.verify_solutions(panda, s, t).all()
        np.testing.assert_array_equal(s, ik.solve_ik(panda, t))
    assert [len(s) for s in batch] == [8, 0]


def test_raw_solutions_batch_matches_single(robot):
    rng = np.random.default_rng(8)
    T = robot.tcp_pose(robot.sample_configurations(15, rng))
    free = ik.free_parameters(robot, rng, 10)
    batch = ik.raw_solutions_batch(robot, T, free)
    assert len(batch) == len(T)
    for s, t in zip(batch, T, strict=True):
        np.testing.assert_array_equal(s, ik.raw_solutions(robot, t, free))
        assert ik.verify_solutions(robot, s, t).all()
        np.testing.assert_array_equal(s[:, list(ik.free_columns(robot))].shape, (len(s), len(free[0])))


def test_target_just_beyond_exact_reach_is_solved_within_tolerance():
    """0.7 mm beyond the stretched arm there is no exact solution, but one within the 1 mm FK
    tolerance: the branches evaluated with a clamped acos argument (CLAMP) find it."""
    panda = get_robot("panda")
    rng = np.random.default_rng(9)
    n_solved = 0
    for _ in range(5):
        q = panda.sample_configurations(1, rng)
        q[0, 3] = panda.upper[3]  # elbow at its straightest
        T = panda.tcp_pose(q)[0]
        p2 = panda.tree.frames(q)[0, 1, :3, 3]
        p6 = panda.tree.frames(q)[0, 5, :3, 3]
        T[:3, 3] += 0.0007 * (p6 - p2) / np.linalg.norm(p6 - p2)
        s = ik.solve_ik(panda, T)
        assert ik.verify_solutions(panda, s, T).all()
        n_solved += len(s) > 0
    assert n_solved == 5


def test_boundary_target_needs_the_polish(monkeypatch):
    """panda-3d-4 val scene_10/object0 candidate 28: no exact solution (the elbow's acos argument is
    0.5 % out of range), the clamped branches miss by 4 mm, yet a configuration within 0.3 mm
    exists (verify's random-restart DLS found it): the polish of the nearest misses finds it."""
    panda = get_robot("panda")
    T = np.array(
        [
            [0.0, 0.275046702061, -0.961430866826, 0.259402628957],
            [0.0, -0.961430866826, -0.275046702061, -0.642596973275],
            [-1.0, 0.0, 0.0, 0.041008449983],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )
    s = ik.solve_ik(panda, T)
    assert len(s) >= 1 and ik.verify_solutions(panda, s, T).all()
    monkeypatch.setattr(ik, "POLISH_SEEDS", 0)
    assert len(ik.solve_ik(panda, T)) == 0


def test_polish_seeds_come_from_the_finest_level_of_clamped_cells(monkeypatch):
    """A Panda target 14.5 mm beyond the pose of a straight elbow (a cold review's sweep): no exact
    branch, the clamped branches miss by 5.15 mm at the coarse levels and 4.60 mm only at the
    finest one, and only the polish from those finest near misses reaches a configuration within
    0.94 mm. A rule that stopped refining cells where a clamped branch misses by more than the
    tolerance (tried: it lost 40 of 300 such targets) must not come back: the target is solved, and
    only through the polish."""
    panda = get_robot("panda")
    T = np.array(
        [
            [-0.49295679410843, 0.608605772686545, -0.621765721630706, -0.380674621166264],
            [-0.71504641398733, 0.123744047209554, 0.688037816274701, -0.380174771586577],
            [0.49568359362218, 0.783764265728422, 0.374180906489078, 0.973357388143763],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )
    s = ik.solve_ik(panda, T)
    assert len(s) >= 1 and ik.verify_solutions(panda, s, T).all()
    monkeypatch.setattr(ik, "POLISH_SEEDS", 0)
    assert len(ik.solve_ik(panda, T)) == 0
