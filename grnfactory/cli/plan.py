"""``grnfactory plan``: solve a seeded planning problem with the GRN planner (or the baseline)."""

from __future__ import annotations

import json
from pathlib import Path

import click

from grnfactory.cli.common import handle_errors, quiet_option


@click.command("plan")
@click.argument("checkpoints", nargs=-1)
@click.option("--problem", "family", required=True, help="Problem family: access, clutter, access-27.")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True, help="Problem instance.")
@click.option("--out", required=True, type=click.Path(dir_okay=False, path_type=Path), help="Plan JSON to write.")
@click.option("--png", type=click.Path(dir_okay=False, path_type=Path), default=None, help="Rollout picture.")
@click.option("--baseline", is_flag=True, help="Use the non-informed backtracking baseline (no checkpoint).")
@click.option("--budget", type=click.FloatRange(min=1), default=120.0, show_default=True, help="Time budget (s).")
@click.option(
    "--clock",
    type=click.Choice(["cpu", "wall"]),
    default="cpu",
    show_default=True,
    help="Budget and reported time in CPU seconds of this process, or wall seconds.",
)
@click.option("--t-f", type=click.FloatRange(0, 1), default=0.5, show_default=True, help="Feasibility threshold.")
@click.option("--t-go", type=click.FloatRange(0, 1), default=0.5, show_default=True, help="Obstruction threshold.")
@click.option("--json", "as_json", is_flag=True, help="Print a JSON summary instead of a line.")
@quiet_option
@handle_errors
def command(
    checkpoints: tuple[str, ...],
    family: str,
    seed: int,
    out: Path,
    png: Path | None,
    baseline: bool,
    budget: float,
    clock: str,
    t_f: float,
    t_go: float,
    as_json: bool,
    quiet: bool,  # accepted for the shared convention: plan draws no progress bar
) -> None:
    """Plan with GRN CHECKPOINTS (one per robot of the problem; PR2 problems need pr2_right and
    pr2_left ones); each a file or a shipped model's name (`grnfactory models`). Exit 1 with "no plan"
    when none was found; the plan file is written either way."""
    from grnfactory.learn.checkpoint import resolve_checkpoint
    from grnfactory.tamp.runner import run_plan

    d = run_plan(
        [resolve_checkpoint(c) for c in checkpoints],
        family,
        seed,
        out,
        png=png,
        baseline=baseline,
        budget_s=budget,
        clock=clock,
        t_f=t_f,
        t_go=t_go,
    )
    summary = {
        "problem": family,
        "seed": seed,
        "planner": d["planner"],
        "status": d["status"],
        "actions": len(d["steps"]) // 2,
        **d["stats"],
        "out": str(out),
    }
    if as_json:
        click.echo(json.dumps(summary))
    else:
        click.echo(
            f"{family} seed {seed} ({d['planner']}): {d['status']}, {summary['actions']} pick-place actions, "
            f"{d['stats']['time_s']:.1f} s, {d['stats']['grn_queries']} GRN queries, "
            f"{d['stats']['geometric_calls']} geometric-planner calls; wrote {out}" + (f" and {png}" if png else "")
        )
    if d["status"] != "solved":
        raise click.ClickException(f"no plan: {d.get('message') or 'none found'}")
