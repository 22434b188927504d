"""GRN ablations (paper Table 3): w/o IK, w/o GO, GAT instead of EGAT, trained from scratch; and
``train --val-dataset`` (the validation split read from another dataset directory).

One model class with an ablation config: the switched-off module is absent (no weights, no stage,
no loss term, no output) and the AGF input no longer depends on what it would have fed."""

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from click.testing import CliRunner
from torch_geometric.nn import GATv2Conv

from grnfactory.cli import main
from grnfactory.errors import ModelError
from grnfactory.learn.checkpoint import load_checkpoint, read_checkpoint
from grnfactory.learn.fast import Predictor, fast_supported
from grnfactory.learn.graph import build_graph
from grnfactory.learn.models import ModelConfig, build_model
from grnfactory.learn.store import GraphStore, load_store
from grnfactory.learn.train import GRN_STAGES, TrainConfig, model_stages
from tests.learn_fixtures import label_scene, make_scene, write_dataset

SMALL = ["--epochs", "1", "--batch-size", "4", "--threads", "1", "--quiet"]


@pytest.fixture(autouse=True)
def one_thread():
    old = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(old)


def _batch(seed=0, n=3):
    rng = np.random.default_rng(seed)
    scenes = [make_scene(rng, i, 8, 4) for i in range(n)]
    graphs = [build_graph(s, {a.object_id: a for a in label_scene(s)}) for s in scenes]
    store = GraphStore.from_graphs(graphs, "panda")
    return scenes, store.batch(np.arange(n))


def _cfg(**kw):
    return ModelConfig(ik_hidden=32, go_hidden=32, agf_hidden=16, heads=2, **kw)


def test_config_checks_and_stages():
    assert model_stages(_cfg()) == GRN_STAGES
    assert model_stages(_cfg(use_ik=False)) == ("go", "agf", "joint")
    assert model_stages(_cfg(use_go=False)) == ("ik", "agf", "joint")
    assert model_stages(_cfg(use_ik=False, use_go=False)) == ("agf", "joint")
    assert not _cfg().ablated and _cfg(conv="gat").ablated
    with pytest.raises(ModelError, match="unknown AGF convolution 'gcn'"):
        _cfg(conv="gcn")
    with pytest.raises(ModelError, match="GRN options, not 'mlp'"):
        ModelConfig(model="mlp", use_ik=False)
    with pytest.raises(ModelError, match=r"stages \['ik', 'agf'\] invalid"):
        TrainConfig(model=_cfg(use_ik=False), stages=("ik", "agf"))
    with pytest.raises(ModelError, match="from_scratch"):
        TrainConfig(model=_cfg(), stages=("agf", "joint"), from_scratch=True)
    # configs of checkpoints written before the ablation fields mean the full GRN
    assert ModelConfig.from_dict({"model": "grn", "go_features": "relative"}) == ModelConfig(go_features="relative")


@pytest.mark.parametrize("use_ik,use_go", [(False, True), (True, False), (False, False)])
def test_switched_off_modules_are_absent_and_their_inputs_ignored(use_ik, use_go):
    _, b = _batch()
    torch.manual_seed(0)
    full = build_model(_cfg())
    torch.manual_seed(0)
    abl = build_model(_cfg(use_ik=use_ik, use_go=use_go))
    assert (abl.ik is None) != use_ik and (abl.go is None) != use_go
    assert not any(k.startswith("ik.") for k in abl.state_dict()) or use_ik
    assert not any(k.startswith("go.") for k in abl.state_dict()) or use_go
    out = abl(b)
    t = int(b.movable.sum())
    assert out.f.shape == (t, 6)
    assert (out.ik is None) != use_ik and (out.go is None) != use_go
    # ground-truth features: the full GRN sees a change of the IK / GO labels, the ablation does not
    args = (b.x, b.edge_index, b.edge_kind, b.movable_index, "gt")
    ik_gt, go_gt = b.ik[b.movable_index], b.go
    ik_alt, go_alt = 1.0 - ik_gt, torch.rand_like(go_gt)
    for model, sensitive_ik, sensitive_go in ((full, True, True), (abl, use_ik, use_go)):
        base = model.forward_tensors(*args, ik_gt, go_gt).f
        assert torch.equal(base, model.forward_tensors(*args, ik_alt, go_gt).f) != sensitive_ik
        assert torch.equal(base, model.forward_tensors(*args, ik_gt, go_alt).f) != sensitive_go


def test_gat_convolution_and_the_reference_inference_path():
    scenes, b = _batch()
    torch.manual_seed(0)
    model = build_model(_cfg(conv="gat"))
    assert isinstance(model.agf.conv, GATv2Conv)
    out = model(b)
    assert out.f.shape == (int(b.movable.sum()), 6) and out.ik is not None and out.go is not None
    assert not fast_supported(model) and fast_supported(build_model(_cfg()))
    _, f, ik, go = Predictor(model, "panda").run(scenes)  # the PyG path, not FastGRN
    model.eval()
    np.testing.assert_allclose(f, torch.sigmoid(model(b).f).detach().numpy(), atol=1e-6)
    assert ik is not None and go is not None


