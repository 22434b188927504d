"""``grnfactory train``: train GRN (stages ik, go, agf, joint) or a baseline on a labelled dataset."""

from __future__ import annotations

from pathlib import Path

import click

from grnfactory.cli.common import (
    FiniteFloat,
    emit,
    handle_errors,
    json_option,
    quiet_option,
    robot_option,
    seed_param,
    stderr_log,
)


@click.command("train")
@click.argument("dataset", type=click.Path(exists=True, file_okay=False, path_type=Path))
@robot_option(help="Robot whose labels to learn (labels/<robot>/).")
@click.option(
    "--out",
    "out",
    required=True,
    type=click.Path(file_okay=False, path_type=Path),
    help="Checkpoint directory: <model>-<stage>.pt per stage, <model>.pt final, <model>-train_log.json, <model>-train_curves.png.",
)
@click.option("--model", type=click.Choice(["grn", "mlp", "fgcn", "fgat"]), default="grn", show_default=True)
@click.option(
    "--stages",
    default=None,
    help="Comma-separated subset, in order: ik,go,agf,joint (GRN; default all) or f (baselines).",
)
@click.option(
    "--epochs",
    type=click.IntRange(min=1),
    default=None,
    help="Epochs of every selected stage (default: per-stage, see README).",
)
@click.option(
    "--batch-size",
    type=click.IntRange(min=1),
    default=None,
    help="Batch size of every stage (rows for ik/go, scenes otherwise).",
)
@click.option("--lr", type=FiniteFloat(min=0, min_open=True), default=None, help="Adam learning rate of every stage.")
@click.option(
    "--val-split", default="val", show_default=True, help="Split that picks the best epoch; 'none' to keep the last."
)
@click.option("--train-split", default="train", show_default=True)
@click.option(
    "--val-dataset",
    type=click.Path(exists=True, file_okay=False, path_type=Path),
    default=None,
    help="Read --val-split from this dataset directory instead of DATASET (same robot's labels).",
)
@click.option(
    "--attention",
    type=click.Choice(["sum", "concat"]),
    default="sum",
    show_default=True,
    help="AGF attention: target-aware sum (paper eq. 5) or the published concatenated form.",
)
@click.option(
    "--go-output",
    type=click.Choice(["hardtanh_st", "sigmoid", "hardtanh"]),
    default=None,
    help="GO activation/loss: hardtanh_st (HardTanh with a straight-through gradient, MSE; default), sigmoid (BCE on the ratio), hardtanh (plain; outputs die, see docs).",
)
@click.option(
    "--go-features",
    type=click.Choice(["relative", "raw"]),
    default=None,
    help="GO input: the pair in the target's frame (relative, default) or [x_u, x_v] as in the paper (raw).",
)
@click.option("--no-augment", is_flag=True, help="Switch off the dimension-switch / rotation augmentation.")
@click.option(
    "--no-ik", is_flag=True, help="GRN ablation: no IK module (no ik stage, self-loop feature 0, edges ungated)."
)
@click.option("--no-go", is_flag=True, help="GRN ablation: no GO module (no go stage, blocking-edge feature 0).")
@click.option(
    "--conv",
    type=click.Choice(["egat", "gat"]),
    default="egat",
    show_default=True,
    help="GRN's AGF convolution: egat (messages carry edge embeddings, the paper's) or gat (PyG GATv2, edges steer attention only).",
)
@click.option(
    "--from-scratch",
    is_flag=True,
    help="GRN: train the joint stage alone from random weights instead of staged (default 40 epochs, lr 3e-4).",
)
@click.option(
    "--init",
    "init",
    default=None,
    help="Start from this checkpoint file or shipped model name (default when the first stage is not the first one: <out>/<model>-<previous stage>.pt).",
)
@click.option(
    "--limit", type=click.IntRange(min=1), default=None, help="Use only the first N labelled training scenes."
)
@click.option("--device", default="cpu", show_default=True, help="cpu, or cuda where a GPU exists.")
@click.option(
    "--threads", type=click.IntRange(min=1), default=None, help="torch CPU threads (default: torch's choice)."
)
@seed_param(default=0, help="Seed of the initial weights, shuffling and augmentation.")
@quiet_option
@json_option
@handle_errors
def command(
    dataset: Path,
    robot: str,
    out: Path,
    model: str,
    stages: str | None,
    epochs: int | None,
    batch_size: int | None,
    lr: float | None,
    val_split: str,
    train_split: str,
    val_dataset: Path | None,
    attention: str,
    go_output: str | None,
    go_features: str | None,
    no_augment: bool,
    no_ik: bool,
    no_go: bool,
    conv: str,
    from_scratch: bool,
    init: str | None,
    limit: int | None,
    device: str,
    threads: int | None,
    seed: int,
    quiet: bool,
    as_json: bool,
) -> None:
    """Train on the --train-split labels of --robot in DATASET; write checkpoints to --out.

    Per-epoch lines go to stderr; stdout gets the final checkpoint path (or the --json summary).
    """
    from grnfactory.learn.runner import train_command

    final = train_command(
        dataset,
        robot,
        out,
        model=model,
        stages=stages,
        epochs=epochs,
        batch_size=batch_size,
        lr=lr,
        val_split=None if val_split == "none" else val_split,
        train_split=train_split,
        val_dataset=val_dataset,
        attention=attention,
        go_output=go_output,
        go_features=go_features,
        augment=not no_augment,
        use_ik=not no_ik,
        use_go=not no_go,
        conv=conv,
        from_scratch=from_scratch,
        init=init,
        limit=limit,
        device=device,
        threads=threads,
        seed=seed,
        progress=not quiet,
        log=stderr_log(quiet),
    )
    emit({"checkpoint": str(final), "out": str(out), "model": model, "robot": robot}, f"wrote {final}", as_json)
