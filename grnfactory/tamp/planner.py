"""The GRN planner (paper Alg. 1, App. C.1) and the non-informed backtracking baseline.

**GRN planner.** One GRN query per robot on the initial state gives, per movable object O and grasp
type g, F_a(O), F_g(O), κ_g(O) and ρ_g(O, O'). :func:`alg1` builds a task plan recursively: if
max over robots F_a(O) > T_F, Move(O) with the robot of highest F_a (multi-arm rule); otherwise every
(robot, g) with κ_g ≥ T_F and no fixed neighbour with ρ_g > T_FIXED is a candidate, its movable
blockers are those with ρ_g > T_GO, ranked by ρ; each candidate is expanded into its complete
sub-plan (every blocker planned the same way) and the candidate whose sub-plan has the fewest moves
gives ``blockers' plans + Move(O, g)`` (ties: see :func:`alg1`). The plan is then executed and verified step by step with the
geometric planner (:class:`~grnfactory.tamp.geometry.GeometricPlanner`: the annotator's pick
pipeline, placement with the object attached, a carry motion plan). When a step fails, the labels
the geometric planner returned for that pick replace GRN's predictions of that object in that state
(an infeasible type with no movable obstructor is then proven unfreeable there), GRN is re-queried
if the state changed since its last query, and planning continues: bounded by ``max_queries`` GRN
queries, ``max_actions`` moves and ``budget_s``. When Alg. 1 finds no plan, the first object whose
verdict rests on a prediction is checked geometrically (its labels replace the prediction); with
every visited verdict geometric and still no plan, the answer is "no plan".

Deviation from the paper: two obstruction thresholds. T_GO (movable blockers to move) as in Alg. 1;
a FIXED neighbour rules a type out only above T_FIXED (default 0.9), because a support or wall that
obstructs some candidates of a type (e.g. the counter against vertically-closing side grasps) leaves
the others free, and Alg. 1's single threshold would then rule out nearly every side type.

**Baseline** (non-informed, in the style of Bouhsain et al. 2024): iterative-deepening backtracking
over which object to move next (seeded random order, any robot), every choice checked by the same
geometric planner and placement sampler; no learned guidance, no use of the labels' causes.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from grnfactory.errors import GrnFactoryError
from grnfactory.labels import GRASP_TYPES, ObjectAnnotation
from grnfactory.scene import Scene
from grnfactory.tamp.geometry import CallRecord, GeometricPlanner, Step
from grnfactory.tamp.problems import Problem


class PlanFailure(GrnFactoryError):
    """Raised by the CLI when no plan was found (exit 1)."""


@dataclass
class Verdict:
    """What the planner believes of one object for one robot: from GRN or from a geometric check."""

    p_action: float
    p_type: dict[str, float]
    p_ik: dict[str, float]
    rho: dict[str, dict[str, float]]  # grasp type -> neighbour -> ratio
    geometric: bool = False


@dataclass
class PlanResult:
    status: str  # "solved" | "no_plan"
    steps: list[Step] = field(default_factory=list)
    time_s: float = 0.0
    grn_queries: int = 0
    geometric_calls: int = 0
    message: str = ""
    calls: list[CallRecord] = field(default_factory=list)  # the geometric planner's per-call log
    trace: list[str] = field(default_factory=list)  # the planner's decisions, in order (debugging, bench)


def verdict_from_prediction(obj: dict[str, Any]) -> Verdict:
    g = obj["grasps"]
    return Verdict(
        float(obj["p_action"]),
        {t: float(g[t]["p_feasible"]) for t in GRASP_TYPES},
        {t: float(g[t].get("p_ik", 1.0)) for t in GRASP_TYPES},
        {t: {o["id"]: float(o["ratio"]) for o in g[t].get("obstructors", [])} for t in GRASP_TYPES},
    )


def verdict_from_labels(a: ObjectAnnotation) -> Verdict:
    if not a.types:  # an error row: nothing known, nothing to free in this state
        zero = dict.fromkeys(GRASP_TYPES, 0.0)
        return Verdict(0.0, zero, dict(zero), {g: {} for g in GRASP_TYPES}, geometric=True)
    return Verdict(
        1.0 if a.action_feasible else 0.0,
        {t.grasp_type: 1.0 if t.feasible else 0.0 for t in a.types},
        {t.grasp_type: 1.0 - t.no_ik_count / max(t.grasps_tried, 1) for t in a.types},
        {t.grasp_type: {o: c / max(t.grasps_tried, 1) for o, c in t.obstructors} for t in a.types},
        geometric=True,
    )


class GrnOracle:
    """GRN checkpoints, one per robot (a checkpoint's dataset robot must match)."""

    def __init__(self, checkpoints: dict[str, Path]):
        from grnfactory.learn.checkpoint import load_checkpoint

        self.models = {}
        for robot, path in checkpoints.items():
            model, _ = load_checkpoint(Path(path))
            self.models[robot] = model
        self.queries = 0

    def query(self, scene: Scene, robot: str) -> dict[str, Verdict]:
        """One GRN forward pass on ``scene`` for ``robot``: object id -> Verdict. Runs on one torch
        thread (restored after): a scene graph of tens of nodes is far too small to share, and
        measured on this 2-core machine 2 threads cost 0.33 CPU s per query against 0.02 s."""
        import torch

        from grnfactory.learn.predict import predict_scene

        self.queries += 1
        threads = torch.get_num_threads()
        torch.set_num_threads(1)
        try:
            pred = predict_scene(self.models[robot], scene, robot=robot, report_threshold=0.02)
        finally:
            torch.set_num_threads(threads)
        return {o["id"]: verdict_from_prediction(o) for o in pred["objects"]}


@dataclass(frozen=True)
class Move:
    object: str
    robot: str
    grasp_types: tuple[str, ...]


def alg1(
    target: str,
    verdicts: dict[str, dict[str, Verdict]],
    fixed: set[str],
    t_f: float,
    t_go: float,
    t_fixed: float,
    visited: list[str] | None = None,
    stack: frozenset[str] = frozenset(),
    memo: dict[str, list[Move] | None] | None = None,
) -> list[Move] | None:
    """Paper Alg. 1 over per-robot verdicts (robot -> object -> Verdict). ``visited`` collects the
    objects whose verdicts were read (in order). Returns the moves (blockers first) or None.

    Each candidate (robot, grasp type) of an object predicted infeasible is expanded into its
    complete sub-plan (its blockers freed recursively), and the candidate whose sub-plan has the
    fewest moves wins; ties go to the smaller largest fixed-object ratio, then the higher κ. A type
    predicted infeasible with no movable blocker above T_GO has nothing to free and is no candidate
    (unless its verdict is an exact label: see ``soft`` below). Each object's sub-plan is computed
    once per call (``memo``), so the search is linear in the objects, not exponential in the depth."""
    memo = {} if memo is None else memo
    if target in memo:
        return memo[target]
    if visited is not None and target not in visited:
        visited.append(target)
    robots = list(verdicts)
    best = max(robots, key=lambda r: verdicts[r][target].p_action)
    v = verdicts[best][target]
    if v.p_action > t_f:
        memo[target] = [Move(target, best, tuple(g for g in GRASP_TYPES if v.p_type[g] > t_f))]
        return memo[target]
    if target in stack:
        return None
    options = []
    for r in robots:
        vr = verdicts[r][target]
        for g in GRASP_TYPES:
            if vr.p_ik[g] < t_f:
                continue
            rho = vr.rho[g]
            fixed_max = max((ratio for o, ratio in rho.items() if o in fixed), default=0.0)
            if fixed_max > t_fixed:
                continue
            movable = sorted((o for o, ratio in rho.items() if o not in fixed and o != target and ratio > 0),
                             key=lambda o: (-rho[o], o))  # fmt: skip
            blockers = [o for o in movable if rho[o] > t_go]
            soft = False
            if not blockers:
                if not vr.geometric:
                    continue  # predicted infeasible and nothing movable to blame: nothing to free
                # labels are exact but marginal: no movable obstructor above T_GO, yet the type failed;
                # the smaller ones are moved, as many as can be (the verification decides), and the
                # type is proven unfreeable here when there is none at all
                if not movable:
                    continue
                blockers, soft = movable, True
            options.append((fixed_max, -vr.p_ik[g], robots.index(r), GRASP_TYPES.index(g), r, g, blockers, soft))
    plans = []
    for fixed_max, neg_ik, ri, gi, r, g, blockers, soft in options:
        sub: list[Move] = []
        freed = True
        for b in blockers:
            if any(m.object == b for m in sub):
                continue
            res = alg1(b, verdicts, fixed, t_f, t_go, t_fixed, visited, stack | {target}, memo)
            if res is None:
                freed = soft and bool(sub)
                break
            sub += [m for m in res if not any(m.object == s.object for s in sub)]
        if freed:
            plans.append(((len(sub), fixed_max, neg_ik, ri, gi), sub + [Move(target, r, (g,))]))
    memo[target] = min(plans, key=lambda p: p[0])[1] if plans else None
    return memo[target]


@dataclass
class Settings:
    """Planner settings, shared by the GRN planner and the baseline.

    t_f, t_go, t_fixed: Alg. 1 thresholds (module docstring); budget_s: time budget (s, on
    ``clock``); max_queries: GRN queries (per robot set); max_actions: moves; place_tries: placement
    poses tried per place (each one geometric-planner call); retries: extra checks of an object whose
    label is undecided; clock: ``cpu`` (this process's CPU seconds, all threads) or ``wall``.
    """

    t_f: float = 0.5
    t_go: float = 0.5
    t_fixed: float = 0.9
    budget_s: float = 120.0
    max_queries: int = 20
    max_actions: int = 40
    place_tries: int = 12
    retries: int = 1
    clock: str = "cpu"  # "cpu": budget and times in this process's CPU seconds; "wall": elapsed seconds

    def timer(self) -> Callable[[], float]:
        if self.clock not in ("cpu", "wall"):
            raise GrnFactoryError(f"clock must be cpu or wall, got {self.clock!r}")
        return time.process_time if self.clock == "cpu" else time.perf_counter


def _move(
    geo: GeometricPlanner,
    problem: Problem,
    state: Scene,
    oid: str,
    robot: str,
    rng: np.random.Generator,
) -> tuple[ObjectAnnotation, list[Step] | None, Scene]:
    """Pick ``oid`` and place it (the target into its goal regions), trying up to ``place_tries``
    placement poses of the shared sampler; (labels, steps or None, new state)."""
    a = geo.pick(state, robot, oid, rng)
    if not a.action_feasible or a.trajectory is None:
        return a, None, state
    pick = geo.pick_step(state, robot, a)
    regions = problem.goals if oid == problem.target else problem.regions
    res = geo.place(state, pick, regions, rng)
    if res is None:
        return a, None, state
    place, new = res
    return a, [pick, place], new


def grn_plan(problem: Problem, oracle: GrnOracle, settings: Settings | None = None, seed: int = 0) -> PlanResult:
    """Solve ``problem`` with the GRN planner (module docstring)."""
    s = settings or Settings()
    clock = s.timer()
    t0 = clock()
    rng = np.random.default_rng([17, seed])
    geo = GeometricPlanner(problem, s.place_tries)
    q0 = oracle.queries
    fixed = {o.id for o in problem.scene.fixed_objects}
    state = problem.scene
    steps: list[Step] = []
    preds = {r: oracle.query(state, r) for r in problem.robots}
    fresh = True  # preds were made on the current state
    labels: dict[tuple[str, str], ObjectAnnotation] = {}
    retries: dict[tuple[str, str], int] = {}
    tried_clear: set[tuple] = set()
    n_moves = 0
    trace: list[str] = []

    def result(status: str, msg: str = "") -> PlanResult:
        return PlanResult(status, steps if status == "solved" else [], clock() - t0,
                          oracle.queries - q0, geo.calls, msg, geo.log, trace)  # fmt: skip

    while clock() - t0 < s.budget_s and n_moves < s.max_actions:
        verdicts = {
            r: {
                o.id: verdict_from_labels(labels[(r, o.id)]) if (r, o.id) in labels else preds[r][o.id]
                for o in state.movable
            }
            for r in problem.robots
        }
        visited: list[str] = []
        moves = alg1(problem.target, verdicts, fixed, s.t_f, s.t_go, s.t_fixed, visited)
        trace.append(
            "alg1: "
            + ("none" if moves is None else " ".join(f"{m.object}/{m.robot}/{','.join(m.grasp_types)}" for m in moves))
        )
        if moves is None:
            if not fresh and oracle.queries - q0 < s.max_queries:
                preds, fresh = {r: oracle.query(state, r) for r in problem.robots}, True
                continue
            todo = [(r, o) for o in visited for r in problem.robots if (r, o) not in labels]
            # a label with undecided types (planner timeouts, or a pick whose place failed) is no
            # proof: such objects get one more geometric check in this state
            todo += [(r, o) for o in visited for r in problem.robots
                     if (r, o) in labels and _unproven(labels[(r, o)]) and retries.get((r, o), 0) < s.retries]  # fmt: skip
            if todo and todo[0] in labels:
                retries[todo[0]] = retries.get(todo[0], 0) + 1
            if not todo:
                # Alg. 1 is stuck on exact (marginal) labels: clear the pickable obstructor that
                # obstructs the visited objects most, then re-query (bounded by max_actions)
                step = _clear_one(geo, problem, state, labels, visited, fixed, tried_clear, rng)
                if step is None:
                    return result("no_plan", "every object the plan depends on was checked geometrically: no plan")
                steps += step[0]
                state, labels, retries, fresh = step[1], {}, {}, False
                n_moves += 1
                if oracle.queries - q0 < s.max_queries:
                    preds, fresh = {r: oracle.query(state, r) for r in problem.robots}, True
                continue
            r, o = todo[0]
            labels[(r, o)] = geo.pick(state, r, o, rng)
            continue
        for m in moves:
            robots = [m.robot] + [r for r in problem.robots if r != m.robot]
            done = False
            for r in robots:
                if (r, m.object) in labels and not labels[(r, m.object)].action_feasible:
                    continue
                a, new_steps, new_state = _move(geo, problem, state, m.object, r, rng)
                if new_steps is not None:
                    steps += new_steps
                    state, labels, retries, fresh, done = new_state, {}, {}, False, True
                    n_moves += 1
                    break
                labels[(r, m.object)] = a
                if a.action_feasible:
                    # picked but not placeable: treat as unpickable here (a label cannot say it)
                    labels[(r, m.object)] = _as_infeasible(a)
                if r == m.robot and len(robots) > 1 and verdicts[robots[1]][m.object].p_action <= s.t_f:
                    break  # the other arm is not predicted feasible: replan instead
            if not done:
                break
            if m.object == problem.target:
                return result("solved")
        else:
            continue
        if not fresh and oracle.queries - q0 < s.max_queries:
            preds, fresh = {r: oracle.query(state, r) for r in problem.robots}, True
    return result("no_plan", "budget spent")


def _clear_one(
    geo: GeometricPlanner,
    problem: Problem,
    state: Scene,
    labels: dict[tuple[str, str], ObjectAnnotation],
    visited: list[str],
    fixed: set[str],
    tried: set[tuple],
    rng: np.random.Generator,
) -> tuple[list[Step], Scene] | None:
    """Move the labelled-pickable object with the largest obstruction mass on the visited objects'
    labels (never the target; each (state, object) once); (steps, new state) or None."""
    mass: dict[str, float] = {}
    for (_r, o), a in labels.items():
        if o not in visited:
            continue
        for t in a.types:
            for ob, c in t.obstructors:
                if ob not in fixed and ob != problem.target:
                    mass[ob] = mass.get(ob, 0.0) + c / max(t.grasps_tried, 1)
    key = tuple(tuple(np.round(o.abs_pose.as_tuple(), 4).tolist()) for o in state.movable)
    for ob in sorted(mass, key=lambda o: (-mass[o], o)):
        for r in problem.robots:
            if (key, ob, r) in tried or ((r, ob) in labels and not labels[(r, ob)].action_feasible):
                continue
            tried.add((key, ob, r))
            a, st, new = _move(geo, problem, state, ob, r, rng)
            labels[(r, ob)] = a if st is not None or not a.action_feasible else _as_infeasible(a)
            if st is not None:
                return st, new
    return None


def _as_infeasible(a: ObjectAnnotation) -> ObjectAnnotation:
    """``a`` with every type undecided and no obstructors (a pick whose place failed: not a proof)."""
    from dataclasses import replace

    from grnfactory.labels import Outcome

    types = tuple(replace(t, outcomes={Outcome.PLANNER_TIMEOUT.value: t.grasps_tried}, obstructors=()) for t in a.types)
    return replace(a, types=types, trajectory=None)


def _unproven(a: ObjectAnnotation) -> bool:
    """True when some infeasible-looking type of ``a`` is undecided (no proof)."""
    return not a.action_feasible and any(t.undecided for t in a.types)


def baseline_plan(problem: Problem, settings: Settings | None = None, seed: int = 0, max_depth: int = 30) -> PlanResult:
    """Non-informed iterative-deepening backtracking (module docstring); same geometric planner."""
    s = settings or Settings()
    clock = s.timer()
    t0 = clock()
    rng = np.random.default_rng([29, seed])
    geo = GeometricPlanner(problem, s.place_tries)
    cache: dict[tuple[Any, str, str], tuple[ObjectAnnotation, list[Step] | None, Scene]] = {}

    def key(scene: Scene) -> tuple:
        return tuple(tuple(np.round(o.abs_pose.as_tuple(), 4).tolist()) for o in scene.movable)

    def out_of_time() -> bool:
        return clock() - t0 > s.budget_s

    def try_move(state: Scene, oid: str, r: str):
        k = (key(state), oid, r)
        if k not in cache:
            cache[k] = _move(geo, problem, state, oid, r, rng)
        return cache[k]

    def search(state: Scene, depth: int, moved: frozenset[str]) -> list[Step] | None:
        for r in problem.robots:
            if out_of_time():
                return None
            _, st, _ = try_move(state, problem.target, r)
            if st is not None:
                return st
        if depth == 0:
            return None
        others = [o.id for o in state.movable if o.id != problem.target and o.id not in moved]
        for i in rng.permutation(len(others)):
            for r in problem.robots:
                if out_of_time():
                    return None
                _, st, new = try_move(state, others[i], r)
                if st is None:
                    continue
                rest = search(new, depth - 1, moved | {others[i]})
                if rest is not None:
                    return st + rest
        return None

    for depth in range(max_depth + 1):
        found = search(problem.scene, depth, frozenset())
        if found is not None:
            return PlanResult("solved", found, clock() - t0, 0, geo.calls, "", geo.log)
        if out_of_time():
            break
    msg = "budget spent or search exhausted"
    return PlanResult("no_plan", [], clock() - t0, 0, geo.calls, msg, geo.log)
