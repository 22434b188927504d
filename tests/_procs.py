"""Process helpers of the process-lifetime tests: run a CLI command, find and check its processes."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from grnfactory.executor.reaper import descendants

ROOT = Path(__file__).resolve().parents[1]


def _default_sigint() -> None:
    """Child pre-exec: SIGINT back to its default (a background job may inherit SIG_IGN)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def start(args: list[str], log_dir: Path) -> subprocess.Popen:
    """``python -m grnfactory ARGS`` in its own session, stdout/stderr into files (never a pipe that
    a surviving child could hold open)."""
    return subprocess.Popen(
        [sys.executable, "-m", "grnfactory", *args],
        cwd=ROOT,
        start_new_session=True,
        preexec_fn=_default_sigint,
        stdout=open(log_dir / "stdout", "w"),  # noqa: SIM115 - the child owns it
        stderr=open(log_dir / "stderr", "w"),  # noqa: SIM115
    )


def cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""


def wait_for_workers(proc: subprocess.Popen, predicate, timeout: float = 180) -> dict[int, int]:
    """Poll the descendants of ``proc`` until ``predicate(list of cmdlines)`` holds; returns them."""
    deadline = time.time() + timeout
    while time.time() < deadline:
        assert proc.poll() is None, "the run ended before its workers were seen"
        d = descendants(proc.pid)
        if predicate([cmdline(p) for p in d]):
            return d
        time.sleep(0.1)
    raise AssertionError("workers never appeared")


def alive(pids: dict[int, int]) -> list[str]:
    """Command lines of those of ``pids`` (pid -> start time) still running as the same process."""
    from grnfactory.executor.reaper import _stat

    out = []
    for pid, started in pids.items():
        st = _stat(pid)
        if st is not None and st[1] == started:
            out.append(f"{pid}: {cmdline(pid)[:120]}")
    return out


def wait_gone(pids: dict[int, int], timeout: float = 30.0) -> list[str]:
    """:func:`alive` once every process of ``pids`` has exited, or at ``timeout`` s (on a loaded
    machine a child may take seconds to be scheduled, notice its parent's death and exit)."""
    deadline = time.time() + timeout
    left = alive(pids)
    while left and time.time() < deadline:
        time.sleep(0.1)
        left = alive(pids)
    return left


def kill_leftovers(pids: dict[int, int]) -> None:
    """Clean up after a failed check, so one failure does not leave processes behind."""
    from grnfactory.executor.reaper import _stat

    for pid, started in pids.items():
        st = _stat(pid)
        if st is not None and st[1] == started:
            os.kill(pid, signal.SIGKILL)
