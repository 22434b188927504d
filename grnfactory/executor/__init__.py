"""One small interface over the ways grnfactory runs work units: inline, a local process pool, Ray.

A *unit* is a call ``fn(*args)`` of a module-level function on plain, picklable data (one scene, one
shard); its *outcome* is the value or a one-line error. Outcomes come back in any order; the caller (the
only writer of shards and manifests) puts them in order. Every backend keeps at most ``capacity``
units in flight, so a driver that submits through :func:`run_units` never holds more than that many
results. Workers run ``init.fn(*init.args)`` once at start-up (robot models, numba kernels): state
lives in the worker's module globals and every unit of that worker reuses it.

Crashes (a worker killed, OOM): every unit that was in flight on the dead worker is retried, each time
*alone* on a worker (so a crash is attributable); a unit that takes the worker down ``retries + 1``
times, the last one alone, comes back as ``Outcome(error=CRASHED)``. An exception raised by the unit
comes back as its outcome at once (the code is deterministic: a rerun would raise again).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Hashable, Iterable, Iterator
from dataclasses import dataclass, field
from typing import Any

from grnfactory.errors import ExecutorError, GrnFactoryError

#: The error text of a unit whose worker died under it ``retries + 1`` times.
CRASHED = "worker process crashed"
EXECUTORS = ("local", "ray")


@dataclass(frozen=True)
class Unit:
    """One work unit: ``fn(*args)``; ``key`` names it in its outcome (any hashable)."""

    key: Hashable
    fn: Callable[..., Any]
    args: tuple[Any, ...] = ()


@dataclass(frozen=True)
class Outcome:
    """The result of one unit: ``value``, or ``error`` (one line) when it raised or crashed; ``exc``
    is the exception a unit raised (None after a crash)."""

    key: Hashable
    value: Any = None
    error: str | None = None
    exc: BaseException | None = field(default=None, compare=False, repr=False)

    def raise_for_error(self) -> None:
        """Re-raise a GrnFactoryError the unit raised (a one-line error for the user), else nothing."""
        if isinstance(self.exc, GrnFactoryError):
            raise self.exc

    @property
    def crashed(self) -> bool:
        return self.error == CRASHED


@dataclass(frozen=True)
class WorkerInit:
    """Run once in every worker before its first unit: ``fn(*args)`` (module-level, picklable)."""

    fn: Callable[..., Any] | None = None
    args: tuple[Any, ...] = ()

    def __call__(self) -> None:
        if self.fn is not None:
            self.fn(*self.args)


@dataclass(frozen=True)
class ExecutorSpec:
    """Which backend runs the units: ``kind`` local|ray, ``workers`` (0: inline, local only), and for
    Ray the ``address`` of a cluster to join (None: start a local Ray with ``workers`` CPUs; ``auto``:
    the running cluster this node belongs to)."""

    kind: str = "local"
    workers: int = 1
    address: str | None = None
    retries: int = 1

    def __post_init__(self) -> None:
        if self.kind not in EXECUTORS:
            raise ExecutorError(f"unknown executor {self.kind!r} (choose {', '.join(EXECUTORS)})")
        if self.address is not None and self.kind != "ray":
            raise ExecutorError("--ray-address needs --executor ray")
        if self.workers < 0 or self.retries < 0:
            raise ExecutorError("workers and retries must be >= 0")
        if self.kind == "ray" and self.address is None and self.workers == 0:
            raise ExecutorError("--executor ray needs --workers >= 1 (--workers 0 runs inline, without Ray)")

    def check(self) -> ExecutorSpec:
        """ExecutorError now (before any work) if the backend cannot be used here; returns self."""
        if self.kind == "ray":
            from grnfactory.executor.ray_backend import import_ray

            import_ray()
        return self


class Executor:
    """The backend interface. ``submit`` queues a unit (never blocks); ``wait`` blocks until at least
    one outcome is ready and returns the ready ones (possibly none after a crash was absorbed);
    ``in_flight`` counts units submitted whose outcome has not been returned yet. Use as a context
    manager: leaving it ends every worker (also on KeyboardInterrupt)."""

    #: units kept in flight by :func:`run_units` (bounds the results the driver holds)
    capacity: int = 1
    #: worker processes doing the work (0: this process)
    workers: int = 0

    def submit(self, unit: Unit) -> None:
        raise NotImplementedError

    def wait(self) -> list[Outcome]:
        raise NotImplementedError

    @property
    def in_flight(self) -> int:
        raise NotImplementedError

    def close(self, cancel: bool = False) -> None:
        """End the workers; ``cancel``: without waiting for units in flight."""

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        self.close(cancel=exc_type is not None)


def run_units(
    executor: Executor,
    units: Iterable[Unit],
    more: deque[Unit] | None = None,
    admit: Callable[[], bool] | None = None,
) -> Iterator[Outcome]:
    """Outcomes of ``units`` in completion order, at most ``executor.capacity`` in flight.

    ``units`` is consumed lazily, as slots free up. ``more`` is a queue the caller may append to
    while it iterates (e.g. finer units after a crash); its units go before the rest. ``admit``:
    while it returns False no new unit is taken from ``units`` (a caller that puts outcomes in order
    bounds how far ahead of its oldest unfinished unit the run may go); it is not asked when nothing
    is in flight, so the run always progresses. Ends when both are exhausted and nothing is in flight."""
    it = iter(units)
    more = deque() if more is None else more
    exhausted = False
    while True:
        while executor.in_flight < executor.capacity:
            if more:
                executor.submit(more.popleft())
            elif exhausted or (admit is not None and executor.in_flight > 0 and not admit()):
                break
            elif (unit := next(it, None)) is not None:
                executor.submit(unit)
            else:
                exhausted = True
        if executor.in_flight == 0:  # then ``more`` is empty and ``units`` exhausted
            return
        yield from executor.wait()


def make_executor(spec: ExecutorSpec, init: WorkerInit, inline_init: WorkerInit | None = None) -> Executor:
    """The backend ``spec`` names. ``inline_init`` replaces ``init`` when units run in this process
    (``workers=0`` with the local backend), e.g. to keep the parent's stderr."""
    if spec.kind == "ray":
        from grnfactory.executor.ray_backend import RayExecutor

        return RayExecutor(spec, init)
    from grnfactory.executor.local import InlineExecutor, PoolExecutor

    if spec.workers == 0:
        return InlineExecutor(inline_init or init)
    return PoolExecutor(spec, init)


def error_text(exc: BaseException) -> str:
    """One line naming an exception: ``Type: message`` (first line of the message)."""
    msg = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {msg[0]}" if msg else type(exc).__name__
