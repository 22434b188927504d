"""Training: overfitting 50 scenes, determinism, checkpoints (round trip, fingerprint, malformed)."""

import numpy as np
import pytest
import torch

from grnfactory.dataset import layout
from grnfactory.errors import DatasetError, ModelError
from grnfactory.learn.checkpoint import content_hash, load_checkpoint, save_checkpoint
from grnfactory.learn.evaluate import evaluate, predict_store
from grnfactory.learn.models import ModelConfig, build_model
from grnfactory.learn.store import load_store
from grnfactory.learn.train import StageSpec, TrainConfig, Trainer
from tests.learn_fixtures import write_dataset


@pytest.fixture(autouse=True)
def one_thread():
    old = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(old)


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    return write_dataset(tmp_path_factory.mktemp("learn") / "ds", {"train": 50, "val": 8}, seed=3, n_fixed=6)


@pytest.mark.slow
def test_overfits_50_scenes(data, tmp_path):
    train = load_store(data, "panda", "train", progress=False)
    assert train.n_scenes == 50
    cfg = TrainConfig(model=ModelConfig(), stages=("joint",), augment=False, specs={"joint": StageSpec(60, 10, 2e-3)})
    tr = Trainer(cfg, train, None, tmp_path, progress=False, log=lambda m: None)
    tr.run()
    m = evaluate(tr.model, train)
    assert m["feasibility_f1"] >= 0.95, m
    assert m["action_f1"] >= 0.95 and m["grasp_f1_mean"] >= 0.95
    assert m["ik_f1_mean"] >= 0.9


def _tiny_run(data, out, seed):
    train = load_store(data, "panda", "train", progress=False, limit=6)
    val = load_store(data, "panda", "val", progress=False)
    spec = StageSpec(1, 3, 1e-3)
    cfg = TrainConfig(
        model=ModelConfig(ik_hidden=32, go_hidden=32, agf_hidden=16, heads=2),
        seed=seed,
        specs={s: spec for s in ("ik", "go", "agf", "joint")},
    )
    tr = Trainer(cfg, train, val, out, progress=False, log=lambda m: None)
    return tr.run(), tr, val


def test_training_is_deterministic_and_checkpoints_round_trip(data, tmp_path):
    p1, t1, val = _tiny_run(data, tmp_path / "a", seed=1)
    p2, t2, _ = _tiny_run(data, tmp_path / "b", seed=1)
    _, t3, _ = _tiny_run(data, tmp_path / "c", seed=2)
    s1, s2, s3 = (t.model.state_dict() for t in (t1, t2, t3))
    assert all(torch.equal(s1[k], s2[k]) for k in s1)
    assert not all(torch.equal(s1[k], s3[k]) for k in s1)
    for stage in ("ik", "go", "agf", "joint"):
        assert (tmp_path / "a" / f"grn-{stage}.pt").is_file()
    model, meta = load_checkpoint(p1)
    assert meta["stages_done"] == ["ik", "go", "agf", "joint"]
    assert meta["dataset"]["fingerprint"] == load_store(data, "panda", "train", progress=False, limit=6).fingerprint()
    assert meta["dataset"]["val_fingerprint"] == val.fingerprint()
    assert meta["model_config"] == ModelConfig(ik_hidden=32, go_hidden=32, agf_hidden=16, heads=2)
    a, b = predict_store(model, val), predict_store(t1.model, val)
    assert np.array_equal(a["f_prob"], b["f_prob"]) and np.array_equal(a["go_pred"], b["go_pred"])
    assert (tmp_path / "a" / "grn-train_curves.png").stat().st_size > 1000


def test_fingerprint_changes_with_the_labels(data):
    s = load_store(data, "panda", "train", progress=False, limit=5)
    fp = s.fingerprint()
    s.f[np.flatnonzero(s.f_mask[:, 0])[0], 0] += 1
    assert s.fingerprint() != fp


def test_malformed_checkpoints_are_rejected(tmp_path):
    text = tmp_path / "notes.pt"
    text.write_text("hello")
    with pytest.raises(ModelError, match=r"notes.pt: not a readable checkpoint file \("):
        load_checkpoint(text)
    other = tmp_path / "other.pt"
    torch.save({"weights": torch.zeros(2)}, other)
    with pytest.raises(ModelError, match=r"other.pt: not a grnfactory checkpoint$"):
        load_checkpoint(other)
    good = save_checkpoint(
        tmp_path / "good.pt",
        build_model(ModelConfig(model="mlp")),
        ModelConfig(model="mlp"),
        stage="f",
        stages_done=["f"],
        dataset={"fingerprint": "x", "robot": "panda"},
    )
    blob = torch.load(good, weights_only=True)
    trunc = tmp_path / "trunc.pt"
    trunc.write_bytes(good.read_bytes()[:500])
    with pytest.raises(ModelError, match="trunc.pt: not a readable checkpoint"):
        load_checkpoint(trunc)
    for name, change, msg in (
        ("newer", {"version": 99}, "checkpoint version 99 is not supported"),
        (
            "cfg",
            {"model_config": {**blob["model_config"], "layers": 3}},
            r"bad model config: unknown model config keys \['layers'\]",
        ),
        ("arch", {"model_config": {**blob["model_config"], "model": "fgcn"}}, "weights do not match the architecture"),
        ("shape", {"model_config": {**blob["model_config"], "baseline_hidden": 64}}, "has shape"),
        ("nodata", {"dataset": None, "stage": None}, None),
    ):
        p = tmp_path / f"{name}.pt"
        bad = {**blob, **change}
        if msg is None:
            del bad["dataset"]
            msg = "checkpoint lacks dataset"
        bad["content_sha256"] = content_hash(bad)  # re-hashed, so the deeper checks are reached
        torch.save(bad, p)
        with pytest.raises(ModelError, match=msg):
            load_checkpoint(p)


def test_malformed_datasets_are_rejected(tmp_path):
    root = write_dataset(tmp_path / "ds", {"train": 2}, seed=0)
    with pytest.raises(DatasetError, match=r"labels/pr2_right: no labels manifest \(run `grnfactory annotate` first\)"):
        load_store(root, "pr2_right", "train", progress=False)
    with pytest.raises(
        DatasetError, match="no scene shards for split 'val'|no label shards for robot 'panda' and split 'val'"
    ):
        load_store(root, "panda", "val", progress=False)
    shard = layout.label_shard_path(root, "panda", "train", 0)
    shard.write_bytes(shard.read_bytes()[:100])
    with pytest.raises(DatasetError, match="labels-train-00000.parquet: label shard does not match its manifest"):
        load_store(root, "panda", "train", progress=False)
    with pytest.raises(DatasetError, match="not a dataset directory"):
        load_store(tmp_path / "nothing", "panda", "train", progress=False)
