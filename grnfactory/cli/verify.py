"""``grnfactory verify DIR --robot R``: independent re-check of stored labels and trajectories."""

from __future__ import annotations

from pathlib import Path

import click

from grnfactory.cli.common import emit, handle_errors, json_option, quiet_option, robot_option, seed_param


@click.command("verify")
@click.argument("directory", type=click.Path(exists=True, file_okay=False, path_type=Path))
@robot_option()
@click.option("--sample", type=click.IntRange(min=1), default=None, help="Verify a seeded random sample of N objects.")
@seed_param(default=0, help="Seed of the sample.")
@quiet_option
@json_option
@handle_errors
def command(directory: Path, robot: str, sample: int | None, seed: int, quiet: bool, as_json: bool) -> None:
    """Replay feasible trajectories with the exact checker, re-check IK and stage-1 obstructors.

    Prints each disagreement; exits 1 if there is any. Example: grnfactory verify out/demo -r panda --sample 50
    """
    from grnfactory.annotate.verify import verify_labels

    n, found = verify_labels(directory, robot, sample=sample, seed=seed, progress=not quiet)
    if as_json:
        emit({"robot": robot, "checked": n, "disagreements": [str(d) for d in found]}, "", True)
    else:
        for d in found:
            click.echo(str(d))
    if found:
        raise click.ClickException(f"{len(found)} disagreement(s) in {n} objects checked")
    if not as_json:
        click.echo(f"verified {n} objects: no disagreement")
