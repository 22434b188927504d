"""Shipped models: listed, loadable by name everywhere a checkpoint is taken, and scoring the committed
50-scene sample exactly as docs/results-sample-50.json (written by the docs' `eval --json` command)."""

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from grnfactory.cli import main
from grnfactory.errors import ModelError
from grnfactory.learn.checkpoint import load_checkpoint, resolve_checkpoint
from grnfactory.learn.pretrained import HERE, shipped_models

REPO = Path(__file__).resolve().parents[1]
SAMPLE = REPO / "tests" / "data" / "panda-3d-4-sample"
EXPECTED = REPO / "docs" / "results-sample-50.json"
KEYS = (
    "objects",
    "action_f1",
    "grasp_f1_mean",
    "grasp_f1_std",
    "feasibility_f1",
    "ik_f1_mean",
    "go_mae_mean",
    "go_mae_published_mean",
)


def test_models_are_listed_and_load_by_name():
    models = shipped_models()
    assert "panda-3d-4" in models
    r = CliRunner().invoke(main, ["models", "--quiet"])
    assert r.exit_code == 0 and r.output.split() == sorted(models)
    r = CliRunner().invoke(main, ["models", "--json"])
    assert set(json.loads(r.output)) == set(models)
    for name, entry in models.items():
        path = resolve_checkpoint(name)
        assert path == HERE / entry["file"]
        model, meta = load_checkpoint(name)
        assert meta["verified"] and meta["dataset"]["robot"] == entry["robot"]
        assert meta["dataset"]["fingerprint"] == entry["train_fingerprint"]
        assert all(p.dtype.is_floating_point is False or str(p.dtype) == "torch.float32" for p in model.parameters())
    with pytest.raises(ModelError, match=r"no-such-model: no such checkpoint file or shipped model \(shipped: "):
        resolve_checkpoint("no-such-model")


def test_eval_by_name_reproduces_the_documented_sample_figures(tmp_path):
    expected = json.loads(EXPECTED.read_text())
    names = [m["checkpoint"] for m in expected["results"].values()]
    assert all(n in shipped_models() for n in names)
    js = tmp_path / "r.json"
    r = CliRunner().invoke(main, ["eval", *names, str(SAMPLE), "--split", "test", "--json", str(js), "--quiet"])
    assert r.exit_code == 0, r.output
    got = json.loads(js.read_text())
    assert got["fingerprint"] == expected["fingerprint"]
    assert set(got["results"]) == set(expected["results"])
    for row, m in expected["results"].items():
        for k in KEYS:
            if k in m:
                assert got["results"][row][k] == pytest.approx(m[k], abs=1e-6), (row, k)


def test_predict_by_name(tmp_path):
    from grnfactory.dataset.scenes_io import iter_scenes

    scene = next(iter(iter_scenes(SAMPLE, "test")))
    p = tmp_path / "s.json"
    p.write_text(scene.to_json())
    out = tmp_path / "pred.json"
    r = CliRunner().invoke(main, ["predict", "panda-3d-4", str(p), "--out", str(out)])
    assert r.exit_code == 0, r.output
    pred = json.loads(out.read_text())
    assert pred["checkpoint"] == "panda-3d-4" and len(pred["objects"]) == len(scene.movable)
