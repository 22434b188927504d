"""``grnfactory recipes``: the built-in recipes, one line each."""

from __future__ import annotations

import click

from grnfactory.cli.common import handle_errors, quiet_option


@click.command("recipes")
@quiet_option
@handle_errors
def command(quiet: bool) -> None:
    """List the built-in recipes, one line each: name, robot, counts, split sizes.

    Example: grnfactory recipes
    """
    from grnfactory.recipes import list_recipes

    for r in list_recipes():
        st, ob = r.structures, r.obstacles
        splits = "/".join(f"{s} {spec.scenes}" for s, spec in r.splits.items())
        click.echo(
            f"{r.name:<17} robot={r.robot:<10} movable={r.movable.count:<3} structures={st.min}-{st.max} "
            f"obstacles={ob.min}-{ob.max} splits: {splits}"
        )
