"""Models: output shapes, published parameter counts, node-order equivariance, target-aware attention."""

import numpy as np
import pytest
import torch

from grnfactory.learn.graph import build_graph
from grnfactory.learn.layers import EdgeGATv2Conv
from grnfactory.learn.models import MODEL_NAMES, ModelConfig, build_model, count_parameters
from grnfactory.learn.store import GraphStore
from grnfactory.scene import Scene
from tests.learn_fixtures import label_scene, make_scene


@pytest.fixture(autouse=True)
def one_thread():
    old = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(old)


def _batch(seed=0, n=3):
    rng = np.random.default_rng(seed)
    graphs = [
        build_graph(s, {a.object_id: a for a in label_scene(s)}) for s in (make_scene(rng, i, 8, 4) for i in range(n))
    ]
    store = GraphStore.from_graphs(graphs, "panda")
    return store, store.batch(np.arange(n))


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_output_shapes(name):
    torch.manual_seed(0)
    store, b = _batch()
    out = build_model(ModelConfig(model=name))(b)
    t = int(b.movable.sum())
    assert out.f.shape == (t, 6) and out.f.dtype == torch.float32
    if name == "grn":
        assert out.ik.shape == (t, 5)
        assert out.go.shape == (b.edge_index.shape[1], 5)
        assert (out.go >= 0).all() and (out.go <= 1).all()
        assert (out.go[b.edge_kind == 0] == 0).all()
    else:
        assert out.ik is None and out.go is None


def test_parameter_counts_match_the_published_architecture():
    grn = build_model(ModelConfig())
    assert count_parameters(grn.ik) == 531_973  # formats.md §4
    assert count_parameters(grn.go) == 535_557
    assert count_parameters(build_model(ModelConfig(attention="concat")).agf) == 1_191_942
    assert count_parameters(grn.agf.conv) == 923_904 - 2 * 256 * 4  # sum form: a is [H, C], not [H, 3C]
    assert count_parameters(build_model(ModelConfig(model="mlp"))) == 269_830
    assert count_parameters(build_model(ModelConfig(model="fgcn"))) == 532_486
    assert count_parameters(build_model(ModelConfig(model="fgat"))) == 4_211_718
    assert count_parameters(build_model(ModelConfig(go_hidden=256)).go) == 136_709  # PR2 GO


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_equivariant_to_node_order(name):
    rng = np.random.default_rng(4)
    scene = make_scene(rng, 0, 10, 4)
    perm = rng.permutation(len(scene.objects))
    shuffled = Scene(
        scene.scene_id,
        scene.recipe,
        scene.robot,
        scene.split,
        scene.index,
        scene.seed,
        tuple(scene.objects[i] for i in perm),
    )
    torch.manual_seed(0)
    model = build_model(ModelConfig(model=name)).double().eval()
    outs = []
    for s in (scene, shuffled):
        g = build_graph(s)
        b = GraphStore.from_graphs([g], "panda").batch([0])
        b.x = b.x.double()
        with torch.no_grad():
            out = model(b)
        ids = [g.object_ids[i] for i in b.movable_index.tolist()]
        f = {oid: out.f[r] for r, oid in enumerate(ids)}
        go = {}
        if out.go is not None:
            go = {(g.object_ids[s_], g.object_ids[t_]): out.go[e] for e, (s_, t_) in enumerate(b.edge_index.T.tolist())}
        outs.append((f, go))
    (f0, go0), (f1, go1) = outs
    assert f0.keys() == f1.keys() and go0.keys() == go1.keys()
    for k in f0:
        assert torch.allclose(f0[k], f1[k], atol=1e-10)
    for k in go0:
        assert torch.allclose(go0[k], go1[k], atol=1e-10)


def test_attention_depends_on_the_target_only_in_the_sum_form():
    """Bipartite call: changing only the target embeddings changes the output through the
    attention alone. In the published concatenated form the target term cancels in the softmax."""
    torch.manual_seed(0)
    src, dst = torch.randn(6, 8), torch.randn(2, 8)
    edge_index = torch.tensor([[0, 1, 2, 3, 4, 5], [0, 0, 0, 1, 1, 1]])
    e = torch.randn(6, 8)
    dst2 = dst + torch.randn(2, 8)
    for attention, same in (("concat", True), ("sum", False)):
        conv = EdgeGATv2Conv(8, 4, heads=2, edge_dim=8, attention=attention)
        a, b = conv((src, dst), edge_index, e), conv((src, dst2), edge_index, e)
        assert a.shape == (2, 8)
        assert torch.allclose(a, b, atol=1e-6) == same, attention
