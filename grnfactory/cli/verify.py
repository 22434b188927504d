"""``grnfactory verify DIR --robot R``: independent re-check of stored labels and trajectories."""

from __future__ import annotations

from pathlib import Path

import click

from grnfactory.cli.common import handle_errors


@click.command("verify")
@click.argument("directory", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--robot", "-r", type=click.Choice(("panda", "pr2_right", "pr2_left")), required=True)
@click.option("--sample", type=click.IntRange(min=1), default=None, help="Verify a seeded random sample of N objects.")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the sample.")
@click.option("--quiet", "-q", is_flag=True, help="No progress bar.")
@handle_errors
def command(directory: Path, robot: str, sample: int | None, seed: int, quiet: bool) -> None:
    """Replay feasible trajectories with the exact checker, re-check IK and stage-1 obstructors.

    Prints each disagreement; exits 1 if there is any. Example: grnfactory verify out/demo -r panda --sample 50
    """
    from grnfactory.annotate.verify import verify_labels

    n, found = verify_labels(directory, robot, sample=sample, seed=seed, progress=not quiet)
    for d in found:
        click.echo(str(d))
    if found:
        raise click.ClickException(f"{len(found)} disagreement(s) in {n} objects checked")
    click.echo(f"verified {n} objects: no disagreement")
