"""``grnfactory show``: one scene of a dataset as a PNG."""

from __future__ import annotations

from pathlib import Path

import click

from grnfactory.cli.common import FiniteFloat, handle_errors, out_option, quiet_option


@click.command("show")
@click.argument("root", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--scene", "scene_id", required=True, help="Scene id, e.g. scene_0.")
@click.option(
    "--split",
    type=click.Choice(["train", "val", "test"]),
    default=None,
    help="Split to look in (default: the first split holding the id).",
)
@out_option("PNG file to write.", directory=False)
@click.option("--elev", type=FiniteFloat(-90, 90), default=28.0, show_default=True, help="View elevation (deg).")
@click.option("--azim", type=FiniteFloat(-360, 360), default=-62.0, show_default=True, help="View azimuth (deg).")
@quiet_option
@handle_errors
def command(root: Path, scene_id: str, split: str | None, out: Path, elev: float, azim: float, quiet: bool) -> None:
    """Draw scene ID of dataset ROOT to a PNG: fixed and movable boxes in different colours, robot base marked.

    Example: grnfactory show data/p4 --scene scene_0 --split test --out scene.png
    """
    from grnfactory.dataset.reader import Dataset
    from grnfactory.generate.render import render_scene

    scene = Dataset(root).find_scene(scene_id, split)
    render_scene(scene, out, view=(elev, azim))
    click.echo(f"wrote {out}")
