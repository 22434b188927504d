"""Augmentation: turn ∘ inverse = identity (features and labels); the permutation matches physics."""

import math
from dataclasses import replace

import numpy as np
import pytest
import torch

from grnfactory.learn.augment import QUARTER_TURN, inverse_turns, random_turns, turn_grasp_labels, turn_nodes
from grnfactory.learn.graph import build_graph
from grnfactory.learn.store import GraphStore
from grnfactory.learn.train import augment_batch
from grnfactory.scene import Scene
from tests.learn_fixtures import label_scene, make_scene


def _store(seed: int, n: int = 6) -> GraphStore:
    rng = np.random.default_rng(seed)
    graphs = []
    for i in range(n):
        s = make_scene(rng, i, n_fixed=8, n_movable=4)
        graphs.append(build_graph(s, {a.object_id: a for a in label_scene(s)}))
    return GraphStore.from_graphs(graphs, "panda")


def test_quarter_turn_is_the_documented_relabelling():
    names = ("Top", "Front", "Rear", "Right", "Left")
    new_from_old = {names[i]: names[j] for i, j in enumerate(QUARTER_TURN)}
    assert new_from_old == {"Top": "Top", "Front": "Left", "Rear": "Right", "Right": "Front", "Left": "Rear"}


def test_turn_then_inverse_is_identity_on_features_and_labels():
    b = _store(3).batch(np.arange(6))
    gen = torch.Generator().manual_seed(0)
    k = random_turns(b.x.shape[0], b.is_base, gen)
    assert (k[b.is_base] == 0).all() and len(set(k.tolist())) == 4
    x2 = turn_nodes(turn_nodes(b.x, k), inverse_turns(k))
    assert torch.equal(x2[:, :6], b.x[:, :6])
    dyaw = torch.remainder(x2[:, 6] - b.x[:, 6] + math.pi, 2 * math.pi) - math.pi
    assert dyaw.abs().max() < 1e-5
    for lab, kk in (
        (b.f, k),
        (b.f_mask, k),
        (b.ik, k),
        (b.ik_mask, k),
        (b.go, k[b.edge_index[1]]),
        (b.go_mask, k[b.edge_index[1]]),
    ):
        once = turn_grasp_labels(lab, kk)
        assert torch.equal(turn_grasp_labels(once, inverse_turns(kk)), lab)
    assert not torch.equal(turn_grasp_labels(b.ik, k), b.ik)  # the turn really permutes something
    # four quarter turns are the identity, two are the pi rotation (l, w back in place)
    four = torch.full_like(k, 4)
    assert torch.equal(turn_grasp_labels(b.ik, four % 4), b.ik)
    two = turn_nodes(b.x, torch.full_like(k, 2))
    assert torch.equal(two[:, :2], b.x[:, :2])


def _turn_object(scene: Scene, oid: str, k: int) -> Scene:
    objs = []
    for o in scene.objects:
        if o.id == oid:
            l, w, h = o.dimensions
            dims = (w, l, h) if k % 2 else (l, w, h)
            abs_p = replace(o.abs_pose, yaw=o.abs_pose.yaw + k * math.pi / 2)
            o = replace(o, dimensions=dims, abs_pose=abs_p, pose=scene.get(o.frame_id).abs_pose.relative(abs_p))
        objs.append(o)
    return replace(scene, objects=tuple(objs))


@pytest.mark.parametrize("k", [1, 2, 3])
def test_permutation_matches_relabelling_a_physically_turned_box(k):
    """Turn a movable box for real and relabel it with the geometric fixture labeller: the new labels
    must equal the old ones permuted by turn_grasp_labels; a turned obstacle changes no label."""
    rng = np.random.default_rng(11)
    checked = 0
    for i in range(6):
        s = make_scene(rng, i, n_fixed=8, n_movable=4)
        before = {a.object_id: a for a in label_scene(s) if a.status.value == "ok"}
        for oid, _a in before.items():
            t = _turn_object(s, oid, k)
            g0, g1 = (
                build_graph(s, before),
                build_graph(t, {b.object_id: b for b in label_scene(t) if b.status.value == "ok"}),
            )
            node = s.index_of(oid)
            kk = torch.tensor([k])
            assert np.array_equal(g1.edge_index, g0.edge_index)  # edges are turn-invariant
            assert torch.equal(
                turn_grasp_labels(torch.from_numpy(g0.f[node : node + 1]), kk), torch.from_numpy(g1.f[node : node + 1])
            )
            assert torch.equal(
                turn_grasp_labels(torch.from_numpy(g0.ik[node : node + 1]), kk),
                torch.from_numpy(g1.ik[node : node + 1]),
            )
            into = g0.edge_index[1] == node
            ke = torch.full((int(into.sum()),), k)
            assert torch.allclose(turn_grasp_labels(torch.from_numpy(g0.go[into]), ke), torch.from_numpy(g1.go[into]))
            checked += 1
        obstacle = next(o.id for o in s.objects if o.id.startswith("obstacle"))
        t = _turn_object(s, obstacle, k)
        g0, g1 = (
            build_graph(s, before),
            build_graph(t, {b.object_id: b for b in label_scene(t) if b.status.value == "ok"}),
        )
        assert np.array_equal(g0.f, g1.f) and np.array_equal(g0.ik, g1.ik) and np.allclose(g0.go, g1.go)
    assert checked > 10


def test_augment_batch_keeps_edges_and_masks_consistent():
    b = _store(5).batch(np.arange(6))
    a = augment_batch(b, torch.Generator().manual_seed(1))
    assert torch.equal(a.edge_index, b.edge_index)
    assert a.f_mask.sum() == b.f_mask.sum() and a.go_mask.sum() == b.go_mask.sum()
    assert torch.equal(a.x[a.is_base], b.x[b.is_base])
