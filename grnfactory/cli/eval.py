"""``grnfactory eval``: score checkpoints side by side (paper Table 1/3 format)."""

from __future__ import annotations

from pathlib import Path

import click

from grnfactory.cli.common import handle_errors


@click.command("eval")
@click.argument("paths", nargs=-1, required=True)
@click.option("--split", default="test", show_default=True, help="Split to evaluate (any split or OOD set directory).")
@click.option(
    "--robot", default=None, help="Labels to score against (default: the robot the checkpoints were trained for)."
)
@click.option(
    "--markdown",
    "markdown",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Also write the table as Markdown.",
)
@click.option(
    "--json",
    "json_out",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Also write all metrics as JSON.",
)
@click.option(
    "--batch-size", type=click.IntRange(min=1), default=256, show_default=True, help="Scenes per forward pass."
)
@click.option(
    "--noise",
    default=None,
    metavar="DIM_STD,ANGLE_STD",
    help="Test-time Gaussian noise (paper Table 7): std in metres on dimensions and positions, in degrees on yaw, e.g. 0.01,1.",
)
@click.option(
    "--noise-seed", type=click.IntRange(min=0), default=0, show_default=True, help="Seed of the --noise draws."
)
@click.option("--device", default="cpu", show_default=True)
@click.option("--quiet", is_flag=True, help="No progress bars.")
@handle_errors
def command(
    paths: tuple[str, ...],
    split: str,
    robot: str | None,
    markdown: Path | None,
    json_out: Path | None,
    batch_size: int,
    noise: str | None,
    noise_seed: int,
    device: str,
    quiet: bool,
) -> None:
    """Evaluate CKPT... on DATASET: grnfactory eval CKPT [CKPT...] DATASET. A CKPT is a file or a
    shipped model's name (see `grnfactory models`)."""
    from grnfactory.learn.graph import Noise
    from grnfactory.learn.runner import eval_command

    if len(paths) < 2:
        raise click.UsageError("give at least one checkpoint and then the dataset directory")
    table = eval_command(
        list(paths[:-1]),
        Path(paths[-1]),
        split=split,
        robot=robot,
        markdown=markdown,
        json_out=json_out,
        batch_size=batch_size,
        device=device,
        progress=not quiet,
        noise=Noise.parse(noise, noise_seed) if noise is not None else None,
    )
    click.echo(table, nl=False)
