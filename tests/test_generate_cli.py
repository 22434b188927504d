"""generate / validate / show through the CLI: worker-count independence, resume, refusals, corruption."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from grnfactory.cli import main
from grnfactory.dataset.scenes_io import iter_scenes
from grnfactory.generate import generate_scene
from grnfactory.generate.validate import manifest_schema_problems
from grnfactory.recipes import load_recipe


def _default_sigint() -> None:
    """Child pre-exec: SIGINT back to its default, so the child's Python installs its KeyboardInterrupt
    handler even when this test runs in a job whose SIGINT is ignored (a background job of a
    non-interactive shell inherits SIG_IGN, and Python then leaves Ctrl-C ignored)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


ROOT = Path(__file__).resolve().parent.parent


def _gen(out: Path, *extra: str) -> None:
    res = CliRunner().invoke(main, ["generate", "--recipe", "demo", "--out", str(out), "--quiet", *extra])
    assert res.exit_code == 0, res.output


def _shards(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted((root / "scenes").rglob("*.parquet"))}


def test_same_output_for_workers_0_1_2_and_manifest(tmp_path):
    outs = []
    for w in (0, 1, 2):
        _gen(tmp_path / f"w{w}", "--workers", str(w), "--scenes", "6", "--shard-size", "2")
        outs.append(tmp_path / f"w{w}")
    assert _shards(outs[0]) == _shards(outs[1]) == _shards(outs[2])
    manifests = [json.loads((o / "_manifest.json").read_text()) for o in outs]
    assert manifests[0] == manifests[1] == manifests[2]
    m = manifests[0]
    assert manifest_schema_problems(m) == []
    assert m["counts"]["per_split"] == {"train": 6, "val": 6, "test": 6} and m["counts"]["shards"] == 9
    assert [e["file"] for e in m["splits"]["val"]["shards"]] == [
        f"scenes/val/scenes-val-0000{i}.parquet" for i in range(3)
    ]
    recipe = load_recipe("demo")
    assert list(iter_scenes(outs[2], "val")) == [generate_scene(recipe, "val", i) for i in range(6)]


def test_resume_after_simulated_interruption(tmp_path):
    ref, out = tmp_path / "ref", tmp_path / "out"
    _gen(ref, "--workers", "0", "--shard-size", "2")
    _gen(out, "--workers", "0", "--shard-size", "2")
    # simulate a crash: manifest not yet written, one shard truncated, one missing, a stale temporary
    (out / "_manifest.json").unlink()
    t = out / "scenes/train/scenes-train-00001.parquet"
    t.write_bytes(t.read_bytes()[:100])
    (out / "scenes/train/scenes-train-00003.parquet").unlink()
    stale = out / "scenes/val/scenes-val-00000.parquet.tmp-12345"
    stale.write_bytes(b"partial")
    keep_mtime = (out / "scenes/train/scenes-train-00000.parquet").stat().st_mtime_ns
    res = CliRunner().invoke(main, ["generate", "--recipe", "demo", "--out", str(out), "--quiet", "--shard-size", "2"])
    assert res.exit_code == 0, res.output
    assert not stale.exists()
    assert (out / "scenes/train/scenes-train-00000.parquet").stat().st_mtime_ns == keep_mtime  # kept, not redone
    assert _shards(out) == _shards(ref)
    assert json.loads((out / "_manifest.json").read_text()) == json.loads((ref / "_manifest.json").read_text())
    assert CliRunner().invoke(main, ["validate", "--quiet", str(out)]).exit_code == 0


