"""``grnfactory eval``: score checkpoints side by side (paper Table 1/3 format)."""

from __future__ import annotations

from pathlib import Path

import click

from grnfactory.cli.common import handle_errors, quiet_option, robot_option, write_text_or_stdout


@click.command("eval")
@click.argument("paths", nargs=-1, required=True)
@click.option("--split", default="test", show_default=True, help="Split to evaluate (any split or OOD set directory).")
@robot_option(required=False, help="Labels to score against (default: the robot the checkpoints were trained for).")
@click.option(
    "--markdown",
    "markdown",
    type=click.Path(dir_okay=False, allow_dash=True, path_type=Path),
    default=None,
    help="Also write the table as Markdown ('-': stdout, the text table then goes to stderr).",
)
@click.option(
    "--json",
    "json_out",
    type=click.Path(dir_okay=False, allow_dash=True, path_type=Path),
    default=None,
    help="Also write all metrics as JSON ('-': stdout, the text table then goes to stderr).",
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
@quiet_option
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
    import tempfile

    from grnfactory.learn.graph import Noise
    from grnfactory.learn.runner import eval_command

    if len(paths) < 2:
        raise click.UsageError("give at least one checkpoint and then the dataset directory")
    to_stdout = [p for p in (markdown, json_out) if p is not None and str(p) == "-"]
    if len(to_stdout) > 1:
        raise click.UsageError("only one of --markdown and --json can be '-' (stdout)")
    with tempfile.TemporaryDirectory(prefix="grnfactory-eval-") as tmp:
        # eval_command writes files; a '-' is written to a private temporary file, then copied to stdout
        md = Path(tmp) / "table.md" if markdown is not None and str(markdown) == "-" else markdown
        js = Path(tmp) / "metrics.json" if json_out is not None and str(json_out) == "-" else json_out
        table = eval_command(
            list(paths[:-1]),
            Path(paths[-1]),
            split=split,
            robot=robot,
            markdown=md,
            json_out=js,
            batch_size=batch_size,
            device=device,
            progress=not quiet,
            noise=Noise.parse(noise, noise_seed) if noise is not None else None,
        )
        click.echo(table, nl=False, err=bool(to_stdout))
        for given, written in ((markdown, md), (json_out, js)):
            if given is not None and str(given) == "-" and written is not None:
                write_text_or_stdout("-", written.read_text(encoding="utf-8"))
