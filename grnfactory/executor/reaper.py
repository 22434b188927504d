"""A watchdog that ends a local Ray when the driver that started it dies without shutting it down.

Ray ties its GCS and raylet to the driver, but its agents (dashboard and runtime-env agents) outlive
a SIGKILLed driver for good. :func:`start` runs ``python -m grnfactory.executor.reaper PID`` beside
the driver; it refreshes the list of the driver's descendant processes every ``PERIOD_S`` and reads
its stdin: ``shutdown`` (the driver ended Ray itself) ends it quietly, end-of-file without it (the
driver died: the pipe's only writer is gone) makes it SIGKILL every process of the last list that is
still the same process (start time checked, so a reused pid is never hit). Linux only (``/proc``).
"""

from __future__ import annotations

import os
import select
import signal
import subprocess
import sys

PERIOD_S = 0.5


def _stat(pid: int) -> tuple[int, int] | None:
    """(parent pid, start time in clock ticks) of a live process, None if gone or a zombie."""
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii", errors="replace") as f:
            rest = f.read().rsplit(")", 1)[1].split()
    except OSError:
        return None
    if rest[0] == "Z":
        return None
    return int(rest[1]), int(rest[19])


def descendants(pid: int) -> dict[int, int]:
    """pid -> start time of every live descendant of ``pid``."""
    children: dict[int, list[int]] = {}
    starts: dict[int, int] = {}
    for name in os.listdir("/proc"):
        if name.isdigit() and (st := _stat(int(name))) is not None:
            children.setdefault(st[0], []).append(int(name))
            starts[int(name)] = st[1]
    out: dict[int, int] = {}
    todo = [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            out[c] = starts[c]
            todo.append(c)
    return out


def main(driver: int) -> None:
    """The watchdog loop (see the module docstring)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the driver's to handle
    me = os.getpid()
    known: dict[int, int] = {}
    buf = b""
    while True:
        ready, _, _ = select.select([0], [], [], PERIOD_S)
        if ready:
            chunk = os.read(0, 64)
            if not chunk:
                break
            buf += chunk
            if b"shutdown" in buf:
                return
        known.update(descendants(driver))
        known.pop(me, None)
    for pid, start in known.items():
        st = _stat(pid)
        if st is not None and st[1] == start:
            try:
                os.kill(pid, signal.SIGKILL)
            except OSError:
                pass


class Reaper:
    """The driver's handle on its watchdog."""

    def __init__(self) -> None:
        self._proc = subprocess.Popen(
            [sys.executable, "-m", "grnfactory.executor.reaper", str(os.getpid())],
            stdin=subprocess.PIPE,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,  # keeps running when the driver's group gets a signal
        )

    def release(self) -> None:
        """Ray was shut down by the driver: end the watchdog without killing anything."""
        assert self._proc.stdin is not None
        try:
            self._proc.stdin.write(b"shutdown\n")
            self._proc.stdin.close()
        except OSError:
            pass
        self._proc.wait(timeout=10)


def start() -> Reaper | None:
    """A watchdog for this process, or None where there is no ``/proc``."""
    return Reaper() if sys.platform.startswith("linux") else None


if __name__ == "__main__":
    main(int(sys.argv[1]))
