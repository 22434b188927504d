"""``grnfactory robots``: list the robots with joints, limits, base frame and home configuration."""

from __future__ import annotations

import json

import click

from grnfactory.cli.common import handle_errors, quiet_option


@click.command("robots")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object instead of a table.")
@click.argument("names", nargs=-1)
@quiet_option
@handle_errors
def command(as_json: bool, names: tuple[str, ...], quiet: bool) -> None:
    """List the robots (all, or NAMES): joints, limits, base frame, home configuration."""
    from grnfactory.robots import get_robot, robot_names

    chosen = list(names) or robot_names()
    robots = [get_robot(n) for n in chosen]
    if as_json:
        out = {
            r.name: {
                "description": r.description,
                "base_frame": r.base_frame,
                "joints": [
                    {"name": j, "lower": float(lo), "upper": float(up), "home": float(h)}
                    for j, lo, up, h in zip(r.joint_names, r.lower, r.upper, r.home)
                ],
                "tcp_link": r.gripper.tcp_link,
                "gripper_opening": r.gripper.opening,
                "scene_to_planning_frame": r.scene_to_planning_frame.tolist(),
            }
            for r in robots
        }
        click.echo(json.dumps(out, indent=1))
        return
    for r in robots:
        click.echo(f"{r.name}: {r.description}")
        click.echo(f"  base frame: {r.base_frame}   TCP on: {r.gripper.tcp_link}   dof: {r.dof}")
        click.echo(f"  {'joint':<24} {'lower':>8} {'upper':>8} {'home':>8}")
        for j, lo, up, h in zip(r.joint_names, r.lower, r.upper, r.home):
            click.echo(f"  {j:<24} {lo:8.4f} {up:8.4f} {h:8.4f}")
