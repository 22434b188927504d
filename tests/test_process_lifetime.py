"""The processes of a run die with it: SIGKILL of the parent leaves nothing alive (within 30 s, polled); Ctrl-C
of generate prints one line (issue 10: processes)."""

from __future__ import annotations

import os
import re
import signal
import time

import pytest
from _procs import kill_leftovers, start, wait_for_workers, wait_gone

from grnfactory.cli import main  # noqa: F401 - the CLI must import before the runs below


def _local_workers(cmds: list[str]) -> bool:
    # forkserver + 2 workers forked from it, and the resource tracker
    return sum("multiprocessing.forkserver" in c for c in cmds) >= 3 and any("resource_tracker" in c for c in cmds)


def _ray_workers(cmds: list[str]) -> bool:
    return sum(c.startswith("ray::_Actor") for c in cmds) >= 2


@pytest.fixture(scope="module")
def scenes(tmp_path_factory):
    from click.testing import CliRunner

    root = tmp_path_factory.mktemp("life") / "d"
    args = ["generate", "--recipe", "demo", "--out", str(root), "--split", "train", "--scenes", "16", "--quiet"]
    r = CliRunner().invoke(main, args, catch_exceptions=False)
    assert r.exit_code == 0, r.output
    return root


def _command(kind: str, scenes, tmp_path) -> list[str]:
    if kind.startswith("generate"):
        out = ["generate", "--recipe", "demo", "--out", str(tmp_path / "g"), "--split", "train"]
        return out + ["--scenes", "4000", "-j", "2", "--quiet"]
    import shutil

    root = tmp_path / "a"
    shutil.copytree(scenes, root)
    return ["annotate", str(root), "--robot", "panda", "-j", "2", "-q", "--scenes-per-shard", "1"]


@pytest.mark.parametrize(
    "kind",
    ["annotate", "generate", pytest.param("annotate-ray", marks=pytest.mark.slow)],
)
def test_sigkill_of_the_parent_leaves_no_process_of_the_run(kind, scenes, tmp_path):
    args = _command(kind, scenes, tmp_path)
    if kind.endswith("ray"):
        args += ["--executor", "ray"]
    proc = start(args, tmp_path)
    pids = wait_for_workers(proc, _ray_workers if kind.endswith("ray") else _local_workers)
    time.sleep(0.5)  # the workers are busy now
    pids = {**pids, **wait_for_workers(proc, lambda cmds: True)}
    os.kill(proc.pid, signal.SIGKILL)  # the parent only: its children must notice by themselves
    proc.wait(timeout=10)
    left = wait_gone(pids)
    kill_leftovers(pids)
    assert left == []
    # nothing printed by dying workers (tracebacks, leak warnings); Ray's own start-up notes from its
    # C++ logger ("[date ...] file.cc:N: ...", e.g. tightening the mode of ~/.ray) are not the run's
    err = (tmp_path / "stderr").read_text().splitlines()
    assert [
        ln for ln in err if not (kind.endswith("ray") and re.match(r"^\[\d{4}-\d\d-\d\d [^]]*\] \S+\.cc:\d+: ", ln))
    ] == []


@pytest.mark.parametrize("executor", ["local", pytest.param("ray", marks=pytest.mark.slow)])
def test_ctrl_c_of_generate_prints_one_line(executor, scenes, tmp_path):
    proc = start(_command("generate", scenes, tmp_path) + ["--executor", executor], tmp_path)
    pids = wait_for_workers(proc, _ray_workers if executor == "ray" else _local_workers)
    time.sleep(0.5)
    os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C reaches the whole foreground group
    assert proc.wait(timeout=60) == 1
    left = wait_gone(pids)
    kill_leftovers(pids)
    assert (tmp_path / "stderr").read_text() == (
        "Error: interrupted; finished shards are kept, rerun the same command to resume\n"
    )
    assert left == []
