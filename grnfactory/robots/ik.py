"""Inverse kinematics of the TCP: up to 8 distinct, in-limit, FK-verified solutions per pose.

Solvers: our own closed-form IK (numba, ``_ik_kernels``), with the redundancy ("free") parameters
given: Panda q7; PR2 (torso_lift, upper_arm_roll). For given free values each solver returns 8 raw
branches (Panda: 2 elbow q4 x 2 q6 x 2 sign(q2); PR2: 2 roots of the elbow quadratic x 2
sign(elbow) x 2 sign(wrist flex)); revolute values are shifted by 2 pi towards the limits. A raw
solution counts only if in limits (+- JOINT_LIMIT_TOL, then clipped onto them) and verified by our
own FK (position <= 1 mm, rotation <= 0.5 deg). The libraries geofikpy / pr2-ikfast are kept as
:func:`library_raw_solutions` (the old fixed-grid path, for the bench baseline and the tests that
check the closed forms against them).

Exhaustive search (:func:`solve_ik_batch`, the annotator's stage 2; a pure function of the target):

1. Reach proof: a target is rejected without search when the wrist point is provably out of reach
   (Panda: |p6 - p2| outside the range of the shoulder-wrist distance over q4's limits, for every
   q7; PR2: the wrist-centre distance from every shoulder position over pan x torso outside the
   range over the elbow's limits). Never rejects a reachable target (a necessary condition).
2. Coarse grid (:func:`free_parameters`: Panda 48 values of q7; PR2 6 x 16 of torso x roll).
3. Targets the grid leaves unsolved: adaptive refinement of the free-parameter cells (interval /
   rectangle between neighbouring samples), bisected ``REFINE_LEVELS`` = 7 (Panda) / 5 (PR2) times
   down to the resolution Panda dq7 = 0.96 mrad, PR2 d(torso) = 1.9 mm x d(roll) = 9.8 mrad. A cell is refined
   for a branch when (a) the branch exists at all corners and its joint-limit violation (max over
   limited joints of the distance outside [lower, upper]) at the best corner is <= 2 x the branch's
   joint variation across the corners + 1 rad per unit of free parameter x the cell size (the
   violation is continuous in the free parameters away from singularities), or (b) the branch
   exists at no corner but its domain margin (acos / discriminant argument, smooth in the free
   parameters) could reach 0 inside by the same rule, or (c) it exists at some corners only (a
   fold, where two sibling branches meet) and its violation there is within (a)'s bound plus the
   distance to its sibling branches. A target is solved as soon as one corner is. Branches whose
   domain argument is out of range by < CLAMP (2 %) are evaluated clamped (near a fold they can
   reach the target within the FK tolerances). Still unsolved: the 16 nearest misses (violation +
   domain overshoot < 0.05) are polished by damped least squares on our FK within the limits.
   Guarantee (stated resolution): a candidate is labelled no_ik only if no in-limit FK-verified
   solution exists at any sample of the search, every free-parameter cell in which a branch
   could reach the limits under the bounds above was bisected down to the resolution above, and
   the polish found nothing; a solution set narrower than one finest cell in the free parameters,
   away from every near miss, can be missed. The reach proof (1) is the only step that proves.
4. At most ``max_solutions`` distinct solutions (:func:`select_distinct`: greedy farthest-point
   order from the one nearest ``home``, each >= ``DISTINCT_DIST`` = 0.25 rad/m from those kept).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from grnfactory.planning.result import JOINT_LIMIT_TOL
from grnfactory.robots.quiet import quiet_stdout
from grnfactory.robots.robot import Robot

DISTINCT_DIST = 0.25
POS_TOL = 1e-3  # m
ROT_TOL = math.radians(0.5)  # rad
PANDA_Q7_SAMPLES = 48
PR2_TORSO_SAMPLES = 6
PR2_ROLL_SAMPLES = 16
PR2_BASE_LINK_Z = 0.051  # base_footprint -> base_link (pr2-ikfast's frame)
RANDOM_FREE_SAMPLES = 64  # extra uniform free-parameter draws when solve_ik gets an rng
#: bisections of the coarse free-parameter cells (the PR2's 2-D search: 4 children per cell)
REFINE_LEVELS = {"geofik": 7, "ikfast": 5}
#: refinement slack per unit of free parameter (rad per rad of q7/roll, rad per m of torso)
REFINE_SLOPE = {"geofik": (1.0,), "ikfast": (3.0, 1.0)}
N_BRANCHES = 8
MARGIN_FLOOR = 1e-3  # slack of the domain-margin rule (dimensionless)
#: targets the refinement leaves unsolved: the POLISH_SEEDS nearest misses (violation + domain
#: overshoot < POLISH_SCORE) are polished by damped least squares on our FK, in limits
POLISH_SCORE = 0.05
POLISH_SEEDS = 16
POLISH_SEED_GAP = 0.02  # rad or m: seeds are distinct on this grid
POLISH_ITERATIONS = 100
POLISH_DAMPING = 0.05  # (0.01 stalls near the workspace boundary, where these targets are)


@dataclass(frozen=True)
class _Geometry:
    kernel: Any
    consts: np.ndarray
    free_cols: tuple[int, ...]
    free_lo: np.ndarray
    free_hi: np.ndarray
    wrap: np.ndarray  # [dof] bool: revolute joints shifted by 2 pi towards the limits
    limited: np.ndarray  # [dof] bool: joints whose range is narrower than 2 pi (can violate limits)
    siblings: tuple[int, ...]  # branch-index xor masks of the branches meeting at a fold
    reach: tuple[float, ...]
    lo: np.ndarray
    hi: np.ndarray


def _kernels() -> Any:
    from grnfactory.robots import _ik_kernels

    return _ik_kernels


def _row(M: np.ndarray) -> list[float]:
    return [float(x) for x in np.asarray(M, dtype=np.float64).reshape(-1)]


def _tcp_to_last(robot: Robot) -> np.ndarray:
    """Inverse of the constant transform last planning frame -> TCP."""
    t = robot.tree
    i = t.link_index[robot.gripper.tcp_link]
    assert t.link_frame[i] == robot.dof - 1
    return np.linalg.inv(t.link_offset[i] @ robot.gripper.tcp_offset)


def _range_of(f, lo: float, hi: float) -> tuple[float, float]:
    x = np.linspace(lo, hi, 20001)
    y = f(x)
    return float(y.min()), float(y.max())


@functools.cache
def _geometry(robot: Robot) -> _Geometry:
    from grnfactory.robots import _ik_kernels as K

    t = robot.tree
    off = t.joint_offset
    lo, hi = np.asarray(robot.lower, np.float64), np.asarray(robot.upper, np.float64)
    types = [t.model.joints[j].type for j in robot.joint_names]
    wrap = np.array([ty != "prismatic" for ty in types])
    limited = (hi - lo) < 2 * math.pi - 1e-6
    tol = JOINT_LIMIT_TOL
    if robot.ik_backend == "geofik":
        # shoulder p2 = joint-2 origin; C0 + C1 cos q4 + C2 sin q4 = |p5 - p2|^2 from FK at 3 values
        p2 = off[0, :3, 3] + off[0, :3, :3] @ off[1, :3, 3]
        P3 = -off[2, :3, :3].T @ off[2, :3, 3]
        assert abs(P3[0]) < 1e-9 and abs(P3[1]) < 1e-9 and np.allclose(off[5, :3, 3], 0)

        def d2(q4: float) -> float:
            q = np.zeros((1, 7))
            q[0, 3] = q4
            p5 = t.frames(q)[0, 4, :3, 3]
            return float(np.sum((p5 - p2) ** 2))

        a, b, c = d2(0.0), d2(math.pi / 2), d2(math.pi)
        C0, C1, C2 = (a + c) / 2, (a - c) / 2, b - (a + c) / 2
        consts = np.array(
            _row(_tcp_to_last(robot))
            + _row(off[6, :3, 3])
            + _row(off[6, :3, :3])
            + _row(p2)
            + [C0, C1, C2]
            + _row(P3)
            + _row(off[3, :3, 3])
            + _row(off[3, :3, :3])
            + _row(off[4, :3, 3])
            + _row(off[4, :3, :3])
            + _row(off[5, :3, :3])
        )
        dmin2, dmax2 = _range_of(lambda x: C0 + C1 * np.cos(x) + C2 * np.sin(x), lo[3] - tol, hi[3] + tol)
        v = off[6, :3, :3].T @ off[6, :3, 3]
        reach: tuple[float, ...] = (
            math.sqrt(max(dmin2, 0.0)),
            math.sqrt(dmax2),
            float(np.hypot(v[0], v[1])),
            float(v[2]),
        )
        return _Geometry(K.panda_ik, consts, (6,), lo[[6]], hi[[6]], wrap, limited, (4, 2), reach, lo, hi)
    for k in range(robot.dof):
        assert np.allclose(off[k, :3, :3], np.eye(3))
    base = off[0, :3, 3] + off[1, :3, 3]
    a, L1, L2 = float(off[2, 0, 3]), float(off[4, 0, 3]), float(off[6, 0, 3])
    consts = np.array(_row(_tcp_to_last(robot)) + _row(base) + [a, L1, L2])
    dmin2, dmax2 = _range_of(lambda x: L1 * L1 + L2 * L2 + 2 * L1 * L2 * np.cos(x), lo[4] - tol, hi[4] + tol)
    reach2: tuple[float, ...] = (math.sqrt(max(dmin2, 0.0)), math.sqrt(dmax2), a, float(lo[0]), float(hi[0]))
    return _Geometry(K.pr2_ik, consts, (0, 3), lo[[0, 3]], hi[[0, 3]], wrap, limited, (4, 2), reach2, lo, hi)


def free_columns(robot: Robot) -> tuple[int, ...]:
    """Indices of the free (redundancy) parameters in the configuration: Panda (6,) = q7; PR2
    (0, 3) = (torso_lift, upper_arm_roll). ``free`` arrays have these columns, in this order."""
    return (6,) if robot.ik_backend == "geofik" else (0, 3)


def free_parameters(robot: Robot, rng: np.random.Generator | None = None, n_random: int = 0) -> np.ndarray:
    """Free-parameter samples [F, n_free] (columns :func:`free_columns`): the coarse grid (Panda:
    PANDA_Q7_SAMPLES values of q7; PR2: PR2_TORSO_SAMPLES x PR2_ROLL_SAMPLES values of (torso,
    upper_arm_roll)) over the joints' ranges, then ``n_random`` uniform draws from ``rng``."""
    if robot.ik_backend == "geofik":
        cols = [6]
        grid = np.linspace(robot.lower[6], robot.upper[6], PANDA_Q7_SAMPLES)[:, None]
    else:
        cols = [0, 3]
        t, u = np.meshgrid(
            np.linspace(robot.lower[0], robot.upper[0], PR2_TORSO_SAMPLES),
            np.linspace(robot.lower[3], robot.upper[3], PR2_ROLL_SAMPLES),
            indexing="ij",
        )
        grid = np.stack([t.ravel(), u.ravel()], axis=1)
    if rng is None or n_random <= 0:
        return grid
    lo, hi = np.asarray(robot.lower)[cols], np.asarray(robot.upper)[cols]
    return np.concatenate([grid, rng.uniform(lo, hi, size=(n_random, len(cols)))])


