"""``grnfactory stats``: label statistics as a terminal table, JSON, and PNG plots."""

from __future__ import annotations

import json
from pathlib import Path

import click

from grnfactory.cli.common import executor_options, handle_errors, quiet_option, robot_option, workers_option
from grnfactory.dataset.layout import SPLITS


@click.command("stats")
@click.argument("directory", type=click.Path(exists=True, file_okay=False, path_type=Path))
@robot_option(required=False, help="Robot whose labels to read (default: the only one labelled).")
@click.option("--split", type=click.Choice(SPLITS), default=None, help="Only this split (default: all).")
@click.option("--json", "as_json", is_flag=True, help="Print the statistics as JSON instead of a table.")
@click.option(
    "--plots",
    type=click.Path(file_okay=False, path_type=Path),
    default=None,
    help="Write PNG figures into this directory.",
)
@workers_option
@quiet_option
@executor_options
@handle_errors
def command(
    directory: Path,
    robot: str | None,
    split: str | None,
    as_json: bool,
    plots: Path | None,
    workers: int,
    quiet: bool,
    executor: str,
    ray_address: str | None,
) -> None:
    """Label statistics of DIRECTORY (paper Figs. 5-6 and more), streamed shard by shard.

    Example: grnfactory stats data/p4 --plots docs/stats
    """
    from grnfactory.toolkit.report import format_table
    from grnfactory.toolkit.stats import dataset_stats

    robot, st = dataset_stats(
        directory,
        robot,
        split,
        show_progress=not (as_json or quiet),
        workers=workers,
        executor=executor,
        ray_address=ray_address,
    )
    d = {"dataset": str(directory), "robot": robot, "split": split or "all", **st.to_dict()}
    if as_json:
        click.echo(json.dumps(d))
    else:
        click.echo(format_table(st, title=f"{directory} ({robot}, {split or 'all splits'})"))
    if plots is not None:
        from grnfactory.toolkit.plots import write_plots

        paths = write_plots(st, plots, title=f"{directory.name} / {robot}")
        if not quiet:
            click.echo(f"wrote {len(paths)} plots to {plots}", err=as_json)
