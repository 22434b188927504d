"""The relaxed refutation and the certified depth-first search of stages 4 and 6.

Both work on the **relaxed graph** R of one candidate (annotate.straight's waypoints, states and
rules). At waypoint k, R's states are the collision-free ones (the layer's state rules; at the grasp
waypoint also the lift rules with the object attached) among

- the grid's IK set of waypoint k, all of it (no near-duplicate merging),
- the continuations (``StraightSearch.continued``, memoised per state within one search call) of
  every R-reachable state of waypoint k - 1, less those within CONTINUATION_MERGE of that grid
  (``straight.far_from``, the layered search's own per-state filter),
- at the grasp waypoint, the seeds' grasp states (reachable by definition, as in the search);

and R joins every pair of states of consecutive waypoints whose joint change is <= MAX_JOINT_JUMP
in every joint, **without any edge check**.

Why a dead end of R is a proof. Let A_k be the states the layered search (``StraightSearch._search``)
reaches at waypoint k over FREE or UNCERTAIN edges, and R_k those R reaches. A_0 is R_0 (the valid
grid states of the pre-grasp pose). If A_k is in R_k, a state v of A_{k+1} is a valid state of the
grid, a seed, or a continuation of a state of A_k that survived the same grid filter (the search
dedupes more, so it keeps a subset of these rows); it is joined to some u of A_k by an edge that
needs a joint change <= MAX_JOINT_JUMP; the very same continuation rows are in R's layer (memoised
per state), so v is in R_{k+1}. Hence R_k empty implies A_k empty: the search would stop there
with ``approach`` (k <= the grasp waypoint, before the lift rules) or ``lift`` — R proves it from
state checks alone, and no edge is certified.

R reaching the end proves nothing; then a depth-first search over R (nearest next state first,
only through states that can still reach the end in R, each edge certified FREE by robots.certify,
dead states remembered) looks for a certified path; any path it returns has its states on the
waypoints, joint changes <= MAX_JOINT_JUMP and every segment FREE: a straight motion at the stated
resolution, whatever graph it came from. Where R has refuted every straight motion but reaches
the grasp, the same search over R's waypoints up to the grasp (:func:`approach_part`) looks for a
certified approach, which settles approach-vs-lift as ``lift``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from grnfactory.labels import Outcome
from grnfactory.robots._joint_kernels import near_any
from grnfactory.robots.certify import Segment, certify_segments

if TYPE_CHECKING:
    from grnfactory.annotate.straight import StraightSearch

#: edges certified per batch while the depth-first search expands a state (nearest first; more
#: than one wastes certifications where the nearest is FREE, the common case)
DFS_BATCH = 1


@dataclass(frozen=True)
class RelaxedGraph:
    """The relaxed graph of one candidate, as far as it reaches.

    Attributes:
        layers: per waypoint, its collision-free states [K_k, dof] (only up to the first dead one).
        reach: per waypoint, [K_k] bool: reachable from the pre-grasp waypoint (or a seed).
        coreach: per waypoint, [K_k] bool: reachable and can reach the last waypoint (all False
            when the graph dies).
        dead_at: the first waypoint with no reachable state, or None (the last one is reached).
        grasp_reached: some grasp state is reachable before the lift rules filter the grasp layer.
    """

    layers: list[np.ndarray]
    reach: list[np.ndarray]
    coreach: list[np.ndarray]
    dead_at: int | None
    grasp_reached: bool

    @property
    def refutes_approach(self) -> bool:
        """No grasp state is reachable: ``approach`` is proven."""
        return self.dead_at is not None and not self.grasp_reached

    @property
    def refutes_motion(self) -> bool:
        """No state of the last waypoint is reachable: no straight motion exists (``approach`` or
        ``lift``; which one depends on whether the approach itself exists)."""
        return self.dead_at is not None


def first_rows(keys: np.ndarray) -> list[int]:
    """Indices of the first occurrence of each distinct row of keys [K, ...] (byte-equal rows), in order."""
    seen: set[bytes] = set()
    keep = []
    for i, row in enumerate(np.ascontiguousarray(keys)):
        b = row.tobytes()
        if b not in seen:
            seen.add(b)
            keep.append(i)
    return keep


def _exact_unique(q: np.ndarray) -> np.ndarray:
    """q [K, dof] without exactly equal rows, first occurrence kept (no tolerance: a relaxed layer
    must keep every row the layered search might keep)."""
    if len(q) < 2:
        return q
    keep = first_rows(q + 0.0)  # -0.0 -> 0.0: equal bytes exactly when the rows are equal
    return q if len(keep) == len(q) else q[keep]


def _near(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """[Kb] bool: some state of a [Ka, dof] within MAX_JOINT_JUMP (max-norm joint change) of each
    state of b [Kb, dof]."""
    from grnfactory.annotate.straight import MAX_JOINT_JUMP

    if not len(a) or not len(b):
        return np.zeros(len(b), dtype=bool)
    return near_any(
        np.ascontiguousarray(a, dtype=np.float64), np.ascontiguousarray(b, dtype=np.float64), MAX_JOINT_JUMP
    )


def relaxed_graph(
    s: StraightSearch, obj, grasp: np.ndarray, poses: np.ndarray, n_a: int, seed_q: np.ndarray
) -> RelaxedGraph:
    """Build the relaxed graph (module docstring) of the waypoints ``poses`` [W, 4, 4] (grasp at
    index n_a) with seed grasp states seed_q [S, dof]; state checks go through ``s`` (memoised,
    counted against its budget)."""
    from grnfactory.annotate.straight import far_from

    dof = s.robot.dof
    layers: list[np.ndarray] = []
    reach: list[np.ndarray] = []
    dead_at: int | None = None
    grasp_reached = False
    for k in range(len(poses)):
        grid = s.grid_at(poses, k)
        prev = layers[-1][reach[-1]] if k else np.zeros((0, dof))
        cont = far_from(s.continued(prev, poses, k), grid)
        seeds = seed_q if k == n_a else np.zeros((0, dof))
        q = _exact_unique(np.concatenate([seeds, grid, cont]))
        q = q[s._valid(obj, grasp, q, k, n_a)]
        r = np.ones(len(q), dtype=bool) if k == 0 else _near(prev, q)
        if k == n_a:
            if len(seed_q):  # a valid seed is reachable (its own certified approach)
                r |= (q[:, None, :] == seed_q[None]).all(axis=2).any(axis=1)
            grasp_reached = bool(r.any())
            ok = np.zeros(len(q), dtype=bool)
            ok[r] = s._valid(obj, grasp, q[r], n_a, n_a, lift_rules=True)
            q, r = q[ok], r[ok]
        layers.append(q)
        reach.append(r)
        if not r.any() and not (len(seed_q) and k < n_a):  # with seeds the grasp layer is reached anyway
            dead_at = k
            break
    coreach = [np.zeros(len(x), dtype=bool) for x in layers]
    if dead_at is None:
        coreach[-1] = reach[-1].copy()
        for k in range(len(layers) - 2, -1, -1):
            nxt = layers[k + 1][coreach[k + 1]]
            coreach[k] = reach[k] & _near(nxt, layers[k])
    return RelaxedGraph(layers, reach, coreach, dead_at, grasp_reached)


def approach_part(g: RelaxedGraph, n_a: int) -> RelaxedGraph:
    """g's waypoints up to the grasp (index n_a) as a graph of their own, whose last waypoint is the
    grasp: its coreach leads to the grasp layer's reachable states. A path :func:`certified_dfs`
    finds in it (called with the waypoints up to the grasp) is a certified approach: used when g
    has refuted every straight motion and only approach-vs-lift is open. g's grasp layer holds the
    states valid under both rules (the lift rules at rise 0 filter it), so this finds a subset of
    the approaches; finding none proves nothing."""
    layers, reach = g.layers[: n_a + 1], g.reach[: n_a + 1]
    coreach = [np.zeros(len(x), dtype=bool) for x in layers]
    if len(layers) == n_a + 1:
        coreach[-1] = reach[-1].copy()
        for k in range(n_a - 1, -1, -1):
            coreach[k] = reach[k] & _near(layers[k + 1][coreach[k + 1]], layers[k])
    dead_at = None if len(layers) == n_a + 1 and coreach[-1].any() else n_a
    return RelaxedGraph(layers, reach, coreach, dead_at, g.grasp_reached)


def certified_dfs(
    s: StraightSearch,
    obj,
    grasp: np.ndarray,
    poses: np.ndarray,
    n_a: int,
    g: RelaxedGraph,
    seeds: tuple[np.ndarray, ...],
    max_checks: int,
):
    """A certified straight motion found depth-first over g (module docstring), or None (proves
    nothing). Starts: the seeds' grasp states (their own approach kept), then every pre-grasp state.
    Stops, returning None, once the search has checked ``max_checks`` more configurations. Sets
    ``s._at_grasp`` when a certified path reaches the grasp waypoint."""
    from grnfactory.annotate.straight import StraightResult

    w = len(g.layers)
    if g.dead_at is not None or w != len(poses):
        return None
    start_n = s.world.n
    dead = [~c for c in g.coreach]
    starts: list[tuple[int, int, np.ndarray | None]] = []
    for sd in seeds:
        hit = np.flatnonzero((g.layers[n_a] == np.asarray(sd)[-1][None]).all(axis=1))
        if len(hit):
            starts.append((n_a, int(hit[0]), np.asarray(sd, dtype=np.float64)))
    starts += [(0, int(i), None) for i in np.flatnonzero(~dead[0])]
    dof = s.robot.dof
    for k0, i0, prefix in starts:
        if dead[k0][i0]:
            continue
        path = [i0]
        todo: list[list[int]] = [_successors(g, dead, k0, i0)]
        while path:
            k = k0 + len(path) - 1
            if k == n_a:
                s._at_grasp = True  # a certified path reaches the grasp
            if k == w - 1:
                full = np.stack([g.layers[k0 + j][i] for j, i in enumerate(path)])
                if prefix is not None:
                    return StraightResult(Outcome.FEASIBLE, prefix.copy(), full)
                return StraightResult(Outcome.FEASIBLE, full[: n_a + 1], full[n_a:])
            if s.world.n - start_n > max_checks:
                return None
            cand = [j for j in todo[-1] if not dead[k + 1][j]]
            batch = cand[:DFS_BATCH]
            nxt = None
            if batch:
                a = np.repeat(g.layers[k][path[-1]][None], len(batch), axis=0)
                b = g.layers[k + 1][batch]
                rules = s._rules(obj, grasp, k, n_a)
                v = s._memoised(
                    b"e%d:" % k,
                    np.concatenate([a, b], axis=1),
                    lambda ab, n=dof, r=rules: certify_segments(
                        s.world, ab[:, :n], ab[:, n:], min_step=s.min_step, endpoints_checked=True, **r
                    ),
                )
                free = np.flatnonzero(v == Segment.FREE)
                used = batch if not len(free) else batch[: int(free[0]) + 1]
                todo[-1] = [j for j in cand if j not in used]
                if len(free):
                    nxt = batch[int(free[0])]
            else:
                todo[-1] = []
            if nxt is not None:
                path.append(nxt)
                todo.append(_successors(g, dead, k + 1, nxt))
            elif not todo[-1]:
                dead[k][path.pop()] = True  # every FREE edge out of it leads nowhere
                todo.pop()
    return None


def _successors(g: RelaxedGraph, dead: list[np.ndarray], k: int, i: int) -> list[int]:
    """Indices of the live states of waypoint k + 1 within MAX_JOINT_JUMP of state i of waypoint
    k, nearest (max-norm joint change) first."""
    from grnfactory.annotate.straight import MAX_JOINT_JUMP

    if k + 1 >= len(g.layers):
        return []
    jump = np.max(np.abs(g.layers[k + 1] - g.layers[k][i][None]), axis=1)
    order = np.argsort(jump, kind="stable")
    return [int(j) for j in order if jump[j] <= MAX_JOINT_JUMP and not dead[k + 1][j]]
