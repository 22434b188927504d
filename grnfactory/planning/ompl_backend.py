"""The second backend: OMPL's RRTConnect (ompl 2.0.1 nanobind bindings), same PlanResult.

OMPL is imported lazily. Its global RNG can be seeded only once per process (``ou.RNG.setSeed``
before any sampling), so it is seeded from the first query's rng and later queries in the same
process continue that stream: labels made with this backend depend on each worker's query order.
The BiTRRT backend has no such limitation and is the default. OMPL checks states one at a time
(a Python callback per state), at an L2 segment resolution ``resolution``; the L2 step bounds the
per-joint step, so it is at least as fine as the BiTRRT edge check.
"""

from __future__ import annotations

import atexit
import os

import numpy as np

from grnfactory.planning.path import CountingChecker

_SEEDED = False


def _ompl():
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    return ob, og, ou


def _silence_exit_noise() -> None:
    """nanobind prints "leaked instances" reports to stderr after interpreter shutdown; they are
    harmless and must not reach a terminal or a data stream. Tracebacks print before atexit runs."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 2)
    os.close(devnull)


def seed_once(rng: np.random.Generator) -> None:
    """Seed OMPL's process-wide RNG from ``rng`` the first time only; silence its log and exit noise."""
    global _SEEDED
    ob, og, ou = _ompl()
    if not _SEEDED:
        ou.setLogLevel(ou.LOG_NONE)
        ou.RNG.setSeed(int(rng.integers(1, 2**31 - 1)))
        atexit.register(_silence_exit_noise)
        _SEEDED = True


def solve_rrtconnect(
    start: np.ndarray,
    goal: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    checker: CountingChecker,
    resolution: float,
    budget_s: float,
    rng: np.random.Generator,
    range_: float | None = None,
) -> tuple[str, np.ndarray | None]:
    """Run RRTConnect; returns (OMPL status name, path [T, dof] or None).

    The status name is the OMPL PlannerStatus member name (``EXACT_SOLUTION``, ``TIMEOUT``,
    ``APPROXIMATE_SOLUTION``, ...). Compared by identity with ``EXACT_SOLUTION``, never by truth.
    """
    ob, og, ou = _ompl()
    seed_once(rng)
    dof = len(start)
    space = ob.RealVectorStateSpace(dof)
    bounds = ob.RealVectorBounds(dof)
    for i in range(dof):
        bounds.setLow(i, float(lower[i]))
        bounds.setHigh(i, float(upper[i]))
    space.setBounds(bounds)
    ss = og.SimpleSetup(space)
    buf = np.empty((1, dof))

    def valid(state) -> bool:
        for i in range(dof):
            buf[0, i] = state[i]
        return bool(checker(buf)[0])

    ss.setStateValidityChecker(valid)
    si = ss.getSpaceInformation()
    si.setStateValidityCheckingResolution(min(1.0, resolution / space.getMaximumExtent()))
    s, g = space.allocState(), space.allocState()
    for i in range(dof):
        s[i] = float(start[i])
        g[i] = float(goal[i])
    ss.setStartAndGoalStates(s, g)
    planner = og.RRTConnect(si)
    if range_ is not None:
        planner.setRange(float(range_))
    ss.setPlanner(planner)
    status = ss.solve(float(budget_s)).getStatus()
    name = status.name
    if status == ob.PlannerStatus.EXACT_SOLUTION and ss.haveExactSolutionPath():
        p = ss.getSolutionPath()
        path = np.array([[p.getState(k)[i] for i in range(dof)] for k in range(p.getStateCount())])
        return name, path
    return name, None
