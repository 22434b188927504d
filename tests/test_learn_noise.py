"""eval --noise: seeded Gaussian noise on dimensions, positions (m) and yaw (deg) at test time."""

import math

import numpy as np
import pytest
from click.testing import CliRunner

from grnfactory.cli import main
from grnfactory.errors import ModelError
from grnfactory.learn.graph import Noise, build_graph
from grnfactory.learn.store import load_store
from tests.learn_fixtures import make_scene, write_dataset


def test_noise_statistics_seeding_and_base_untouched():
    scene = make_scene(np.random.default_rng(0), 1, 15, 4)
    clean = build_graph(scene)
    noise = Noise(0.01, 2.0, seed=3)
    a = build_graph(scene, None, None, noise)
    assert np.array_equal(a.x, build_graph(scene, None, None, Noise(0.01, 2.0, seed=3)).x)  # seeded
    assert not np.array_equal(a.x, build_graph(scene, None, None, Noise(0.01, 2.0, seed=4)).x)
    assert np.array_equal(a.x[0], clean.x[0])  # base untouched
    big = np.concatenate([noise.apply(f"scene_{i}", clean.x, clean.is_base) - clean.x for i in range(400)])
    k = np.tile(~clean.is_base, 400)
    assert np.std(big[k, :6]) == pytest.approx(0.01, rel=0.05)
    dyaw = (big[k, 6] + math.pi) % (2 * math.pi) - math.pi
    assert np.degrees(np.std(dyaw)) == pytest.approx(2.0, rel=0.05)
    assert np.array_equal(build_graph(scene, None, None, Noise(0.0, 0.0)).x, clean.x)


def test_noise_parse_errors():
    assert Noise.parse("0.02,2", 5) == Noise(0.02, 2.0, 5)
    for bad in ("0.01", "a,b", "0.01,1,2", "nan,1", "-1,1", "0.01,inf"):
        with pytest.raises(ModelError):
            Noise.parse(bad)


def test_eval_with_noise_changes_features_not_labels(tmp_path):
    root = write_dataset(tmp_path / "ds", {"test": 5}, seed=4, n_fixed=6)
    clean = load_store(root, "panda", "test", progress=False)
    noisy = load_store(root, "panda", "test", progress=False, noise=Noise(0.02, 2.0))
    assert np.array_equal(clean.f, noisy.f) and np.array_equal(clean.ik, noisy.ik)
    assert not np.allclose(clean.x, noisy.x)
    assert noisy.info["noise"] == {"dim_std_m": 0.02, "angle_std_deg": 2.0, "seed": 0}
    from grnfactory.learn.checkpoint import save_checkpoint
    from grnfactory.learn.models import ModelConfig, build_model

    ck = save_checkpoint(
        tmp_path / "m.pt",
        build_model(ModelConfig(model="mlp", baseline_hidden=8)),
        ModelConfig(model="mlp", baseline_hidden=8),
        stage="f",
        stages_done=["f"],
        dataset={"fingerprint": "x", "robot": "panda"},
    )
    r = CliRunner().invoke(main, ["eval", str(ck), str(root), "--noise", "0.02,2", "--quiet"])
    assert r.exit_code == 0, r.output
    assert "noise: std 0.02 m on dimensions and positions, 2.0 deg on yaw, seed 0" in r.output
    r = CliRunner().invoke(main, ["eval", str(ck), str(root), "--noise", "x", "--quiet"])
    assert r.exit_code == 1 and r.output.startswith("Error: --noise wants DIM_STD,ANGLE_STD")
