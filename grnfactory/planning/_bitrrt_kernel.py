"""numba kernel of :meth:`planning.bitrrt.BiTRRT.solve`'s iterations over a CollisionWorld.

The Python search spends most of its time outside the collision kernel: per iteration a nearest-
neighbour scan, a state cost, the transition test and one kernel call for the edge. This module
runs a chunk of iterations in one call, with the edge test of robots._certify_kernel.edge_free
called directly. It is the same search, bit for bit: the same arithmetic in the same order (numpy's
row sums are reproduced by :func:`_row_sum`), the same random draws (the caller passes the
uniform draws of the chunk, one row per iteration) and the same count of configurations checked.
tests/test_planning_bitrrt_kernel.py compares the two on many queries.

The trees live in arrays the caller owns: nodes [cap, dof], parent [cap], cost [cap] per tree;
``fstate`` = [temperature, best cost, worst cost]; ``istate`` = [iterations, tree extended next
(0 = start tree), nodes in tree 0, nodes in tree 1, configurations checked, connecting node in
the extended tree, connecting node in the other tree].
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from grnfactory.robots._certify_kernel import edge_free

RUNNING, CONNECTED, CAPPED = 0, 1, 2


@njit(cache=True, inline="always")
def _row_sum(x):
    """sum(x) in numpy's order for a contiguous row (pairwise_sum below its block size of 128):
    sequential under 8 values, else eight running sums combined pairwise, then the tail."""
    n = x.shape[0]
    if n < 8:
        res = 0.0
        for i in range(n):
            res += x[i]
        return res
    r0, r1, r2, r3, r4, r5, r6, r7 = x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7]
    i = 8
    end = n - n % 8
    while i < end:
        r0 += x[i]
        r1 += x[i + 1]
        r2 += x[i + 2]
        r3 += x[i + 3]
        r4 += x[i + 4]
        r5 += x[i + 5]
        r6 += x[i + 6]
        r7 += x[i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    for k in range(end, n):
        res += x[k]
    return res


@njit(cache=True, inline="always")
def _cost(q, mid, half, buf):
    """planning.bitrrt.joint_limit_cost: mean_i ((q_i - mid_i) / half_i)^2."""
    for j in range(q.shape[0]):
        v = (q[j] - mid[j]) / half[j]
        buf[j] = v * v
    return _row_sum(buf) / q.shape[0]


@njit(cache=True, inline="always")
def _nearest(nodes, n, q, buf):
    """(index, distance) of the node nearest q (Euclidean; the first of equals, as np.argmin)."""
    best_i, best_d = 0, math.inf
    for i in range(n):
        for j in range(q.shape[0]):
            v = nodes[i, j] - q[j]
            buf[j] = v * v
        d = math.sqrt(_row_sum(buf))
        if d < best_d:
            best_i, best_d = i, d
    return best_i, best_d


@njit(cache=True, inline="always")
def _transition(fstate, parent_cost, child_cost, cost_threshold, temp_factor):
    """BiTRRT.transition_test on fstate = [temperature, best cost, worst cost]."""
    if child_cost > cost_threshold:
        return False
    dc = child_cost - parent_cost
    if dc <= 0.0:
        return True
    if math.exp(-dc / max(fstate[0], 1e-300)) > 0.5:
        cost_range = fstate[2] - fstate[1]
        if cost_range > 1e-12:
            fstate[0] = max(fstate[0] * math.exp(-min(dc / (0.1 * cost_range), 700.0)), 1e-300)
        return True
    fstate[0] *= temp_factor
    return False


@njit(cache=True)
def grow(
    draws, nodes0, parent0, cost0, nodes1, parent1, cost1, fstate, istate, lower, span, mid, half, step,
    connect_range, max_iterations, temp_factor, cost_threshold, resolution, coarse_every,
    fk, geom, allowed, boxes, exact, no_att,
):  # fmt: skip
    """Run BiTRRT iterations, one per row of ``draws`` [K, dof] (uniform [0, 1) draws: the sample
    is lower + span * draw), until the trees connect (CONNECTED; istate[5], istate[6] = the nodes
    joined), the iteration cap is reached (CAPPED) or the draws run out (RUNNING)."""
    dof = lower.shape[0]
    buf = np.empty(dof)
    q_rand = np.empty(dof)
    q_new = np.empty(dof)
    for k in range(draws.shape[0]):
        if istate[0] >= max_iterations:
            return CAPPED
        istate[0] += 1
        a = istate[1]
        na, nb = istate[2 + a], istate[3 - a]
        nodes_a = nodes0 if a == 0 else nodes1
        nodes_b = nodes1 if a == 0 else nodes0
        cost_a = cost0 if a == 0 else cost1
        cost_b = cost1 if a == 0 else cost0
        parent_a = parent0 if a == 0 else parent1
        for j in range(dof):
            q_rand[j] = lower[j] + span[j] * draws[k, j]
        i_near, d = _nearest(nodes_a, na, q_rand, buf)
        if d < 1e-12:
            istate[1] = 1 - a
            continue
        scale = min(1.0, step / d)
        for j in range(dof):
            q_new[j] = nodes_a[i_near, j] + (q_rand[j] - nodes_a[i_near, j]) * scale
        c_new = _cost(q_new, mid, half, buf)
        if not _transition(fstate, cost_a[i_near], c_new, cost_threshold, temp_factor):
            istate[1] = 1 - a
            continue
        ok, n = edge_free(nodes_a[i_near], q_new, resolution, coarse_every, fk, geom, allowed, boxes, exact, no_att)
        istate[4] += n
        if not ok:
            istate[1] = 1 - a
            continue
        fstate[1] = min(fstate[1], c_new)
        fstate[2] = max(fstate[2], c_new)
        i_new = na
        nodes_a[i_new] = q_new
        parent_a[i_new] = i_near
        cost_a[i_new] = c_new
        istate[2 + a] = na + 1
        j_near, dj = _nearest(nodes_b, nb, q_new, buf)
        if dj <= connect_range and _transition(fstate, cost_b[j_near], c_new, cost_threshold, temp_factor):
            ok, n = edge_free(nodes_b[j_near], q_new, resolution, coarse_every, fk, geom, allowed, boxes, exact, no_att)
            istate[4] += n
            if ok:
                istate[5], istate[6] = i_new, j_near
                return CONNECTED
        istate[1] = 1 - a
    return RUNNING
