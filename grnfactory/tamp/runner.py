"""Library side of ``grnfactory plan``: checkpoints -> robots, solve, re-verify, write plan and picture."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from grnfactory.errors import GrnFactoryError
from grnfactory.tamp.problems import Problem, make_problem


def checkpoints_by_robot(paths: list[Path], problem: Problem) -> dict[str, Path]:
    """Map each robot of ``problem`` to the checkpoint trained on its labels (from the checkpoint's
    dataset robot); a robot without one is an error."""
    from grnfactory.learn.checkpoint import read_checkpoint

    found: dict[str, Path] = {}
    for p in paths:
        robot = (read_checkpoint(Path(p)).get("dataset") or {}).get("robot")
        if robot:
            found.setdefault(str(robot), Path(p))
    missing = [r for r in problem.robots if r not in found]
    if missing:
        have = ", ".join(f"{p} ({r})" for r, p in found.items()) or "none"
        raise GrnFactoryError(f"no checkpoint for robot(s) {', '.join(missing)}; given: {have}")
    return {r: found[r] for r in problem.robots}


def run_plan(
    checkpoints: list[Path],
    family: str,
    seed: int,
    out: Path,
    *,
    png: Path | None = None,
    baseline: bool = False,
    budget_s: float = 120.0,
    clock: str = "cpu",
    t_f: float = 0.5,
    t_go: float = 0.5,
    problem: Problem | None = None,
) -> dict[str, Any]:
    """Solve, re-verify the plan (exact replay; a plan that fails it is not returned) and write it."""
    from grnfactory.tamp.planfile import draw_rollout, plan_to_dict, write_plan
    from grnfactory.tamp.planner import GrnOracle, Settings, baseline_plan, grn_plan
    from grnfactory.tamp.replay import replay_plan

    if family == "handover":
        raise GrnFactoryError("handover is a query, not a plan: use bench/planner.py or grnfactory.tamp.handover")
    problem = problem or make_problem(family, seed)
    settings = Settings(t_f=t_f, t_go=t_go, budget_s=budget_s, clock=clock)
    if baseline:
        result = baseline_plan(problem, settings, seed=seed)
    else:
        result = grn_plan(problem, GrnOracle(checkpoints_by_robot(checkpoints, problem)), settings, seed=seed)
    problems = replay_plan(problem, result.steps) if result.status == "solved" else []
    if problems:  # never hand out a plan the exact replay rejects
        result.status, result.message, result.steps = "no_plan", "plan failed the exact replay: " + problems[0], []
    d = plan_to_dict(problem, result, "baseline" if baseline else "grn",
                     {"thresholds": {"t_f": t_f, "t_go": t_go, "t_fixed": settings.t_fixed}, "clock": clock})  # fmt: skip
    write_plan(d, out)
    if png is not None:
        draw_rollout(problem, result.steps, png, f"{family} seed {seed}: {d['planner']} planner, {result.status}")
    return d
