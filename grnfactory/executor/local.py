"""The local backends: inline in this process (``--workers 0``) and a process pool.

The pool is a ``concurrent.futures.ProcessPoolExecutor`` on the forkserver start method (spawn where
there is none), its workers single-threaded (:func:`grnfactory.parallel.single_threaded_children`)
and tied to this process's life (:mod:`grnfactory.executor.lifetime`). A dead worker breaks the whole
pool (``BrokenProcessPool``) and fails every unit in flight, so the pool is rebuilt and those units
become *suspects*, re-run one at a time: a crash of a unit running alone is its own.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing as mp
import os
from collections import deque
from typing import Any

from grnfactory.executor import CRASHED, Executor, ExecutorSpec, Outcome, Unit, WorkerInit, error_text
from grnfactory.executor.lifetime import bootstrap, quiet_resource_tracker
from grnfactory.parallel import single_threaded_children


def _call(fn: Any, args: tuple[Any, ...]) -> Any:
    return fn(*args)


class InlineExecutor(Executor):
    """Runs each unit in this process when ``wait`` is called (same code, same results)."""

    capacity = 1
    workers = 0

    def __init__(self, init: WorkerInit) -> None:
        init()
        self._queue: deque[Unit] = deque()

    def submit(self, unit: Unit) -> None:
        self._queue.append(unit)

    @property
    def in_flight(self) -> int:
        return len(self._queue)

    def wait(self) -> list[Outcome]:
        unit = self._queue.popleft()
        try:
            return [Outcome(unit.key, unit.fn(*unit.args))]
        except Exception as exc:  # the unit's own failure becomes its outcome, as in a worker
            return [Outcome(unit.key, error=error_text(exc), exc=exc)]


def _context() -> mp.context.BaseContext:
    methods = mp.get_all_start_methods()
    return mp.get_context("forkserver" if "forkserver" in methods else "spawn")


class PoolExecutor(Executor):
    """``spec.workers`` local worker processes; ``2 * workers`` units in flight."""

    def __init__(self, spec: ExecutorSpec, init: WorkerInit) -> None:
        self.workers = spec.workers
        self.capacity = 2 * spec.workers
        self._retries = spec.retries
        self._init = init
        self._queue: deque[tuple[Unit, int]] = deque()  # (unit, crashes it ran alone in)
        self._suspects: deque[tuple[Unit, int]] = deque()
        self._futures: dict[cf.Future, tuple[Unit, int, bool]] = {}  # -> (unit, crashes, alone)
        quiet_resource_tracker()
        self._pool = self._new_pool()

    def _new_pool(self) -> cf.ProcessPoolExecutor:
        # the environment is read by the workers as they start, which is now (forkserver/spawn)
        with single_threaded_children():
            pool = cf.ProcessPoolExecutor(
                max_workers=self.workers,
                mp_context=_context(),
                initializer=bootstrap,
                initargs=(os.getpid(), self._init),
            )
            # start every worker now, inside the single-threaded environment
            for f in [pool.submit(int) for _ in range(self.workers)]:
                f.result()
        return pool

    def submit(self, unit: Unit) -> None:
        self._queue.append((unit, 0))

    @property
    def in_flight(self) -> int:
        return len(self._queue) + len(self._suspects) + len(self._futures)

    def _dispatch(self) -> None:
        if self._suspects:
            if not self._futures:  # a suspect runs alone, so a crash is its own
                unit, crashes = self._suspects.popleft()
                self._futures[self._pool.submit(_call, unit.fn, unit.args)] = (unit, crashes, True)
            return
        while self._queue and len(self._futures) < self.capacity:
            unit, crashes = self._queue.popleft()
            self._futures[self._pool.submit(_call, unit.fn, unit.args)] = (unit, crashes, False)

    def wait(self) -> list[Outcome]:
        from concurrent.futures.process import BrokenProcessPool

        self._dispatch()
        done, _ = cf.wait(list(self._futures), return_when=cf.FIRST_COMPLETED)
        out: list[Outcome] = []
        broken = False
        for fut in done:
            unit, crashes, alone = self._futures.pop(fut)
            try:
                out.append(Outcome(unit.key, fut.result()))
            except BrokenProcessPool:
                broken = True
                self._crashed(unit, crashes, alone, out)
            except Exception as exc:
                out.append(Outcome(unit.key, error=error_text(exc), exc=exc))
        if broken:
            for unit, crashes, alone in self._futures.values():
                self._crashed(unit, crashes, alone, out)
            self._futures.clear()
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = self._new_pool()
        return out

    def _crashed(self, unit: Unit, crashes: int, alone: bool, out: list[Outcome]) -> None:
        crashes += alone
        if crashes > self._retries:
            out.append(Outcome(unit.key, error=CRASHED))
        else:
            self._suspects.append((unit, crashes))

    def close(self, cancel: bool = False) -> None:
        if cancel:
            # workers ignore SIGINT; end them now rather than after their current unit
            for proc in list(getattr(self._pool, "_processes", {}).values()):
                proc.terminate()
        self._pool.shutdown(wait=not cancel, cancel_futures=True)
