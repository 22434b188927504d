"""``grnfactory split``: re-split a dataset into train/val/test."""

from __future__ import annotations

from pathlib import Path

import click

from grnfactory.cli.common import emit, handle_errors, json_option, quiet_option, seed_param


@click.command("split")
@click.argument("directory", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--out", required=True, type=click.Path(file_okay=False, path_type=Path), help="New dataset directory.")
@click.option("--fractions", default="0.7,0.1,0.2", show_default=True, help="train,val,test fractions (sum 1).")
@seed_param(required=True, help="Seed of the random assignment, an integer in [0, 2**63-1].")
@click.option("--shard-size", type=click.IntRange(min=1), default=1000, show_default=True, help="Scenes per shard.")
@quiet_option
@json_option
@handle_errors
def command(directory: Path, out: Path, fractions: str, seed: int, shard_size: int, quiet: bool, as_json: bool) -> None:
    """Pool every scene of DIRECTORY and split it anew into OUT (labels follow their scenes).

    Example: grnfactory split data/p4 --out data/p4-resplit --fractions 0.7,0.1,0.2 --seed 0
    """
    from grnfactory.toolkit.merge_split import parse_fractions, split_dataset

    counts = split_dataset(directory, out, parse_fractions(fractions), seed, shard_size, show_progress=not quiet)
    text = f"split {directory} into {out}: " + ", ".join(f"{s} {n}" for s, n in counts.items()) + " scenes"
    emit({"source": str(directory), "out": str(out), "per_split": counts}, text, as_json)
