"""``grnfactory merge``: merge compatible datasets into one."""

from __future__ import annotations

from pathlib import Path

import click

from grnfactory.cli.common import emit, handle_errors, json_option, quiet_option


@click.command("merge")
@click.argument("directories", nargs=-1, required=True, type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--out", required=True, type=click.Path(file_okay=False, path_type=Path), help="New dataset directory.")
@quiet_option
@json_option
@handle_errors
def command(directories: tuple[Path, ...], out: Path, quiet: bool, as_json: bool) -> None:
    """Merge DIRECTORIES (same schema versions, robot, recipe family and labelled robots) into OUT.

    Example: grnfactory merge data/p4-a data/p4-b --out data/p4-ab
    """
    from grnfactory.toolkit.merge_split import merge_datasets

    counts = merge_datasets(list(directories), out, show_progress=not quiet)
    text = f"merged {len(directories)} datasets into {out}: " + ", ".join(f"{s} {n}" for s, n in counts.items())
    emit({"inputs": [str(d) for d in directories], "out": str(out), "per_split": counts}, text + " scenes", as_json)