def test_train_cli_ablations_and_from_scratch(tmp_path):
    root = write_dataset(tmp_path / "ds", {"train": 8, "val": 3, "test": 4}, seed=5, n_fixed=5)
    runner = CliRunner()
    runs = {
        "noik": (["--no-ik"], ["go", "agf", "joint"]),
        "nogo": (["--no-go"], ["ik", "agf", "joint"]),
        "none": (["--no-ik", "--no-go"], ["agf", "joint"]),
        "gat": (["--conv", "gat"], ["ik", "go", "agf", "joint"]),
        "scratch": (["--from-scratch"], ["joint"]),
    }
    for name, (flags, stages) in runs.items():
        out = tmp_path / name
        r = runner.invoke(main, ["train", str(root), "--robot", "panda", "--out", str(out), *flags, *SMALL])
        assert r.exit_code == 0, (name, r.output)
        blob = read_checkpoint(out / "grn.pt")
        assert blob["stages_done"] == stages, name
        assert sorted(p.stem for p in out.glob("grn-*.pt")) == sorted(f"grn-{s}" for s in stages), name
        mc = blob["model_config"]
        assert (mc["use_ik"], mc["use_go"], mc["conv"]) == (
            "--no-ik" not in flags,
            "--no-go" not in flags,
            "gat" if "gat" in flags else "egat",
        )
        assert blob["train_config"]["from_scratch"] == (name == "scratch")
        model, _ = load_checkpoint(out / "grn.pt")
        assert (model.ik is None) == ("--no-ik" in flags)
    # --epochs overrides the scratch spec; without it the scratch spec (40 epochs, lr 3e-4) is recorded
    assert read_checkpoint(tmp_path / "scratch" / "grn.pt")["train_config"]["specs"]["joint"]["epochs"] == 1
    js = tmp_path / "e.json"
    ckpts = [str(tmp_path / n / "grn.pt") for n in runs]
    r = runner.invoke(main, ["eval", *ckpts, str(root), "--split", "test", "--json", str(js), "--quiet"])
    assert r.exit_code == 0, r.output
    res = json.loads(js.read_text())["results"]
    rows = {Path(m["checkpoint"]).parent.name: m for m in res.values()}
    assert "ik_f1_mean" not in rows["noik"] and "go_mae_mean" in rows["noik"]
    assert "go_mae_mean" not in rows["nogo"] and "ik_f1_mean" in rows["nogo"]
    assert "ik_f1_mean" in rows["gat"] and all(0 <= m["action_f1"] <= 1 for m in res.values())


def test_train_cli_refuses_bad_ablation_combinations(tmp_path):
    root = write_dataset(tmp_path / "ds", {"train": 4, "val": 2}, seed=6, n_fixed=4)
    runner = CliRunner()
    cases = [
        (["--model", "mlp", "--from-scratch"], "Error: --from-scratch is a GRN option"),
        (["--from-scratch", "--stages", "agf,joint"], "Error: --from-scratch trains the joint stage"),
        (
            ["--model", "fgat", "--no-go"],
            "Error: the ablations (use_ik, use_go, conv) are GRN options, not 'fgat' ones",
        ),
        (["--no-ik", "--stages", "ik"], "Error: stages ['ik'] invalid for model 'grn'"),
    ]
    for flags, msg in cases:
        r = runner.invoke(main, ["train", str(root), "--robot", "panda", "--out", str(tmp_path / "o"), *flags, *SMALL])
        assert r.exit_code == 1 and r.output.startswith(msg), (flags, r.output)


def test_train_reads_the_validation_split_from_another_dataset(tmp_path):
    root = write_dataset(tmp_path / "ds", {"train": 4}, seed=7, n_fixed=4)
    other = write_dataset(tmp_path / "vds", {"val": 3}, seed=8, n_fixed=4)
    out = tmp_path / "o"
    args = ["train", str(root), "--robot", "panda", "--out", str(out), "--model", "mlp", *SMALL]
    r = CliRunner().invoke(main, [*args, "--val-dataset", str(other)])
    assert r.exit_code == 0, r.output
    ds = read_checkpoint(out / "mlp.pt")["dataset"]
    assert ds["val_fingerprint"] == load_store(other, "panda", "val", progress=False).fingerprint()
    assert ds["val_root"] == str(other)
    r = CliRunner().invoke(main, [*args])  # DATASET has no val split
    assert r.exit_code == 1 and "val" in r.output
    r = CliRunner().invoke(main, [*args, "--val-dataset", str(other), "--val-split", "none"])
    assert r.exit_code == 1 and r.output.startswith("Error: --val-dataset needs a validation split")
