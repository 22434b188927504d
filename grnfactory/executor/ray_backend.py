"""The Ray backend: one actor per CPU, each running the worker init once, units as actor calls.

Without ``address`` a local Ray is started with ``workers`` CPUs and shut down at the end; if the
driver dies first, :mod:`grnfactory.executor.reaper` ends every Ray process it started. With an address
(``auto`` or ``host:port``) the driver joins a running cluster and uses one actor per CPU of it,
leaving the cluster up. At most two units are queued on an actor (one running, one waiting, to hide
the call latency). A dead actor (killed, OOM) fails the units queued on it; it is replaced and those
units are retried, alone on an idle actor; one that kills ``retries + 1`` actors becomes ``CRASHED``.
"""

from __future__ import annotations

import logging
import os
from collections import deque
from typing import Any

from grnfactory.errors import ExecutorError
from grnfactory.executor import CRASHED, Executor, ExecutorSpec, Outcome, Unit, WorkerInit, error_text
from grnfactory.parallel import single_threaded_children

INSTALL_HINT = "--executor ray needs Ray: pip install 'grnfactory[ray]'"
PER_ACTOR = 2


def import_ray() -> Any:
    """The ``ray`` module, or ExecutorError saying what to install."""
    try:
        import ray
    except ImportError:
        raise ExecutorError(INSTALL_HINT) from None
    return ray


class _Actor:
    """The Ray actor: worker state built once in ``__init__``; ``run`` calls one unit."""

    def __init__(self, init: WorkerInit) -> None:
        from grnfactory.executor.lifetime import silence_terminal

        silence_terminal()
        init()

    def run(self, fn: Any, args: tuple[Any, ...]) -> Any:
        return fn(*args)

    def pid(self) -> int:
        return os.getpid()


class RayExecutor(Executor):
    """Units on Ray actors (see the module docstring)."""

    def __init__(self, spec: ExecutorSpec, init: WorkerInit) -> None:
        ray = import_ray()
        self._ray = ray
        self._retries = spec.retries
        self._owns = False
        self._reaper = None
        if not ray.is_initialized():
            kwargs: dict[str, Any] = dict(
                include_dashboard=False, log_to_driver=False, configure_logging=True, logging_level=logging.ERROR
            )
            try:
                if spec.address is None:
                    from grnfactory.executor import reaper

                    # before Ray starts, so that no Ray process escapes its list
                    self._reaper = reaper.start()
                    # single-threaded numeric libraries in every worker, as in the local pool: the
                    # local Ray's processes inherit this environment
                    with single_threaded_children():
                        ray.init(num_cpus=max(1, spec.workers), **kwargs)
                else:
                    ray.init(address=spec.address, **kwargs)
            except (ConnectionError, RuntimeError, ValueError) as exc:
                if self._reaper is not None:
                    self._reaper.release()
                raise ExecutorError(
                    f"cannot start or join Ray at {spec.address or 'localhost'}: {error_text(exc)}"
                ) from None
            self._owns = True
        n = max(1, spec.workers) if spec.address is None else int(ray.cluster_resources().get("CPU", 1))
        self.workers = n
        self.capacity = PER_ACTOR * n
        self._cls = ray.remote(num_cpus=1, max_restarts=0, max_task_retries=0)(_Actor)
        self._init = init
        self._actors: list[Any] = [self._cls.remote(init) for _ in range(n)]
        self._load = [0] * n  # units queued on each actor
        self._exclusive: set[int] = set()  # actors running a retried unit alone
        self._queue: deque[tuple[Unit, int]] = deque()
        self._retry: deque[tuple[Unit, int]] = deque()
        self._refs: dict[Any, tuple[Unit, int, int, Any]] = {}  # ref -> (unit, crashes, slot, actor)

    def worker_pids(self) -> list[int]:
        """Process ids of the live actors (for tests and diagnostics)."""
        return list(self._ray.get([a.pid.remote() for a in self._actors]))

    def submit(self, unit: Unit) -> None:
        self._queue.append((unit, 0))

    @property
    def in_flight(self) -> int:
        return len(self._queue) + len(self._retry) + len(self._refs)

    def _send(self, slot: int, unit: Unit, crashes: int) -> None:
        actor = self._actors[slot]
        self._refs[actor.run.remote(unit.fn, unit.args)] = (unit, crashes, slot, actor)
        self._load[slot] += 1

    def _dispatch(self) -> None:
        for slot in range(len(self._actors)):
            if self._retry and self._load[slot] == 0:
                unit, crashes = self._retry.popleft()
                self._exclusive.add(slot)
                self._send(slot, unit, crashes)
        if self._retry:  # retries first: new units wait until an actor is idle for them
            return
        for _round in range(PER_ACTOR):
            for slot in range(len(self._actors)):
                if self._queue and slot not in self._exclusive and self._load[slot] < PER_ACTOR:
                    unit, crashes = self._queue.popleft()
                    self._send(slot, unit, crashes)

    def wait(self) -> list[Outcome]:
        ray = self._ray
        self._dispatch()
        ready, _ = ray.wait(list(self._refs), num_returns=1)
        out: list[Outcome] = []
        for ref in ready:
            unit, crashes, slot, actor = self._refs.pop(ref)
            if self._actors[slot] is actor:
                self._load[slot] -= 1
                self._exclusive.discard(slot)
            try:
                out.append(Outcome(unit.key, ray.get(ref)))
            except (ray.exceptions.RayActorError, ray.exceptions.WorkerCrashedError):
                if self._actors[slot] is actor:  # first news of this actor's death: replace it
                    ray.kill(actor, no_restart=True)
                    self._actors[slot] = self._cls.remote(self._init)
                    self._load[slot] = 0
                    self._exclusive.discard(slot)
                if crashes + 1 > self._retries:
                    out.append(Outcome(unit.key, error=CRASHED))
                else:
                    self._retry.append((unit, crashes + 1))
            except ray.exceptions.RayTaskError as exc:
                cause = exc.cause if isinstance(getattr(exc, "cause", None), BaseException) else exc
                out.append(Outcome(unit.key, error=error_text(cause), exc=cause))
        return out

    def close(self, cancel: bool = False) -> None:
        ray = self._ray
        for actor in self._actors:
            ray.kill(actor, no_restart=True)
        self._actors = []
        if self._owns:
            ray.shutdown()
        if self._reaper is not None:
            self._reaper.release()
