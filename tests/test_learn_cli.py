"""CLI: train → eval → predict on a fixture dataset; error messages; --help without torch."""

import json
import subprocess
import sys

import pytest
import torch
from click.testing import CliRunner

from grnfactory.cli import main
from grnfactory.learn.checkpoint import read_checkpoint
from tests.learn_fixtures import make_scene, write_dataset

SMALL = ["--epochs", "1", "--batch-size", "4", "--threads", "1", "--quiet"]


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    root = write_dataset(tmp_path_factory.mktemp("cli") / "ds", {"train": 10, "val": 4, "test": 6}, seed=2, n_fixed=6)
    out = root.parent / "ck"
    threads = torch.get_num_threads()  # --threads 1 below sets the process-wide count; restored after
    runner = CliRunner()
    r = runner.invoke(main, ["train", str(root), "--robot", "panda", "--out", str(out), *SMALL])
    assert r.exit_code == 0, r.output
    assert r.output.strip() == f"wrote {out / 'grn.pt'}"
    for model in ("mlp", "fgcn", "fgat"):
        r = runner.invoke(main, ["train", str(root), "--robot", "panda", "--out", str(out), "--model", model, *SMALL])
        assert r.exit_code == 0, r.output
    yield root, out
    torch.set_num_threads(threads)


def test_train_writes_stage_checkpoints_and_logs(trained):
    root, out = trained
    for name in ("grn-ik", "grn-go", "grn-agf", "grn-joint", "grn", "mlp", "fgcn", "fgat"):
        assert (out / f"{name}.pt").is_file(), name
    blob = read_checkpoint(out / "grn.pt")
    assert blob["stages_done"] == ["ik", "go", "agf", "joint"]
    assert blob["model_config"]["go_features"] == "relative" and blob["model_config"]["go_output"] == "hardtanh_st"
    assert blob["train_config"]["specs"]["agf"] == {"epochs": 1, "batch_size": 4, "lr": 0.0003}
    assert blob["dataset"]["summary"]["scenes"] == 10
    log = json.loads((out / "fgat-train_log.json").read_text())
    assert [h["stage"] for h in log["history"]] == ["f"]
    grn_log = json.loads((out / "grn-train_log.json").read_text())  # not overwritten by the baselines
    assert [h["stage"] for h in grn_log["history"]][-1] == "joint"


def test_stage_selection_resumes_from_previous_stage(trained, tmp_path):
    root, out = trained
    r = CliRunner().invoke(
        main, ["train", str(root), "--robot", "panda", "--out", str(tmp_path), "--stages", "joint", *SMALL]
    )
    assert r.exit_code == 1
    assert (
        r.output.strip()
        == f"Error: stage 'joint' needs the 'agf' stage first: {tmp_path / 'grn-agf.pt'} not found (or pass --init)"
    )
    r = CliRunner().invoke(
        main,
        [
            "train",
            str(root),
            "--robot",
            "panda",
            "--out",
            str(tmp_path),
            "--stages",
            "joint",
            "--init",
            str(out / "grn-agf.pt"),
            *SMALL,
        ],
    )
    assert r.exit_code == 0, r.output
    assert read_checkpoint(tmp_path / "grn.pt")["stages_done"] == ["ik", "go", "agf", "joint"]
    r = CliRunner().invoke(
        main, ["train", str(root), "--robot", "panda", "--out", str(tmp_path), "--stages", "agf,ik", *SMALL]
    )
    assert r.exit_code == 1 and r.output.strip() == "Error: stages must be in the order ik, go, agf, joint"


def test_eval_prints_the_table_side_by_side(trained, tmp_path):
    root, out = trained
    md, js = tmp_path / "t.md", tmp_path / "t.json"
    r = CliRunner().invoke(
        main,
        [
            "eval",
            str(out / "grn.pt"),
            str(out / "mlp.pt"),
            str(out / "fgcn.pt"),
            str(out / "fgat.pt"),
            str(root),
            "--split",
            "test",
            "--quiet",
            "--markdown",
            str(md),
            "--json",
            str(js),
        ],
    )
    assert r.exit_code == 0, r.output
    lines = r.output.splitlines()
    assert lines[0].split()[:3] == ["Model", "Action", "(F1)"]
    assert [ln.split()[0] for ln in lines[2:6]] == ["GRN", "MLP", "F-GCN", "F-GAT"]
    assert lines[6].startswith(f"6 scenes of {root} split 'test', robot panda")
    assert md.read_text().startswith(
        "| Model | Action (F1) ↑ | Grasp (F1) ↑ | IK (F1) ↑ | GO (MAE) ↓ | GO (MAE, pub.) ↓ | objects |"
    )
    data = json.loads(js.read_text())
    assert set(data["results"]) == {"GRN", "MLP", "F-GCN", "F-GAT"}
    assert data["results"]["GRN"]["objects"] == 24 and "ik_f1_mean" in data["results"]["GRN"]
    assert "ik_f1_mean" not in data["results"]["MLP"]


