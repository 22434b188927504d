"""``grnfactory export``: write a dataset in the published GRN layout."""

from __future__ import annotations

from pathlib import Path

import click

from grnfactory.cli.common import emit, handle_errors, json_option, quiet_option, robot_option


@click.command("export")
@click.argument("directory", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option(
    "--format",
    "fmt",
    type=click.Choice(["grn"]),
    default="grn",
    show_default=True,
    help="Output layout (grn = the published GRN code's {train,val,test}_set folders).",
)
@click.option(
    "--out", required=True, type=click.Path(file_okay=False, path_type=Path), help="Output directory (new or empty)."
)
@robot_option(required=False, help="Robot whose labels to export (default: the only one labelled).")
@click.option(
    "--undecided",
    type=click.Choice(["drop", "infeasible"]),
    default="drop",
    show_default=True,
    help="Scenes with planner-timeout-only labels: drop them, or export those labels as infeasible.",
)
@quiet_option
@json_option
@handle_errors
def command(
    directory: Path, fmt: str, out: Path, robot: str | None, undecided: str, quiet: bool, as_json: bool
) -> None:
    """Export DIRECTORY to OUT. Scenes with an error or unlabelled object are dropped and counted.

    Example: grnfactory export data/p4 --format grn --out grn/panda_3d_4
    """
    from grnfactory.toolkit.grn_export import export_grn

    report = export_grn(directory, out, robot, undecided, show_progress=not quiet)
    result = {"robot": report.robot, "out": str(out), "splits": report.splits}
    emit(result, f"exported {report.robot} labels to {out}: {report.summary()}", as_json)
