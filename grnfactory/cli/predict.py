"""``grnfactory predict``: one scene file in, per-object feasibility and causes out (JSON, PNG)."""

from __future__ import annotations

from pathlib import Path

import click

from grnfactory.cli.common import handle_errors, quiet_option, write_text_or_stdout


@click.command("predict")
@click.argument("checkpoint")
@click.argument("scene", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option(
    "--out",
    "out",
    required=True,
    type=click.Path(dir_okay=False, allow_dash=True, path_type=Path),
    help="Prediction JSON to write ('-': stdout, the summary line then goes to stderr).",
)
@click.option(
    "--png",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Also draw a top view (paper Fig. 1 style).",
)
@click.option(
    "--obstruction-threshold",
    type=click.FloatRange(0, 1),
    default=0.1,
    show_default=True,
    help="Predicted ratio from which a neighbour is named as the cause of an infeasible grasp type.",
)
@click.option("--device", default="cpu", show_default=True)
@quiet_option
@handle_errors
def command(
    checkpoint: str, scene: Path, out: Path, png: Path | None, obstruction_threshold: float, device: str, quiet: bool
) -> None:
    """Predict with CHECKPOINT (a file, or a shipped model's name: see `grnfactory models`) on SCENE
    (grnfactory Scene JSON or published GRN scene JSON)."""
    import tempfile

    from grnfactory.learn.runner import predict_command

    to_stdout = str(out) == "-"
    with tempfile.TemporaryDirectory(prefix="grnfactory-predict-") as tmp:
        # predict_command writes a file; '-' is written to a private temporary file, then copied to stdout
        target = Path(tmp) / "prediction.json" if to_stdout else out
        pred = predict_command(
            checkpoint, scene, target, png=png, obstruction_threshold=obstruction_threshold, device=device
        )
        if to_stdout:
            write_text_or_stdout("-", target.read_text(encoding="utf-8"))
    n_ok = sum(o["action_feasible"] for o in pred["objects"])
    if not (quiet and to_stdout):
        click.echo(
            f"{pred['scene_id']}: {n_ok}/{len(pred['objects'])} objects predicted pickable; wrote {out}"
            + (f" and {png}" if png else ""),
            err=to_stdout,
        )
