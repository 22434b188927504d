"""Shipped models: listed, loadable by name everywhere a checkpoint is taken, and scoring the committed
samples exactly as the docs' `eval --json` files say: the Panda model on the 50-scene panda-3d-4
sample (docs/results-sample-50.json), the PR2 arms' models on the 20-scene pr2-3d-4 sample
(docs/results-sample-pr2-right.json / -left.json; tests/data/make_pr2_sample.sh makes all three)."""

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
PR2_SAMPLE = REPO / "tests" / "data" / "pr2-3d-4-test"
#: (sample dataset, expected eval --json file): every shipped model is scored on one of them
SAMPLES = [
    (SAMPLE, EXPECTED),
    (PR2_SAMPLE, REPO / "docs" / "results-sample-pr2-right.json"),
    (PR2_SAMPLE, REPO / "docs" / "results-sample-pr2-left.json"),
]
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
    assert {"panda-3d-4", "pr2-3d-4-right", "pr2-3d-4-left"} <= set(models)
    assert models["pr2-3d-4-right"]["robot"] == "pr2_right" and models["pr2-3d-4-left"]["robot"] == "pr2_left"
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


def test_every_shipped_model_has_a_documented_sample():
    documented = {m["checkpoint"] for _, e in SAMPLES for m in json.loads(e.read_text())["results"].values()}
    assert documented == set(shipped_models())


@pytest.mark.parametrize("sample,expected_file", SAMPLES, ids=lambda v: Path(v).name)
def test_eval_by_name_reproduces_the_documented_sample_figures(tmp_path, sample, expected_file):
    expected = json.loads(expected_file.read_text())
    names = [m["checkpoint"] for m in expected["results"].values()]
    assert all(n in shipped_models() for n in names)
    js = tmp_path / "r.json"
    r = CliRunner().invoke(main, ["eval", *names, str(sample), "--split", "test", "--json", str(js), "--quiet"])
    assert r.exit_code == 0, r.output
    got = json.loads(js.read_text())
    assert got["fingerprint"] == expected["fingerprint"] and got["robot"] == expected["robot"]
    assert set(got["results"]) == set(expected["results"])
    for row, m in expected["results"].items():
        for k in KEYS:
            if k in m:
                assert got["results"][row][k] == pytest.approx(m[k], abs=1e-6), (row, k)


@pytest.mark.parametrize(
    "name,sample", [("panda-3d-4", SAMPLE), ("pr2-3d-4-right", PR2_SAMPLE), ("pr2-3d-4-left", PR2_SAMPLE)]
)
def test_predict_by_name(tmp_path, name, sample):
    from grnfactory.dataset.scenes_io import iter_scenes

    scene = next(iter(iter_scenes(sample, "test")))
    p = tmp_path / "s.json"
    p.write_text(scene.to_json())
    out = tmp_path / "pred.json"
    r = CliRunner().invoke(main, ["predict", name, str(p), "--out", str(out)])
    assert r.exit_code == 0, r.output
    pred = json.loads(out.read_text())
    assert pred["checkpoint"] == name and len(pred["objects"]) == len(scene.movable)


def test_plan_matches_the_shipped_pr2_models_to_their_arms():
    """`plan pr2-3d-4-right pr2-3d-4-left --problem clutter` takes the names (resolved as every
    checkpoint argument is) and gives each arm of the Clutter problem its own model."""
    from grnfactory.tamp.problems import make_problem
    from grnfactory.tamp.runner import checkpoints_by_robot

    problem = make_problem("clutter", 0)
    assert sorted(problem.robots) == ["pr2_left", "pr2_right"]
    paths = [resolve_checkpoint(n) for n in ("pr2-3d-4-left", "pr2-3d-4-right")]
    assert checkpoints_by_robot(paths, problem) == {
        "pr2_right": HERE / "pr2-3d-4-right.pt",
        "pr2_left": HERE / "pr2-3d-4-left.pt",
    }
