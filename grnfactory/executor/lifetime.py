"""Worker processes die with the process that started the run.

A SIGKILLed parent runs no cleanup, so its workers must notice by themselves: each worker asks the
kernel for SIGKILL when its own parent dies (``PR_SET_PDEATHSIG``; a forkserver's children are the
forkserver's) and watches the run's parent process through a pidfd (a thread that sleeps in
``select``), exiting at once when it is gone. Workers also ignore SIGINT (the parent handles Ctrl-C
and ends them) and write nothing to the terminal: their errors come back as outcomes.
"""

from __future__ import annotations

import ctypes
import os
import select
import signal
import sys
import threading

from grnfactory.executor import WorkerInit

_PR_SET_PDEATHSIG = 1


def die_with_parent() -> None:
    """SIGKILL this process when its parent dies (Linux; elsewhere a no-op)."""
    if not sys.platform.startswith("linux"):
        return
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    except (OSError, AttributeError):  # no prctl: the pid watch below still ends the worker
        pass


def watch_process(pid: int) -> None:
    """Exit this process (status 0, no cleanup) as soon as process ``pid`` has ended."""
    try:
        fd = os.pidfd_open(pid)
    except (AttributeError, OSError):  # pre-5.3 kernel or not Linux: poll instead
        fd = -1
        if not _alive(pid):
            os._exit(0)

    def watch() -> None:
        if fd >= 0:
            select.select([fd], [], [])
        else:
            while _alive(pid):
                threading.Event().wait(0.5)
        os._exit(0)

    threading.Thread(target=watch, name="grnfactory-parent-watch", daemon=True).start()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def silence_terminal() -> None:
    """Point fds 1 and 2 at /dev/null (C libraries print there; a dying worker's tracebacks too)."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    os.dup2(devnull, 2)
    os.close(devnull)


def bootstrap(parent_pid: int, init: WorkerInit) -> None:
    """Pool initializer of every local worker: tie its life to ``parent_pid``, then run ``init``."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    die_with_parent()
    watch_process(parent_pid)
    silence_terminal()
    init()


#: The resource tracker warns about the pool's semaphores when its parent was SIGKILLed (it then
#: removes them itself, which is all that is needed): two lines of noise after a kill.
_TRACKER_WARNING = "ignore::UserWarning:multiprocessing.resource_tracker"


def quiet_resource_tracker() -> None:
    """Start multiprocessing's resource tracker (once per process) with its leak warning off.

    The tracker is a separate interpreter started with this process's ``-W`` options, so the filter
    goes into ``sys.warnoptions`` just while it starts.
    """
    from multiprocessing import resource_tracker

    added = _TRACKER_WARNING not in sys.warnoptions
    if added:
        sys.warnoptions.append(_TRACKER_WARNING)
    try:
        resource_tracker.ensure_running()
    finally:
        if added:
            sys.warnoptions.remove(_TRACKER_WARNING)
