"""``grnfactory view``: one self-contained interactive HTML page of a scene, its labels, a
prediction, stored trajectories and a plan."""

from __future__ import annotations

from pathlib import Path

import click

from grnfactory.cli.common import handle_errors, quiet_option, robot_option


@click.command("view")
@click.argument("source", required=False, type=click.Path(exists=True, path_type=Path))
@click.option("--scene", "scene_id", default=None, help="Scene id when SOURCE is a dataset directory, e.g. scene_0.")
@click.option(
    "--split",
    type=click.Choice(["train", "val", "test"]),
    default=None,
    help="Split to look in (default: the first split holding the id).",
)
@robot_option(required=False, help="Robot whose labels and meshes to show (default: the scene's or the prediction's).")
@click.option(
    "--pred",
    type=click.Path(exists=True, dir_okay=False, path_type=Path),
    default=None,
    help="Prediction JSON from `grnfactory predict`, shown next to the labels.",
)
@click.option(
    "--plan",
    type=click.Path(exists=True, dir_okay=False, path_type=Path),
    default=None,
    help="Plan JSON from `grnfactory plan` (format grnfactory.plan v1), played step by step.",
)
@click.option("--out", required=True, type=click.Path(dir_okay=False, path_type=Path), help="HTML file to write.")
@click.option("--title", default=None, help="Page title (default: scene id and robot).")
@quiet_option
@handle_errors
def command(
    source: Path | None,
    scene_id: str | None,
    split: str | None,
    robot: str | None,
    pred: Path | None,
    plan: Path | None,
    out: Path,
    title: str | None,
    quiet: bool,  # accepted for the shared convention; view draws no progress bar
) -> None:
    """Write one HTML file that opens offline in any browser: the scene's boxes, the robot's meshes
    at home and along stored trajectories (play/pause slider), approach arrows per grasp type
    coloured by feasibility, the obstructors of a selected object in a gradient of their ratio,
    hover text with the label record; ground truth and prediction side by side when both are given.

    SOURCE is a dataset directory (with --scene) or a scene JSON file (grnfactory or published
    layout); it may be left out with --plan.

    Example: grnfactory view data/p4 --scene scene_0 --split test --out view.html
    """
    from grnfactory.view.inputs import load_inputs
    from grnfactory.view.page import write_view

    inp = load_inputs(source, scene_id, split, robot, pred, plan)
    write_view(inp, out, title)
    size = out.stat().st_size / 1e6
    extras = [f"{len(inp.labels)} labels"] + (["prediction"] if inp.pred else []) + (["plan"] if inp.plan else [])
    click.echo(f"wrote {out} ({size:.1f} MB; {inp.scene.scene_id}, {', '.join(extras)})")
