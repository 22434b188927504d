"""``grnfactory import``: read the published GRN layout into grnfactory shards."""

from __future__ import annotations

from pathlib import Path

import click

from grnfactory.cli.common import emit, handle_errors, json_option, quiet_option, robot_option


@click.command("import")
@click.argument("source", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--out", required=True, type=click.Path(file_okay=False, path_type=Path), help="New dataset directory.")
@robot_option(help="Robot the labels are for.")
@click.option("--recipe", default="imported", show_default=True, help="Recipe name recorded in the scenes.")
@click.option("--shard-size", type=click.IntRange(min=1), default=1000, show_default=True, help="Scenes per shard.")
@quiet_option
@json_option
@handle_errors
def command(source: Path, out: Path, robot: str, recipe: str, shard_size: int, quiet: bool, as_json: bool) -> None:
    """Import SOURCE ({train,val,test}_set folders) into a grnfactory dataset at OUT.

    Example: grnfactory import grn/panda_3d_4 --out data/p4-imported --robot panda
    """
    from grnfactory.toolkit.grn_import import import_grn

    counts = import_grn(source, out, robot, recipe, shard_size, show_progress=not quiet)
    text = f"imported {source} into {out}: " + "; ".join(
        f"{s}: {c['scenes']} scenes, {c['rows']} rows" for s, c in counts.items()
    )
    emit({"source": str(source), "out": str(out), "robot": robot, "splits": counts}, text, as_json)
