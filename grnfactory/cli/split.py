"""``grnfactory split``: re-split a dataset into train/val/test."""

from __future__ import annotations

from pathlib import Path

import click

from grnfactory.cli.common import handle_errors


@click.command("split")
@click.argument("directory", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--out", required=True, type=click.Path(file_okay=False, path_type=Path), help="New dataset directory.")
@click.option("--fractions", default="0.7,0.1,0.2", show_default=True, help="train,val,test fractions (sum 1).")
@click.option("--seed", type=int, required=True, help="Seed of the random assignment.")
@click.option("--shard-size", type=click.IntRange(min=1), default=1000, show_default=True, help="Scenes per shard.")
@handle_errors
def command(directory: Path, out: Path, fractions: str, seed: int, shard_size: int) -> None:
    """Pool every scene of DIRECTORY and split it anew into OUT (labels follow their scenes).

    Example: grnfactory split data/p4 --out data/p4-resplit --fractions 0.7,0.1,0.2 --seed 0
    """
    from grnfactory.toolkit.merge_split import parse_fractions, split_dataset

    counts = split_dataset(directory, out, parse_fractions(fractions), seed, shard_size, show_progress=True)
    click.echo(f"split {directory} into {out}: " + ", ".join(f"{s} {n}" for s, n in counts.items()) + " scenes")
