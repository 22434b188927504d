"""The fast inference path (learn/fast.py) equals the reference (build_graph + GraphStore + PyG GRN)."""

import numpy as np
import pytest
import torch

from grnfactory.generate.sampler import generate_scene
from grnfactory.learn.fast import FastGRN, Predictor, scene_graphs
from grnfactory.learn.graph import build_graph, planning_frame
from grnfactory.learn.models import ModelConfig, build_model
from grnfactory.learn.store import GraphStore
from grnfactory.recipes import load_recipe
from tests.learn_fixtures import make_scene

TOL = 1e-5


def _real_scenes(recipe: str, n: int) -> list:
    r = load_recipe(recipe)
    return [generate_scene(r, "test", i) for i in range(n)]


def _compare(model, scenes, robot):
    transform = planning_frame(robot)
    store = GraphStore.from_graphs([build_graph(s, None, transform) for s in scenes], robot)
    b = store.batch(np.arange(len(scenes)))
    g = scene_graphs(scenes, transform)
    assert np.array_equal(b.x.numpy(), g.x)
    assert np.array_equal(b.edge_index[0].numpy(), g.src) and np.array_equal(b.edge_index[1].numpy(), g.dst)
    assert np.array_equal(b.edge_kind.numpy(), g.kind) and np.array_equal(b.movable_index.numpy(), g.movable_index)
    with torch.no_grad():
        ref = model(b, mode="predict")
    f, ik, go = FastGRN(model)(g)
    for a, r in ((f, ref.f), (ik, ref.ik), (go, ref.go)):
        assert a.shape == r.shape
        assert float((a - r).abs().max()) <= TOL
    return g


@pytest.mark.parametrize(
    ("recipe", "robot", "go_output", "go_features"),
    [
        ("panda-3d-4", "panda", "hardtanh_st", "raw"),
        ("panda-3d-4", "panda", "sigmoid", "relative"),
        ("panda-3d-20", "panda", "hardtanh_st", "relative"),
        ("pr2-3d-4", "pr2_right", "sigmoid", "raw"),
    ],
)
def test_fast_equals_reference_on_generated_scenes(recipe, robot, go_output, go_features):
    torch.manual_seed(1)
    cfg = ModelConfig(go_hidden=256 if robot.startswith("pr2") else 512, go_output=go_output, go_features=go_features)
    model = build_model(cfg).eval()
    with torch.no_grad():  # larger weights than at init, so the outputs are not all near 0.5
        for p in model.parameters():
            p.mul_(1.5)
    scenes = _real_scenes(recipe, 12)
    g = _compare(model, scenes, robot)
    assert g.n_scenes == 12 and (g.kind != 0).sum() > 0
    for s in scenes[:3]:  # one at a time as well
        _compare(model, [s], robot)


def test_fast_equals_reference_on_fixture_scenes_and_predictor_api():
    torch.manual_seed(2)
    model = build_model(ModelConfig()).eval()
    rng = np.random.default_rng(5)
    scenes = [
        make_scene(rng, i, n_fixed=int(rng.integers(2, 16)), n_movable=int(rng.integers(1, 6))) for i in range(30)
    ]
    _compare(model, scenes, "panda")
    g, f, ik, go = Predictor(model, "panda").run(scenes)
    assert f.shape == (len(g.movable_index), 6) and ik.shape == (len(g.movable_index), 5)
    assert go.shape == (len(g.src), 5) and np.all(go[g.kind == 0] == 0)
    assert 0 <= f.min() and f.max() <= 1
    mlp = build_model(ModelConfig(model="mlp")).eval()
    g2, f2, ik2, go2 = Predictor(mlp, "panda").run(scenes)
    assert f2.shape == f.shape and ik2 is None and go2 is None