@pytest.mark.slow
@pytest.mark.parametrize("sig,workers", [(signal.SIGKILL, "0"), (signal.SIGINT, "2")])
def test_resume_after_kill_or_interrupt(tmp_path, sig, workers):
    ref, out = tmp_path / "ref", tmp_path / "out"
    args = [
        "--recipe",
        "panda-3d-4",
        "--split",
        "test",
        "--scenes",
        "1500",
        "--shard-size",
        "25",
        "--quiet",
        "--workers",
        workers,
    ]
    cmd = [sys.executable, "-m", "grnfactory", "generate", "--out", str(out), *args]
    proc = subprocess.Popen(
        cmd, cwd=ROOT, preexec_fn=_default_sigint, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    shard_dir = out / "scenes" / "test"
    deadline = time.time() + 60
    while time.time() < deadline and len(list(shard_dir.glob("*.parquet"))) < 3:
        time.sleep(0.01)
    os.kill(proc.pid, sig)
    assert proc.wait(timeout=30) != 0
    n_before = len(list(shard_dir.glob("*.parquet")))
    assert not (out / "_manifest.json").exists(), "killed before the end"
    assert 3 <= n_before < 60
    assert subprocess.run(cmd, cwd=ROOT, capture_output=True).returncode == 0
    assert (
        subprocess.run(
            [sys.executable, "-m", "grnfactory", "generate", "--out", str(ref), *args], cwd=ROOT, capture_output=True
        ).returncode
        == 0
    )
    assert _shards(out) == _shards(ref)
    ids = [s.scene_id for s in iter_scenes(out)]
    assert ids == [f"scene_{i}" for i in range(1500)]


def test_rerun_with_other_seed_or_recipe_is_refused(tmp_path):
    out = tmp_path / "d"
    _gen(out, "--scenes", "2")
    before = _shards(out)
    res = CliRunner().invoke(main, ["generate", "--recipe", "demo", "--out", str(out), "--scenes", "2", "--seed", "9"])
    assert res.exit_code == 1
    assert res.output == (
        f"Error: {out}: already holds a dataset generated with a different seed, splits "
        "(see _generate.json); refusing to mix or overwrite it: use another --out directory\n"
    )
    res = CliRunner().invoke(main, ["generate", "--recipe", "panda-3d-4", "--out", str(out), "--scenes", "2"])
    assert res.exit_code == 1 and "different recipe" in res.output
    assert _shards(out) == before
    # rerunning the identical command is a no-op that keeps everything
    _gen(out, "--scenes", "2")
    assert _shards(out) == before


def test_validate_reports_corrupt_shard_by_name(tmp_path):
    out = tmp_path / "d"
    _gen(out, "--scenes", "4", "--shard-size", "2")
    assert CliRunner().invoke(main, ["validate", "--quiet", str(out)]).output.endswith(f"{out}: valid\n")
    p = out / "scenes/val/scenes-val-00001.parquet"
    p.write_bytes(p.read_bytes()[:-40])
    res = CliRunner().invoke(main, ["validate", "--quiet", str(out)])
    assert res.exit_code == 1
    lines = res.output.strip().splitlines()
    assert lines[0] == (
        "scenes/val/scenes-val-00001.parquet: scene shard does not match its manifest checksum "
        "(modified, replaced or corrupt)"
    )
    assert lines[-1] == f"Error: {out}: 1 problem(s)"
    (out / "_manifest.json").write_text("{}")
    res = CliRunner().invoke(main, ["validate", "--quiet", str(out)])
    assert res.exit_code == 1 and "not a 'grnfactory.manifest' file" in res.output


def test_show_writes_a_png(tmp_path):
    out = tmp_path / "d"
    _gen(out, "--split", "test")
    png = tmp_path / "s.png"
    res = CliRunner().invoke(main, ["show", str(out), "--scene", "scene_1", "--out", str(png)])
    assert res.exit_code == 0, res.output
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20000
    res = CliRunner().invoke(main, ["show", str(out), "--scene", "scene_9", "--out", str(png)])
    assert res.exit_code == 1 and res.output == f"Error: {out}: no scene 'scene_9'\n"


def test_help_imports_no_heavy_backend():
    code = (
        "import sys; from click.testing import CliRunner; from grnfactory.cli import main; "
        "r = CliRunner().invoke(main, ['generate', '--help']); assert r.exit_code == 0; "
        "import grnfactory.generate, grnfactory.recipes; "
        "print(sorted(m for m in ('fcl', 'pybullet', 'ompl', 'torch') if m in sys.modules))"
    )
    res = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert res.stdout.strip() == "[]", res.stderr


def test_library_api_generate_dataset_and_validate(tmp_path):
    from grnfactory.generate import generate_dataset
    from grnfactory.generate.dataset import read_manifest
    from grnfactory.generate.validate import validate_dataset

    recipe = load_recipe("demo")
    m = generate_dataset(recipe, tmp_path / "d", splits=["val"], n_scenes=3, workers=0, progress=False)
    assert m.recipe_object() == recipe and m.n_scenes == 3 and read_manifest(tmp_path / "d") == m
    assert validate_dataset(tmp_path / "d") == []
    with pytest.raises(Exception, match=r"recipe 'panda-3d-20' has no split 'train' \(it has test\)"):
        generate_dataset(load_recipe("panda-3d-20"), tmp_path / "e", splits=["train"], progress=False)
