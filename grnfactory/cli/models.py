"""``grnfactory models``: the trained checkpoints shipped as package data, usable by name."""

from __future__ import annotations

import json

import click

from grnfactory.cli.common import handle_errors


@click.command("models")
@click.option("--json", "as_json", is_flag=True, help="Print the index as JSON on stdout.")
@click.option("--quiet", "-q", is_flag=True, help="Names only, one per line.")
@handle_errors
def command(as_json: bool, quiet: bool) -> None:
    """List the shipped models: name, robot, model, training set, validation/test figures. Pass a name
    wherever a checkpoint is asked for (predict, eval, train --init)."""
    from grnfactory.learn.pretrained import HERE, shipped_models

    models = shipped_models()
    if as_json:
        click.echo(json.dumps({n: {**e, "path": str(HERE / e["file"])} for n, e in sorted(models.items())}, indent=2))
        return
    for name, e in sorted(models.items()):
        if quiet:
            click.echo(name)
            continue
        click.echo(f"{name:<18} {e.get('model', '?'):<5} robot {e.get('robot', '?'):<10} {e.get('description', '')}")
    if not models and not quiet:
        click.echo("no shipped models in this installation")