def test_eval_rows_stay_apart_for_checkpoints_of_one_model(trained, tmp_path):
    from grnfactory.learn.runner import row_labels

    assert row_labels([tmp_path / "a/grn.pt", tmp_path / "b/grn.pt", tmp_path / "a/mlp.pt"], ["grn", "grn", "mlp"]) == [
        "GRN (a/grn)",
        "GRN (b/grn)",
        "MLP",
    ]
    root, out = trained
    r = CliRunner().invoke(
        main, ["eval", str(out / "grn.pt"), str(out / "grn-agf.pt"), str(root), "--quiet", "--split", "train"]
    )
    assert r.exit_code == 0, r.output
    assert [ln.split("  ")[0] for ln in r.output.splitlines()[2:4]] == ["GRN (grn)", "GRN (grn-agf)"]
    assert r.output.splitlines()[-1] == "note: GRN (grn), GRN (grn-agf) were trained on exactly these scenes and labels"


def test_predict_both_scene_formats(trained, tmp_path):
    root, out = trained
    import numpy as np

    scene = make_scene(np.random.default_rng(9), 42, 12, 4, "test")
    ours, published = tmp_path / "ours.json", tmp_path / "scene_42.json"
    ours.write_text(scene.to_json())
    grn = scene.to_grn_json()
    for o in grn["objects"].values():
        del o["abs_pose"]  # the published reader composes it from the support chain
    published.write_text(json.dumps(grn))
    preds = []
    for src in (ours, published):
        p, png = tmp_path / f"{src.stem}.pred.json", tmp_path / f"{src.stem}.png"
        r = CliRunner().invoke(main, ["predict", str(out / "grn.pt"), str(src), "--out", str(p), "--png", str(png)])
        assert r.exit_code == 0, r.output
        assert r.output.startswith("scene_42: ") and png.stat().st_size > 5000
        preds.append(json.loads(p.read_text()))
    a, b = preds
    assert [o["id"] for o in a["objects"]] == ["object0", "object1", "object2", "object3"]
    for oa, ob in zip(a["objects"], b["objects"]):
        assert oa["p_action"] == pytest.approx(ob["p_action"], abs=1e-5)
        for _g, e in oa["grasps"].items():
            assert set(e) == {"p_feasible", "feasible", "p_ik", "obstructors", "cause"}
            assert e["cause"] in (None, "no_ik", "obstructed", "other")
            assert (e["cause"] is None) == e["feasible"]
            assert all(0.0 <= ob_["ratio"] <= 1.0 for ob_ in e["obstructors"])
    r = CliRunner().invoke(main, ["predict", str(out / "mlp.pt"), str(ours), "--out", str(tmp_path / "m.json")])
    assert r.exit_code == 0
    m = json.loads((tmp_path / "m.json").read_text())
    assert {e["cause"] for o in m["objects"] for e in o["grasps"].values()} <= {None, "unknown"}


def test_cli_errors(trained, tmp_path):
    root, out = trained
    junk = tmp_path / "junk.pt"
    junk.write_text("not a checkpoint")
    r = CliRunner().invoke(main, ["eval", str(junk), str(root)])
    assert r.exit_code == 1 and r.output.startswith(f"Error: {junk}: not a readable checkpoint file (")
    other = tmp_path / "dict.pt"
    torch.save({"a": 1}, other)
    r = CliRunner().invoke(main, ["predict", str(other), str(junk), "--out", str(tmp_path / "p.json")])
    assert r.exit_code == 1 and r.output.strip() == f"Error: {other}: not a grnfactory checkpoint"
    bad_scene = tmp_path / "bad.json"
    bad_scene.write_text('{"objects": 3}')
    r = CliRunner().invoke(main, ["predict", str(out / "grn.pt"), str(bad_scene), "--out", str(tmp_path / "p.json")])
    assert r.exit_code == 1 and r.output.strip() == f"Error: {bad_scene}: 'objects' must be a list or a dict"
    no_base = tmp_path / "scene_3.json"
    no_base.write_text(
        json.dumps(
            {
                "objects": {
                    "object0": {
                        "frame_id": "world",
                        "pose": [0.5, 0, 0.05, 0, 0, 0],
                        "dimensions": [0.05, 0.05, 0.1],
                        "fixed": False,
                    }
                }
            }
        )
    )
    r = CliRunner().invoke(main, ["predict", str(out / "grn.pt"), str(no_base), "--out", str(tmp_path / "p.json")])
    assert r.exit_code == 1
    assert r.output.strip() == f"Error: {no_base}: the first object must be 'base' (the published format requires it)"
    r = CliRunner().invoke(main, ["eval", str(out / "grn.pt"), str(root), "--split", "nosuch", "--quiet"])
    assert (
        r.exit_code == 1 and r.output.strip() == f"Error: {root}: no label shards for robot 'panda' and split 'nosuch'"
    )
    if not torch.cuda.is_available():
        r = CliRunner().invoke(
            main, ["train", str(root), "--robot", "panda", "--out", str(tmp_path), "--device", "cuda"]
        )
        assert r.exit_code == 1
        assert (
            r.output.strip()
            == "Error: --device cuda: no CUDA device is available (this torch build or machine has none)"
        )


def test_help_does_not_import_torch():
    code = (
        "import sys; from click.testing import CliRunner; from grnfactory.cli import main;"
        "r = CliRunner().invoke(main, ['train', '--help']); assert r.exit_code == 0, r.output;"
        "r = CliRunner().invoke(main, ['eval', '--help']); assert r.exit_code == 0;"
        "r = CliRunner().invoke(main, ['predict', '--help']); assert r.exit_code == 0;"
        "assert 'torch' not in sys.modules, 'torch imported'"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
