"""Checkpoint integrity: content hash checked at load, non-finite weights and outputs refused, strict JSON."""

import json

import numpy as np
import pytest
import torch
from click.testing import CliRunner

from grnfactory.cli import main
from grnfactory.errors import ModelError
from grnfactory.learn.checkpoint import CHECKPOINT_VERSION, content_hash, load_checkpoint, save_checkpoint
from grnfactory.learn.metrics import json_safe
from grnfactory.learn.models import ModelConfig, build_model
from grnfactory.learn.predict import predict_scene
from tests.learn_fixtures import make_scene


def _save(path, model_name="grn", mutate=None):
    torch.manual_seed(0)
    cfg = ModelConfig(model=model_name, ik_hidden=16, go_hidden=16, agf_hidden=8, heads=2, baseline_hidden=16)
    model = build_model(cfg)
    if mutate is not None:
        mutate(model)
    return save_checkpoint(
        path, model, cfg, stage="joint", stages_done=["joint"], dataset={"fingerprint": "x", "robot": "panda"}
    )


def _scene_file(tmp_path):
    p = tmp_path / "scene.json"
    p.write_text(make_scene(np.random.default_rng(3), 7, 6, 4, "test").to_json())
    return p


def test_saved_checkpoints_carry_a_hash_that_load_checks(tmp_path):
    good = _save(tmp_path / "g.pt")
    blob = torch.load(good, weights_only=True)
    assert blob["version"] == CHECKPOINT_VERSION == 2
    assert blob["content_sha256"] == content_hash(blob)
    assert load_checkpoint(good)[1]["verified"] is True
    # an edited field (re-saved without re-hashing) is refused
    edited = tmp_path / "edited.pt"
    torch.save({**blob, "dataset": {"fingerprint": "y", "robot": "panda"}}, edited)
    with pytest.raises(ModelError, match=r"edited.pt: checkpoint content hash mismatch"):
        load_checkpoint(edited)
    nohash = {k: v for k, v in blob.items() if k != "content_sha256"}
    torch.save(nohash, tmp_path / "nohash.pt")
    with pytest.raises(ModelError, match="lacks its content hash"):
        load_checkpoint(tmp_path / "nohash.pt")
    legacy = tmp_path / "v1.pt"  # version-1 files predate the hash: read, but flagged unverified
    torch.save({**nohash, "version": 1}, legacy)
    assert load_checkpoint(legacy)[1]["verified"] is False


def test_a_flipped_byte_inside_the_weights_is_a_one_line_error(tmp_path):
    good = _save(tmp_path / "g.pt")
    raw = bytearray(good.read_bytes())
    # the first weight's bytes: find them in the file (torch stores raw little-endian tensor data)
    w = torch.load(good, weights_only=True)["state_dict"]["ik.mlp.0.weight"]
    needle = w.contiguous().numpy().tobytes()[:64]
    at = bytes(raw).find(needle)
    assert at > 0
    raw[at + 5] ^= 0x10
    bad = tmp_path / "flipped.pt"
    bad.write_bytes(bytes(raw))
    with pytest.raises(ModelError, match=r"flipped.pt: (checkpoint content hash mismatch|not a readable checkpoint)"):
        load_checkpoint(bad)
    scene = _scene_file(tmp_path)
    r = CliRunner().invoke(main, ["predict", str(bad), str(scene), "--out", str(tmp_path / "p.json")])
    assert r.exit_code == 1
    assert r.output.count("\n") == 1 and r.output.startswith(f"Error: {bad}: ")
    assert not (tmp_path / "p.json").exists()


def test_nan_weights_are_refused_at_load_and_nan_outputs_never_reach_json(tmp_path):
    def poison(model):
        with torch.no_grad():
            model.agf.head[0].weight[0, 0] = float("nan")

    nan_ckpt = _save(tmp_path / "nan.pt", mutate=poison)
    scene = _scene_file(tmp_path)
    r = CliRunner().invoke(main, ["predict", str(nan_ckpt), str(scene), "--out", str(tmp_path / "p.json")])
    assert r.exit_code == 1
    assert r.output.strip() == f"Error: {nan_ckpt}: checkpoint weight agf.head.0.weight contains NaN or inf"
    assert not (tmp_path / "p.json").exists()
    # finite weights that overflow to inf/NaN outputs: predict_scene refuses instead of returning NaN
    model, _ = load_checkpoint(_save(tmp_path / "ok.pt"))
    with torch.no_grad():
        model.agf.head[0].weight.fill_(3e38)
    from grnfactory.learn.predict import load_scene_file

    with pytest.raises(ModelError, match=r"scene_7: the model.s F output is not finite"):
        predict_scene(model, load_scene_file(scene), robot="panda")


def test_json_safe_rule_turns_non_finite_metrics_into_null():
    obj = {"go_mae": {"Top": float("nan"), "Front": 0.1}, "x": [float("inf"), 1.0], "n": 3}
    out = json_safe(obj)
    assert out == {"go_mae": {"Top": None, "Front": 0.1}, "x": [None, 1.0], "n": 3}
    json.dumps(out, allow_nan=False)
