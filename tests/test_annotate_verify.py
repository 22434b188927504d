"""``verify``'s IK re-check is a genuinely more exhaustive, independent search than the annotator's."""

from __future__ import annotations

import _annot_scenes as S
import numpy as np
import pytest

from grnfactory.annotate import ObjectAnnotator, default_params, task_rng
from grnfactory.annotate.verify import LabelVerifier, dls_ik, exhaustive_ik_solved
from grnfactory.robots import ik


@pytest.fixture(scope="module")
def panda():
    from grnfactory.robots import get_robot

    return get_robot("panda")


def annotate(robot, scene):
    a = ObjectAnnotator(robot, scene, default_params(robot.name)).annotate(
        "object0", task_rng(robot.name, scene.split, scene.scene_id, "object0")
    )
    a.validate()
    return a


def test_clean_labels_pass_verify(panda):
    scene = S.free_object()
    a = annotate(panda, scene)
    assert a.action_feasible
    assert LabelVerifier(panda, scene, default_params("panda")).verify(a) == []


def test_ik_labels_from_a_coarse_search_are_caught(panda, monkeypatch):
    # The grid is made coarse for BOTH the annotator and verify's first pass: a verify that only
    # repeats the annotator's search finds nothing; the exhaustive one must find the missed IK.
    monkeypatch.setattr(ik, "PANDA_Q7_SAMPLES", 2)
    monkeypatch.setattr(ik, "REFINE_LEVELS", {"geofik": 0, "ikfast": 0})  # no adaptive refinement
    monkeypatch.setattr(ik, "POLISH_SEEDS", 0)
    scene = S.free_object()
    a = annotate(panda, scene)
    found = [d for d in LabelVerifier(panda, scene, default_params("panda")).verify(a) if d.check == "ik"]
    assert found, "coarse-grid no_ik labels were not caught"
    assert all("exhaustive IK leaves" in d.message for d in found)


def test_solve_ik_rng_adds_free_parameter_samples(panda, monkeypatch):
    monkeypatch.setattr(ik, "PANDA_Q7_SAMPLES", 1)
    rng = np.random.default_rng(5)
    q = panda.sample_configurations(30, rng)
    targets = panda.tcp_pose(q)
    grid = np.array([len(ik.solve_ik(panda, t)) for t in targets])
    rand = np.array([len(ik.solve_ik(panda, t, rng=np.random.default_rng(1))) for t in targets])
    assert np.all(rand >= grid) and rand.sum() > grid.sum()
    # deterministic for a given seed
    again = np.array([len(ik.solve_ik(panda, t, rng=np.random.default_rng(1))) for t in targets])
    np.testing.assert_array_equal(rand, again)


@pytest.mark.parametrize("name", ["panda", "pr2_right"])
def test_dls_ik_solves_reachable_targets_and_none_out_of_reach(name):
    from grnfactory.robots import get_robot

    robot = get_robot(name)
    rng = np.random.default_rng(2)
    targets = robot.tcp_pose(robot.sample_configurations(12, rng))
    assert dls_ik(robot, targets, rng).mean() >= 0.9  # FK of in-limit configurations: reachable
    far = targets.copy()
    far[:, :3, 3] += np.array([3.0, 0.0, 0.0])  # 3 m further: beyond any arm's reach
    assert not exhaustive_ik_solved(robot, far, rng).any()
