"""``--executor ray``: the same bytes as the local pool and inline, worker and driver kills (issue 11).

Ray starts in a few seconds per run; every test here is marked slow. Runs use the library calls
(in-process, one local Ray per call, shut down after it) except the driver kill, which needs a process.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import threading
import time
from pathlib import Path

import pytest
from _procs import cmdline, kill_leftovers, start, wait_for_workers, wait_gone

from grnfactory.annotate import annotate_dataset
from grnfactory.dataset import layout
from grnfactory.dataset.labels_io import iter_annotations
from grnfactory.executor import ExecutorSpec, Unit, WorkerInit, make_executor, run_units
from grnfactory.executor.reaper import descendants
from grnfactory.generate.dataset import generate_dataset
from grnfactory.labels import annotation_to_dict
from grnfactory.recipes import load_recipe

pytest.importorskip("ray")
pytestmark = pytest.mark.slow
N_SCENES = 24  # acceptance: >= 24 scenes per robot
ROBOTS = ("panda", "pr2_right")


def shard_bytes(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted((root / layout.SCENES_DIR).rglob("*"))
        if p.is_file()
    }


def labels(root: Path, robot: str, scene_ids: set[str] | None = None) -> list[dict]:
    """Rows without the wall-clock columns, in file order."""
    out = []
    for a in iter_annotations(root, robot):
        if scene_ids is not None and a.scene_id not in scene_ids:
            continue
        d = annotation_to_dict(a)
        d.pop("planning_time_s")
        d.pop("stage_times_s")
        out.append(d)
    return out


def _generate(out: Path, **kw) -> None:
    generate_dataset(load_recipe("demo"), out, splits=["train"], n_scenes=N_SCENES, shard_size=4, progress=False, **kw)


@pytest.fixture(scope="module")
def scenes(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("ray") / "inline"
    _generate(root, workers=0)
    return root


@pytest.fixture(scope="module")
def reference(scenes, tmp_path_factory) -> dict[str, Path]:
    """Inline (--workers 0) labels of the 24 scenes for each robot."""
    out = {}
    for robot in ROBOTS:
        root = tmp_path_factory.mktemp(f"ref-{robot}") / "d"
        shutil.copytree(scenes, root)
        m = annotate_dataset(root, robot, workers=0, progress=False)
        assert m["objects"] == 2 * N_SCENES and m["errors"] == 0
        out[robot] = root
    return out


def test_generate_gives_the_same_bytes_inline_local_and_on_ray(scenes, tmp_path):
    _generate(tmp_path / "local", workers=2)
    _generate(tmp_path / "ray", workers=2, executor="ray")
    want = shard_bytes(scenes)
    assert len(want) == N_SCENES // 4
    assert shard_bytes(tmp_path / "local") == want
    assert shard_bytes(tmp_path / "ray") == want


@pytest.mark.parametrize("robot", ROBOTS)
def test_annotate_gives_the_same_labels_inline_local_and_on_ray(robot, scenes, reference, tmp_path):
    want = labels(reference[robot], robot)
    for executor in ("local", "ray"):
        root = tmp_path / executor
        shutil.copytree(scenes, root)
        m = annotate_dataset(root, robot, workers=2, progress=False, executor=executor)
        assert m["errors"] == 0
        assert labels(root, robot) == want, executor


def crash_once(marker: str, x: int) -> int:
    """Kills its Ray worker the first time (marker file absent), returns x after."""
    if not os.path.exists(marker):
        Path(marker).write_text("crashed")
        os._exit(7)
    return x


def always_crash() -> None:
    os._exit(9)


def test_ray_retries_a_unit_whose_worker_died_then_gives_up(tmp_path, monkeypatch):
    # Ray workers import the unit functions of this module by name: put tests/ on their path
    here = str(Path(__file__).resolve().parent)
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(filter(None, [here, os.environ.get("PYTHONPATH")])))
    units = [Unit(i, abs, (-i,)) for i in range(8)]
    units.insert(2, Unit("once", crash_once, (str(tmp_path / "marker"), 42)))
    units.insert(6, Unit("always", always_crash))
    with make_executor(ExecutorSpec("ray", 2), WorkerInit()) as ex:
        got = {}
        for o in run_units(ex, iter(units)):
            assert ex.in_flight <= ex.capacity
            got[o.key] = o
    assert got["once"].value == 42
    assert got["always"].crashed
    assert {k: o.value for k, o in got.items() if isinstance(k, int)} == {i: i for i in range(8)}


def _ray_actor_pids(busy: bool) -> list[int]:
    title = "ray::_Actor.run" if busy else "ray::_Actor"
    return [p for p in descendants(os.getpid()) if cmdline(p).startswith(title)]


def test_sigkill_of_one_ray_worker_mid_run_keeps_the_labels(scenes, reference, tmp_path):
    root = tmp_path / "d"
    shutil.copytree(scenes, root)
    killed: list[int] = []
    stop = threading.Event()

    def killer() -> None:  # SIGKILL one busy Ray worker once, as the OOM killer would
        while not stop.is_set() and not killed:
            pids = _ray_actor_pids(busy=True)
            if pids:
                time.sleep(0.2)
                os.kill(pids[0], signal.SIGKILL)
                killed.append(pids[0])
            time.sleep(0.05)

    t = threading.Thread(target=killer, daemon=True)
    t.start()
    try:
        m = annotate_dataset(root, "panda", workers=2, limit=8, scenes_per_shard=2, progress=False, executor="ray")
    finally:
        stop.set()
        t.join()
    assert killed, "no Ray worker was killed"
    assert m["errors"] == 0 and m["objects"] == 16
    ids = {f"scene_{i}" for i in range(8)}
    assert labels(root, "panda") == labels(reference["panda"], "panda", ids)


def test_sigkill_of_the_ray_driver_then_rerun_resumes_exactly(scenes, reference, tmp_path):
    root = tmp_path / "d"
    shutil.copytree(scenes, root)
    args = ["annotate", str(root), "--robot", "panda", "-j", "2", "-q", "--scenes-per-shard", "1"]
    args += ["--limit", "8", "--executor", "ray"]
    proc = start(args, tmp_path)
    manifest = layout.labels_manifest_path(root, "panda")
    pids = wait_for_workers(proc, lambda cmds: sum(c.startswith("ray::_Actor") for c in cmds) >= 2)
    deadline = time.time() + 300
    while time.time() < deadline and proc.poll() is None:
        if manifest.is_file() and len(json.loads(manifest.read_text()).get("shards", {})) >= 1:
            break
        time.sleep(0.05)
    assert proc.poll() is None, "the run finished before it could be killed"
    pids.update(descendants(proc.pid))
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=10)
    left = wait_gone(pids)
    kill_leftovers(pids)
    assert left == [], "processes of the killed Ray run are still alive"
    done = len(json.loads(manifest.read_text())["shards"])
    assert 1 <= done < 8
    m = annotate_dataset(root, "panda", workers=2, limit=8, scenes_per_shard=1, progress=False, executor="ray")
    assert m["complete"] and m["objects"] == 16 and m["errors"] == 0
    got = labels(root, "panda")
    keys = [(d["scene_id"], d["object_id"]) for d in got]
    assert len(keys) == len(set(keys)) == 16  # 0 duplicated, 0 lost
    assert got == labels(reference["panda"], "panda", {f"scene_{i}" for i in range(8)})
    assert not list(layout.labels_dir(root, "panda").glob("*.tmp-*"))


def test_stats_on_ray_equals_local(reference):
    from grnfactory.toolkit.stats import dataset_stats

    _, local = dataset_stats(reference["panda"], "panda", workers=1)
    _, on_ray = dataset_stats(reference["panda"], "panda", workers=2, executor="ray")
    assert on_ray.to_dict() == local.to_dict()


def test_sigkill_of_the_ray_driver_of_generate_then_rerun_gives_the_same_bytes(tmp_path):
    n = 96
    out = tmp_path / "g"
    args = ["generate", "--recipe", "demo", "--out", str(out), "--split", "train", "--scenes", str(n)]
    proc = start(args + ["--shard-size", "2", "-j", "2", "--quiet", "--executor", "ray"], tmp_path)
    pids = wait_for_workers(proc, lambda cmds: sum(c.startswith("ray::_Actor") for c in cmds) >= 2)
    shards = out / layout.SCENES_DIR / "train"
    deadline = time.time() + 300
    while time.time() < deadline and proc.poll() is None and len(list(shards.glob("*.parquet"))) < 1:
        time.sleep(0.05)
    assert proc.poll() is None, "the run finished before it could be killed"
    pids.update(descendants(proc.pid))
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=10)
    left = wait_gone(pids)
    kill_leftovers(pids)
    assert left == []
    assert 1 <= len(list(shards.glob("*.parquet"))) < n // 2
    generate_dataset(
        load_recipe("demo"), out, splits=["train"], n_scenes=n, shard_size=2, workers=2, progress=False, executor="ray"
    )
    ref = tmp_path / "ref"
    generate_dataset(load_recipe("demo"), ref, splits=["train"], n_scenes=n, shard_size=2, workers=0, progress=False)
    assert shard_bytes(out) == shard_bytes(ref) and len(shard_bytes(ref)) == n // 2
    assert (out / layout.MANIFEST).read_bytes() == (ref / layout.MANIFEST).read_bytes()
