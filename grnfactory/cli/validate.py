"""``grnfactory validate``: schema, manifest, checksums and scene invariants of a dataset."""

from __future__ import annotations

from pathlib import Path

import click

from grnfactory.cli.common import emit, handle_errors, json_option, quiet_option


@click.command("validate")
@click.argument("root", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--no-scenes", is_flag=True, help="Skip the per-scene invariants (files and manifest only).")
@click.option("--max-problems", type=click.IntRange(min=1), default=50, show_default=True, help="Problems to print.")
@quiet_option
@json_option
@handle_errors
def command(root: Path, no_scenes: bool, max_problems: int, quiet: bool, as_json: bool) -> None:
    """Check dataset ROOT; prints each problem (naming the shard) and exits 1 if there is any.

    Example: grnfactory validate data/p4
    """
    from grnfactory.generate.validate import validate_dataset

    problems = validate_dataset(root, check_scenes=not no_scenes, progress=not quiet)
    if as_json:  # the JSON summary carries every problem; the exit code still says whether there are any
        emit({"root": str(root), "valid": not problems, "problems": [str(p) for p in problems]}, "", True)
    else:
        for p in problems[:max_problems]:
            click.echo(p)
    if problems:
        more = f" ({len(problems) - max_problems} more not shown)" if len(problems) > max_problems else ""
        raise click.ClickException(f"{root}: {len(problems)} problem(s){more}")
    if not as_json:
        click.echo(f"{root}: valid")
