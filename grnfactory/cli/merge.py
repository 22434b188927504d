"""``grnfactory merge``: merge compatible datasets into one."""

from __future__ import annotations

from pathlib import Path

import click

from grnfactory.cli.common import handle_errors


@click.command("merge")
@click.argument("directories", nargs=-1, required=True, type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--out", required=True, type=click.Path(file_okay=False, path_type=Path), help="New dataset directory.")
@handle_errors
def command(directories: tuple[Path, ...], out: Path) -> None:
    """Merge DIRECTORIES (same schema versions, robot, recipe family and labelled robots) into OUT.

    Example: grnfactory merge data/p4-a data/p4-b --out data/p4-ab
    """
    from grnfactory.toolkit.merge_split import merge_datasets

    counts = merge_datasets(list(directories), out, show_progress=True)
    click.echo(
        f"merged {len(directories)} datasets into {out}: "
        + ", ".join(f"{s} {n}" for s, n in counts.items())
        + " scenes"
    )