def _grid_shape(robot: Robot) -> tuple[int, ...]:
    return (PANDA_Q7_SAMPLES,) if robot.ik_backend == "geofik" else (PR2_TORSO_SAMPLES, PR2_ROLL_SAMPLES)


# --- raw branches -----------------------------------------------------------------------------------
def branches(
    robot: Robot, targets: np.ndarray, tidx: np.ndarray, free: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The 8 raw closed-form branches at P (target, free) pairs.

    targets [N,4,4] TCP poses; tidx [P] int index into targets; free [P, n_free].
    Returns q [P,8,dof] (NaN: branch absent; revolute joints shifted by 2 pi towards the limits),
    violation [P,8] (max distance outside the limits, rad or m; inf where absent) and margin [P,8]
    (>= 0 where the branch exists, else minus how far its domain argument is out of range).
    """
    g = _geometry(robot)
    P = len(tidx)
    q = np.empty((P, N_BRANCHES, robot.dof))
    m = np.empty((P, N_BRANCHES))
    if P:
        g.kernel(
            np.ascontiguousarray(targets, dtype=np.float64),
            np.ascontiguousarray(tidx, dtype=np.int64),
            np.ascontiguousarray(free, dtype=np.float64),
            g.consts,
            q,
            m,
        )
    v = np.empty((P, N_BRANCHES))
    _kernels().finish(q, m, g.lo, g.hi, g.wrap, g.limited, JOINT_LIMIT_TOL, v)
    return q, v, m


def _in_limit(robot: Robot, tidx: np.ndarray, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """In-limit (violation 0) raw branches clipped onto the limits: (q [K,dof], target index [K])."""
    pi, bi = np.nonzero(v == 0.0)
    return np.clip(q[pi, bi], robot.lower, robot.upper), tidx[pi]


def _fk_ok(robot: Robot, q: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """[K] bool: tcp_pose(q [K,dof]) matches targets [K,4,4] (POS_TOL, ROT_TOL); in one numba call
    (robots._dls_kernel.fk_within, the same FK and norms as :func:`_fk_ok_reference`)."""
    from grnfactory.annotate.motion import analytic_jacobian
    from grnfactory.robots._dls_kernel import fk_within

    if len(q) == 0:
        return np.zeros(0, dtype=bool)
    jac = analytic_jacobian(robot)
    if not jac.kernel:
        return _fk_ok_reference(robot, q, targets)
    out = np.empty(len(q), dtype=np.bool_)
    fk_within(
        np.ascontiguousarray(q, dtype=np.float64), np.ascontiguousarray(targets, dtype=np.float64), POS_TOL, ROT_TOL,
        jac.geom, out,
    )  # fmt: skip
    return out


def _fk_ok_reference(robot: Robot, q: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """:func:`_fk_ok` in numpy (robot.tcp_pose)."""
    if len(q) == 0:
        return np.zeros(0, dtype=bool)
    pos, rot = pose_misses(robot.tcp_pose(q), targets)
    return (pos <= POS_TOL) & (rot <= ROT_TOL)


def _verified(
    robot: Robot, targets: np.ndarray, tidx: np.ndarray, q: np.ndarray, v: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """In-limit raw branches, clipped onto the limits and FK-verified: (q [K,dof], target index [K])."""
    qs, ti = _in_limit(robot, tidx, q, v)
    ok = _fk_ok(robot, qs, targets[ti])
    return qs[ok], ti[ok]


def _split(q: np.ndarray, ti: np.ndarray, n: int, dof: int) -> list[np.ndarray]:
    order = np.argsort(ti, kind="stable")
    q, ti = q[order], ti[order]
    cuts = np.searchsorted(ti, np.arange(n + 1))
    return [q[cuts[i] : cuts[i + 1]].reshape(-1, dof) for i in range(n)]


def raw_solutions_batch(robot: Robot, targets: np.ndarray, free: np.ndarray) -> list[np.ndarray]:
    """All in-limit, FK-verified raw solutions per target (no distinct selection) at the same free
    samples for every target (FK evaluated where a domain argument was clamped, see the code). targets [N,4,4]; free [F, n_free] (columns :func:`free_columns`).
    Returns N arrays [k_i, dof], ordered by free sample then branch."""
    targets = np.asarray(targets, dtype=np.float64).reshape(-1, 4, 4)
    free = np.asarray(free, dtype=np.float64).reshape(-1, len(free_columns(robot)))
    n, f = len(targets), len(free)
    tidx = np.repeat(np.arange(n), f)
    q, v, m = branches(robot, targets, tidx, np.tile(free, (n, 1)))
    return _split(*_valid_rows(robot, targets, tidx, q, v, m), n, robot.dof)


def _valid_rows(
    robot: Robot, targets: np.ndarray, tidx: np.ndarray, q: np.ndarray, v: np.ndarray, m: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """In-limit raw branches clipped onto the limits, FK-checked where a domain argument was
    clamped (m < 0); the exact branches reach the target to ~1e-11 m by construction
    (test_closed_form_reproduces_fk_configurations). Returns (q [K,dof], target index [K])."""
    pi, bi = np.nonzero(v == 0.0)
    qs, ti = np.clip(q[pi, bi], robot.lower, robot.upper), tidx[pi]
    check = m[pi, bi] < 0.0
    ok = np.ones(len(qs), dtype=bool)
    ok[check] = _fk_ok(robot, qs[check], targets[ti[check]])
    return qs[ok], ti[ok]


def raw_solutions(robot: Robot, target: np.ndarray, free: np.ndarray | None = None) -> np.ndarray:
    """All in-limit, FK-verified solutions [K,dof] at the free-parameter samples ``free``
    [F, n_free] (default: the coarse grid of :func:`free_parameters`)."""
    free = free_parameters(robot) if free is None else free
    return raw_solutions_batch(robot, np.asarray(target, dtype=np.float64)[None], free)[0]


# --- reach proof --------------------------------------------------------------------------------------
def reach_excluded(robot: Robot, targets: np.ndarray) -> np.ndarray:
    """[N] bool: target [N,4,4] PROVABLY has no IK solution (its wrist point is out of the arm's
    reach for every value of the free parameters; see the module docstring). A necessary condition
    only: False says nothing."""
    g = _geometry(robot)
    targets = np.asarray(targets, dtype=np.float64).reshape(-1, 4, 4)
    F = targets @ _tcp_to_last(robot)
    p = F[:, :3, 3]
    # an FK-verified solution may miss the target by POS_TOL and ROT_TOL: the wrist point then
    # moves by <= POS_TOL + ROT_TOL x its distance from the TCP (< 0.5 m on both robots)
    eps = POS_TOL + ROT_TOL * 0.5
    if robot.ik_backend == "geofik":
        dmin, dmax, r, z = g.reach
        c = p - z * F[:, :3, 2]  # centre of the circle the wrist point p6 describes as q7 turns
        dc = np.linalg.norm(c - g.consts[28:31], axis=1)
        lo_d, hi_d = np.maximum(dc - r, 0.0), dc + r
    else:
        dmin, dmax, a, t0, t1 = g.reach
        b = g.consts[16:19]
        rho = np.hypot(p[:, 0] - b[0], p[:, 1] - b[1])
        hmin, hmax = np.abs(rho - a), rho + a
        z_lo, z_hi = p[:, 2] - (b[2] + t1), p[:, 2] - (b[2] + t0)
        vmin = np.where((z_lo <= 0) & (z_hi >= 0), 0.0, np.minimum(np.abs(z_lo), np.abs(z_hi)))
        vmax = np.maximum(np.abs(z_lo), np.abs(z_hi))
        lo_d, hi_d = np.hypot(hmin, vmin), np.hypot(hmax, vmax)
    return (lo_d > dmax + eps) | (hi_d < dmin - eps)


# --- adaptive refinement ------------------------------------------------------------------------------
def _cell_rule(robot: Robot, idx: np.ndarray, q: np.ndarray, v: np.ndarray, m: np.ndarray, h: float) -> np.ndarray:
    """[C] bool: refine cell c, whose corners are idx[c] [C, corners] into the evaluated points
    q [P,8,dof], v / m [P,8]; h: the cell size weighted by REFINE_SLOPE (rad). The rules (a), (b),
    (c) of the module docstring."""
    g = _geometry(robot)
    out = np.zeros(len(idx), dtype=np.bool_)
    sib = np.array(g.siblings, dtype=np.int64)
    _kernels().cell_rule(np.ascontiguousarray(idx), q, v, m, g.limited, sib, h, MARGIN_FLOOR, out)
    return out


def _refine(robot: Robot, targets: np.ndarray, todo: np.ndarray) -> list[np.ndarray]:
    """Adaptive search for the targets ``todo`` (indices): returns per todo target the verified
    solutions found (empty: none at the stated resolution)."""
    g = _geometry(robot)
    shape = np.array(_grid_shape(robot))
    nd = len(shape)
    key_ = "geofik" if robot.ik_backend == "geofik" else "ikfast"
    scale = 2 ** REFINE_LEVELS[key_]
    n_lat = (shape - 1) * scale  # lattice intervals per dimension
    slope = np.array(REFINE_SLOPE[key_])
    step = (g.free_hi - g.free_lo) / np.maximum(n_lat, 1)
    offs = np.array(np.meshgrid(*[[0, 1]] * nd, indexing="ij")).reshape(nd, -1).T  # [2^nd, nd]
    found: list[list[np.ndarray]] = [[] for _ in todo]
    solved = np.zeros(len(todo), dtype=bool)
    # level 0: every coarse cell of every todo target
    lower = np.array(np.meshgrid(*[np.arange(s - 1) for s in shape], indexing="ij")).reshape(nd, -1).T * scale
    ct = np.repeat(np.arange(len(todo)), len(lower))
    cl = np.tile(lower, (len(todo), 1))
    size = scale
    near_t: list[np.ndarray] = []
    near_s: list[np.ndarray] = []
    near_q: list[np.ndarray] = []
    while len(ct):
        corners = cl[:, None, :] + size * offs[None]  # [C, 2^nd, nd]
        # one int64 key per (target, lattice point): evaluate each point once per level
        flat = corners.reshape(-1, nd)
        key = np.repeat(ct, len(offs))
        for d in range(nd):
            key = key * (n_lat[d] + 1) + flat[:, d]
        uk, inv = np.unique(key, return_inverse=True)
        inv = inv.reshape(-1)
        pts = np.empty((len(uk), nd), dtype=np.int64)
        rest = uk.copy()
        for d in range(nd - 1, -1, -1):
            pts[:, d] = rest % (n_lat[d] + 1)
            rest //= n_lat[d] + 1
        free = g.free_lo + pts * step
        q, v, m = branches(robot, targets, todo[rest], free)
        qs, ti = _verified(robot, targets[todo], rest, q, v)  # rest: index into todo
        # nearest misses (small violation, or a clamped domain argument) seed the final polish
        score = v + np.maximum(-m, 0.0)
        pi, bi = np.nonzero(score < POLISH_SCORE)
        near_t.append(rest[pi])
        near_s.append(score[pi, bi])
        near_q.append(q[pi, bi])
        for i in np.unique(ti):
            found[i].append(qs[ti == i])
            solved[i] = True
        if size == 1:
            break
        keep = ~solved[ct]
        h = float(np.sum(size * step * slope))
        refine = keep & _cell_rule(robot, inv.reshape(len(ct), len(offs)), q, v, m, h)
        ct, cl = ct[refine], cl[refine]
        size //= 2
        # children: 2^nd per cell
        ct = np.repeat(ct, len(offs))
        cl = (cl[:, None, :] + size * offs[None]).reshape(-1, nd)
    if not solved.all() and near_t:
        nt, ns, nq = np.concatenate(near_t), np.concatenate(near_s), np.concatenate(near_q)
        # distinct seeds only (sibling branches coincide where a clamped argument merges them)
        _, first = np.unique(
            np.concatenate([nt[:, None], np.round(nq / POLISH_SEED_GAP)], axis=1), axis=0, return_index=True
        )
        nt, ns, nq = nt[first], ns[first], nq[first]
        order = np.lexsort((ns, nt))  # per target, best score first (deterministic)
        nt, nq = nt[order], nq[order]
        first_of = np.searchsorted(nt, np.arange(len(todo)))
        rank = np.arange(len(nt)) - first_of[nt]
        sel = (rank < POLISH_SEEDS) & ~solved[nt]
        if sel.any():
            qp, ok = _polish(robot, targets[todo[nt[sel]]], nq[sel], nt[sel])
            for i in np.unique(nt[sel][ok]):
                found[i].append(qp[ok][nt[sel][ok] == i])
    return [np.concatenate(f) if f else np.zeros((0, robot.dof)) for f in found]


#: polish iterations between two FK verifications (a verified seed stops its target's seeds)
POLISH_CHECK_EVERY = 10
POLISH_MAX_STEP = 0.1  # rad or m per joint and iteration


def _polish(robot: Robot, targets: np.ndarray, q0: np.ndarray, owner: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Damped least squares on our FK from seeds q0 [K,dof] (clipped into the limits) towards
    targets [K,4,4], staying in the limits; deterministic. The seeds of a target (same ``owner``
    [K]) stop once one of them is verified. Returns (q [K,dof], FK-verified [K]). The iterations
    run in numba (robots._dls_kernel.polish_steps, equal to :func:`_polish_reference` to rounding)."""
    from grnfactory.annotate.motion import analytic_jacobian
    from grnfactory.robots._dls_kernel import polish_steps

    jac = analytic_jacobian(robot)
    if not jac.kernel:
        return _polish_reference(robot, targets, q0, owner)
    lo, hi = np.asarray(robot.lower, dtype=np.float64), np.asarray(robot.upper, dtype=np.float64)
    q = np.ascontiguousarray(np.clip(q0, lo, hi), dtype=np.float64)
    tg = np.ascontiguousarray(targets, dtype=np.float64)
    ok = np.zeros(len(q), dtype=bool)
    live = np.arange(len(q))
    done = 0
    while done < POLISH_ITERATIONS and len(live):
        n = min(POLISH_CHECK_EVERY - done % POLISH_CHECK_EVERY, POLISH_ITERATIONS - done)
        polish_steps(q, tg, live, n, POLISH_DAMPING, POLISH_MAX_STEP, lo, hi, jac.geom)
        done += n
        ok[live] = _fk_ok(robot, q[live], targets[live])
        live = live[~np.isin(owner[live], owner[ok])]
    return q, ok


def _polish_reference(
    robot: Robot, targets: np.ndarray, q0: np.ndarray, owner: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_polish` in numpy (the kernel's reference)."""
    from grnfactory.annotate.motion import analytic_jacobian, pose_error

    jac = analytic_jacobian(robot)
    q = np.clip(q0, robot.lower, robot.upper)
    ok = np.zeros(len(q), dtype=bool)
    live = np.arange(len(q))  # seeds still iterating: a verified seed stops (deterministic)
    eye = np.eye(6)[None]
    for it in range(POLISH_ITERATIONS):
        pose, j = jac(q[live])
        err = pose_error(targets[live], pose)
        jjt = j @ np.swapaxes(j, 1, 2) + POLISH_DAMPING**2 * eye
        dq = np.einsum("mji,mj->mi", j, np.linalg.solve(jjt, err[..., None])[..., 0])
        q[live] = np.clip(q[live] + np.clip(dq, -POLISH_MAX_STEP, POLISH_MAX_STEP), robot.lower, robot.upper)
        if it % POLISH_CHECK_EVERY == POLISH_CHECK_EVERY - 1 or it == POLISH_ITERATIONS - 1:
            ok[live] = _fk_ok(robot, q[live], targets[live])
            live = live[~np.isin(owner[live], owner[ok])]
            if len(live) == 0:
                break
    return q, ok


# --- solutions ------------------------------------------------------------------------------------------
def rotation_angle(Ra: np.ndarray, Rb: np.ndarray) -> np.ndarray:
    """Angle (rad) of Ra^T Rb for batches [...,3,3]."""
    tr = np.einsum("...ij,...ij->...", Ra, Rb)
    return np.arccos(np.clip((tr - 1.0) / 2.0, -1.0, 1.0))


def pose_misses(T: np.ndarray, targets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(position distance (m) [K], rotation angle (rad) [K]) of poses T [K,4,4] from targets
    [K,4,4] or one target [4,4]: the norms of every FK check here and of the straight search."""
    targets = np.broadcast_to(targets, T.shape)
    return np.linalg.norm(T[:, :3, 3] - targets[:, :3, 3], axis=1), rotation_angle(T[:, :3, :3], targets[:, :3, :3])


def verify_solutions(robot: Robot, q: np.ndarray, target: np.ndarray) -> np.ndarray:
    """[K] bool: FK of each q [K,dof] matches target [4,4] within POS_TOL / ROT_TOL and in limits."""
    if len(q) == 0:
        return np.zeros(0, dtype=bool)
    pos, rot = pose_misses(robot.tcp_pose(q), target)
    return (pos <= POS_TOL) & (rot <= ROT_TOL) & robot.in_limits(q)


def _distinct_index(q: np.ndarray, reference: np.ndarray, max_solutions: int, min_dist: float) -> list[int]:
    out = np.zeros(max(max_solutions, 0), dtype=np.int64)
    n = _kernels().distinct_index(
        np.ascontiguousarray(q, dtype=np.float64),
        np.ascontiguousarray(reference, dtype=np.float64),
        int(max_solutions),
        float(min_dist),
        out,
    )
    return out[:n].tolist()


def select_distinct(
    q: np.ndarray, reference: np.ndarray, max_solutions: int, min_dist: float = DISTINCT_DIST
) -> np.ndarray:
    """Greedy farthest-point subset of q [K,dof]: first the one nearest ``reference``, then the one
    farthest from the kept set, while that distance >= min_dist; at most max_solutions rows."""
    return q[_distinct_index(q, reference, max_solutions, min_dist)]


def _select_verified(robot: Robot, pool: np.ndarray, target: np.ndarray, max_solutions: int) -> np.ndarray:
    """select_distinct over the FK-verified members of ``pool`` (in-limit raw solutions), verifying
    only the selected ones: a failing one is dropped from the pool and the selection redone (the
    closed forms are exact to ~1e-11 m, so in practice one FK batch of <= 8 rows per target)."""
    while len(pool):
        keep = _distinct_index(pool, robot.home, max_solutions, DISTINCT_DIST)
        ok = _fk_ok(robot, pool[keep], np.repeat(target[None], len(keep), axis=0))
        if ok.all():
            return pool[keep]
        pool = np.delete(pool, np.asarray(keep)[~ok], axis=0)
    return pool


def solve_ik_batch(
    robot: Robot,
    targets: np.ndarray,
    max_solutions: int = 8,
    rng: np.random.Generator | None = None,
    n_random: int = RANDOM_FREE_SAMPLES,
) -> list[np.ndarray]:
    """Up to ``max_solutions`` distinct solutions [k_i, dof] of tcp_pose(q) == T_i for each of
    targets [N,4,4], by the exhaustive search of the module docstring (k_i = 0: no solution at the
    stated resolution; reach-proven ones are not searched). rng None (the annotator): a pure
    function of each target. rng given: ``n_random`` uniform free-parameter draws are added to the
    coarse grid (the same draws for every target)."""
    targets = np.asarray(targets, dtype=np.float64).reshape(-1, 4, 4)
    n = len(targets)
    out = [np.zeros((0, robot.dof)) for _ in range(n)]
    live = np.flatnonzero(~reach_excluded(robot, targets))
    if len(live) == 0:
        return out
    free = free_parameters(robot, rng, n_random)
    tidx = np.repeat(live, len(free))
    q, v, m = branches(robot, targets, tidx, np.tile(free, (len(live), 1)))
    pools = _split(*_valid_rows(robot, targets, tidx, q, v, m), n, robot.dof)
    # select per target, then ONE FK batch over every selected row; a target with a failing row
    # (never seen: the closed forms are exact) is redone by _select_verified
    sel = {int(i): _distinct_index(pools[i], robot.home, max_solutions, DISTINCT_DIST) for i in live}
    rows = [pools[i][k] for i, k in sel.items()]
    owner = np.concatenate([np.full(len(k), i) for i, k in sel.items()]).astype(np.int64)
    ok = _fk_ok(robot, np.concatenate(rows), targets[owner]) if len(owner) else np.zeros(0, dtype=bool)
    bad = set(owner[~ok].tolist())
    for i, r in zip(sel, rows, strict=True):
        out[i] = _select_verified(robot, pools[i], targets[i], max_solutions) if i in bad else r
    todo = np.array([i for i in live if len(out[i]) == 0], dtype=np.int64)
    if len(todo):
        for i, s in zip(todo, _refine(robot, targets, todo), strict=True):
            out[i] = select_distinct(s, robot.home, max_solutions)
    return out


def solve_ik(
    robot: Robot,
    target: np.ndarray,
    max_solutions: int = 8,
    rng: np.random.Generator | None = None,
    n_random: int = RANDOM_FREE_SAMPLES,
) -> np.ndarray:
    """:func:`solve_ik_batch` for one target [4,4]: up to ``max_solutions`` distinct solutions
    [k, dof] (rng: see there)."""
    return solve_ik_batch(robot, np.asarray(target, dtype=np.float64)[None], max_solutions, rng, n_random)[0]


# --- the libraries (old fixed-grid path) --------------------------------------------------------------
def _wrap_into_limits(robot: Robot, q: np.ndarray) -> np.ndarray:
    """Shift revolute joints by multiples of 2 pi into [lower, lower + 2 pi)."""
    q = q.copy()
    for k, jn in enumerate(robot.joint_names):
        if robot.tree.model.joints[jn].type == "prismatic":
            continue
        q[:, k] = robot.lower[k] + np.mod(q[:, k] - robot.lower[k], 2 * math.pi)
    return q


def library_raw_solutions(robot: Robot, target: np.ndarray, free: np.ndarray | None = None) -> np.ndarray:
    """In-limit, FK-verified solutions [K,dof] of the analytic LIBRARIES (geofikpy's franka_ik_q7 /
    pr2-ikfast) at the free samples ``free`` (default: the coarse grid). geofik's "E" is 1.6 mm
    short of our TCP (target shifted by Tz(-0.0016)); pr2-ikfast solves the tool frame in base_link
    (0.051 m above base_footprint)."""
    target = np.asarray(target, dtype=np.float64)
    free = free_parameters(robot) if free is None else free
    out: list[Any] = []
    with quiet_stdout():
        if robot.ik_backend == "geofik":
            import geofikpy

            r = (target[:3, 3] - 0.0016 * target[:3, 2]).tolist()
            R = target[:3, :3].reshape(-1).tolist()
            for (q7,) in free:
                sols, k = geofikpy.franka_ik_q7(r, R, float(q7))
                out.extend(sols[:k])
        else:
            if robot.ik_arm == "right":
                from pr2_ikfast.ikRight import rightIK as solve
            else:
                from pr2_ikfast.ikLeft import leftIK as solve
            T_tool = target @ np.linalg.inv(robot.gripper.tcp_offset)
            pos = [float(T_tool[0, 3]), float(T_tool[1, 3]), float(T_tool[2, 3]) - PR2_BASE_LINK_Z]
            rot = T_tool[:3, :3].tolist()
            for t, u in free:
                out.extend(solve(rot, pos, [float(t), float(u)]) or [])
    a = np.asarray(out, dtype=np.float64).reshape(-1, robot.dof)
    a = _wrap_into_limits(robot, a[np.all(np.isfinite(a), axis=1)])
    a = np.clip(a[robot.in_limits(a)], robot.lower, robot.upper)
    return a[verify_solutions(robot, a, target)]


def solve_ik_library(robot: Robot, target: np.ndarray, max_solutions: int = 8) -> np.ndarray:
    """The old annotator path: the libraries on the fixed coarse grid, distinct selection."""
    return select_distinct(library_raw_solutions(robot, target), robot.home, max_solutions)
