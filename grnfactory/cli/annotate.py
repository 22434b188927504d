"""``grnfactory annotate DIR --robot R``: label every movable object with the pick pipeline."""

from __future__ import annotations

from pathlib import Path

import click

from grnfactory.cli.common import (
    emit,
    executor_options,
    handle_errors,
    json_option,
    quiet_option,
    robot_option,
    workers_option,
)

PLANNERS = ("bitrrt", "rrtconnect-ompl")


@click.command("annotate")
@click.argument("directory", type=click.Path(exists=True, file_okay=False, path_type=Path))
@robot_option(help="Robot (arm) to label for.")
@workers_option
@executor_options
@click.option(
    "--limit",
    type=click.IntRange(min=1),
    default=None,
    help="Annotate only the first N scenes (split order train, val, test).",
)
@click.option(
    "--planner", type=click.Choice(PLANNERS), default="bitrrt", show_default=True, help="Motion-planning backend."
)
@click.option(
    "--scenes-per-shard",
    type=click.IntRange(min=1),
    default=32,
    show_default=True,
    help="Scenes per label shard (fixed for a label set; resume works per shard).",
)
@click.option(
    "--fresh",
    is_flag=True,
    help="Delete DIRECTORY/labels/<robot> first (labels of an older label schema, other parameters, or stale).",
)
@quiet_option
@json_option
@click.option("--summary", is_flag=True, help="Print a short label table at the end.")
@handle_errors
def command(
    directory: Path,
    robot: str,
    workers: int,
    executor: str,
    ray_address: str | None,
    limit: int | None,
    planner: str,
    scenes_per_shard: int,
    fresh: bool,
    quiet: bool,
    summary: bool,
    as_json: bool,
) -> None:
    """Annotate DIRECTORY's scenes for ROBOT into DIRECTORY/labels/<robot>/ (resumable: rerun to continue).

    Example: grnfactory annotate out/demo --robot panda --workers 2
    """
    from grnfactory.annotate import annotate_dataset

    try:
        manifest = annotate_dataset(
            directory,
            robot,
            workers=workers,
            limit=limit,
            planner=planner,
            scenes_per_shard=scenes_per_shard,
            progress=not quiet,
            fresh=fresh,
            executor=executor,
            ray_address=ray_address,
        )
    except KeyboardInterrupt:
        raise click.ClickException("interrupted; finished shards are kept, rerun the same command to resume") from None
    labels = directory / "labels" / robot
    result = {
        "robot": robot,
        "labels": str(labels),
        "objects": manifest["objects"],
        "shards": len(manifest["shards"]),
        "errors": manifest["errors"],
    }
    text = f"annotated {result['objects']} objects for {robot} into {labels} ({result['shards']} shards, {result['errors']} error rows)"
    emit(result, text, as_json)
    if summary and not as_json:
        from grnfactory.annotate.summary import label_summary

        click.echo(label_summary(directory, robot))
