"""What ``grnfactory train / eval / predict`` do, as library functions (the CLI only parses and prints)."""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import torch

from grnfactory.errors import ModelError
from grnfactory.learn.checkpoint import load_checkpoint, resolve_checkpoint
from grnfactory.learn.evaluate import evaluate
from grnfactory.learn.graph import Noise
from grnfactory.learn.metrics import format_table, json_safe
from grnfactory.learn.models import ModelConfig
from grnfactory.learn.predict import draw_prediction, load_scene_file, predict_scene
from grnfactory.learn.store import load_store
from grnfactory.learn.train import SCRATCH_SPEC, TrainConfig, Trainer, model_stages

#: GO activation and input of new GRN trainings (ModelConfig's own defaults stay those of older
#: checkpoints): relative pair features trained GO to a lower MAE, faster (docs/results-panda-3d-4.md)
DEFAULT_GO_OUTPUT = "hardtanh_st"
DEFAULT_GO_FEATURES = "relative"


def resolve_device(device: str) -> str:
    """``device`` checked: ``cpu``, ``cuda`` or ``cuda:N`` of an existing GPU (ModelError otherwise)."""
    if not (device == "cpu" or device == "cuda" or (device.startswith("cuda:") and device[5:].isdigit())):
        raise ModelError(f"unknown device {device!r}; use cpu, cuda or cuda:N")
    if device.startswith("cuda"):
        if not torch.cuda.is_available():
            raise ModelError(f"--device {device}: no CUDA device is available (this torch build or machine has none)")
        if ":" in device and int(device[5:]) >= torch.cuda.device_count():
            raise ModelError(f"--device {device}: only {torch.cuda.device_count()} CUDA device(s) exist")
    return device


def write_json(path: Path | str, obj: Any) -> None:
    """Strict JSON (``allow_nan=False``): an undefined metric is written as null (rule: a NaN float,
    e.g. the GO MAE of a grasp type with no labelled pair, becomes None); '-' means stdout."""
    text = json.dumps(json_safe(obj), indent=2, default=str, allow_nan=False) + "\n"
    if str(path) == "-":
        print(text, end="")
    else:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(text)


def train_command(
    dataset: Path,
    robot: str,
    out: Path,
    *,
    model: str = "grn",
    stages: str | None = None,
    epochs: int | None = None,
    batch_size: int | None = None,
    lr: float | None = None,
    val_split: str | None = "val",
    train_split: str = "train",
    val_dataset: Path | None = None,
    attention: str = "sum",
    go_output: str | None = None,
    go_features: str | None = None,
    augment: bool = True,
    init: Path | str | None = None,
    limit: int | None = None,
    device: str = "cpu",
    threads: int | None = None,
    seed: int = 0,
    use_ik: bool = True,
    use_go: bool = True,
    conv: str = "egat",
    from_scratch: bool = False,
    progress: bool = True,
    log: Callable[[str], None] = print,
) -> Path:
    """Load the splits, train, and return the final checkpoint path.

    ``use_ik`` / ``use_go`` / ``conv`` are the GRN ablations (ModelConfig); ``from_scratch`` trains
    the GRN's joint stage alone from random weights (train.SCRATCH_SPEC unless epochs/lr are given).
    ``val_dataset``: read ``val_split`` from this dataset directory instead of ``dataset``."""
    device = resolve_device(device)
    if threads is not None:
        torch.set_num_threads(threads)
    # the paper uses a 256-wide GO module for PR2 (App. A)
    mcfg = ModelConfig(
        model=model,
        attention=attention,
        go_hidden=256 if robot.startswith("pr2") else 512,
        go_output=go_output or DEFAULT_GO_OUTPUT,
        go_features=go_features or DEFAULT_GO_FEATURES,
        use_ik=use_ik,
        use_go=use_go,
        conv=conv,
    )
    all_stages = model_stages(mcfg)
    if from_scratch:
        if model != "grn":
            raise ModelError("--from-scratch is a GRN option (baselines have one stage anyway)")
        if stages is not None or init is not None:
            raise ModelError("--from-scratch trains the joint stage from random weights: drop --stages / --init")
        stages = "joint"
    chosen = tuple(s.strip() for s in stages.split(",") if s.strip()) if stages else all_stages
    base = TrainConfig(model=mcfg, stages=chosen, seed=seed, augment=augment, device=device, from_scratch=from_scratch)
    if from_scratch:
        base = replace(base, specs={**base.specs, "joint": SCRATCH_SPEC})
    cfg = base.with_overrides(epochs, batch_size, lr)
    if init is not None:
        init = resolve_checkpoint(init)
    if init is None and not from_scratch and chosen[0] != all_stages[0]:
        prev = all_stages[all_stages.index(chosen[0]) - 1]
        init = Path(out) / f"{model}-{prev}.pt"
        if not init.is_file():
            raise ModelError(f"stage {chosen[0]!r} needs the {prev!r} stage first: {init} not found (or pass --init)")
    train = load_store(dataset, robot, train_split, progress=progress, limit=limit)
    if val_dataset is not None and not val_split:
        raise ModelError("--val-dataset needs a validation split (not --val-split none)")
    val = load_store(val_dataset or dataset, robot, val_split, progress=progress) if val_split else None
    s = train.summary()
    log(
        f"train: {s['scenes']} scenes, {s['labelled_objects']} labelled objects, {s['edges']} edges"
        + (f"; val: {val.n_scenes} scenes" if val else "; no validation split")
    )
    return Trainer(cfg, train, val, out, progress=progress, init=init, log=log).run()


def eval_command(
    checkpoints: list[Path | str],
    dataset: Path,
    *,
    split: str = "test",
    robot: str | None = None,
    markdown: Path | None = None,
    json_out: Path | None = None,
    batch_size: int = 256,
    device: str = "cpu",
    progress: bool = True,
    noise: Noise | None = None,
) -> str:
    """Evaluate each checkpoint on ``dataset``/``split``; return the text table (and write MD/JSON)."""
    device = resolve_device(device)
    loaded = [(p, *load_checkpoint(p, device)) for p in checkpoints]
    robots = {meta["dataset"].get("robot") for _, _, meta in loaded}
    if robot is None:
        if len(robots) != 1:
            raise ModelError(f"checkpoints were trained for different robots {sorted(map(str, robots))}; pass --robot")
        robot = robots.pop()
    store = load_store(dataset, robot, split, progress=progress, noise=noise)
    results: dict[str, dict[str, Any]] = {}
    for (path, model, meta), label in zip(
        loaded, row_labels([Path(p) for p in checkpoints], [meta["model_config"].model for _, _, meta in loaded])
    ):
        m = evaluate(model, store, batch_size, device=device, progress=progress)
        m["checkpoint"] = str(path)  # as given: a file or a shipped model's name
        m["checkpoint_sha256"] = meta.get("content_sha256")
        m["trained_on_fingerprint"] = meta["dataset"].get("fingerprint")
        results[label] = m
    cov = store.summary()["go_coverage"]
    foot = f"{store.n_scenes} scenes of {dataset} split {split!r}, robot {robot}" + (
        f"; {100 * cov:.1f}% of the labelled obstruction mass lies on graph edges" if cov is not None else ""
    )
    if noise is not None:
        foot += f"\nnoise: std {noise.dim_std} m on dimensions and positions, {noise.angle_std} deg on yaw, seed {noise.seed}"
    fp = store.fingerprint()
    seen = [name for name, m in results.items() if m["trained_on_fingerprint"] == fp]
    if seen:
        foot += f"\nnote: {', '.join(seen)} {'was' if len(seen) == 1 else 'were'} trained on exactly these scenes and labels"
    table = format_table(results) + foot + "\n"
    if markdown is not None:
        Path(markdown).write_text(format_table(results, markdown=True) + "\n" + foot + "\n")
    if json_out is not None:
        write_json(
            json_out,
            {
                "dataset": str(dataset),
                "split": split,
                "robot": robot,
                "fingerprint": fp,
                "noise": store.info.get("noise"),
                "summary": store.summary(),
                "results": results,
            },
        )
    return table


def row_labels(paths: list[Path], models: list[str]) -> list[str]:
    """Unique table row names: the model's name, plus the file (then its folder) when repeated."""
    pretty = [{"grn": "GRN", "mlp": "MLP", "fgcn": "F-GCN", "fgat": "F-GAT"}[m] for m in models]
    out = []
    for i, (p, name) in enumerate(zip(paths, pretty)):
        if pretty.count(name) > 1:
            stems = [Path(q).stem for q, n in zip(paths, pretty) if n == name]
            name += (
                f" ({Path(p).stem})" if stems.count(Path(p).stem) == 1 else f" ({Path(p).parent.name}/{Path(p).stem})"
            )
        while name in out:
            name += f" #{i + 1}"
        out.append(name)
    return out


def predict_command(
    checkpoint: Path | str,
    scene_path: Path,
    out: Path,
    *,
    png: Path | None = None,
    obstruction_threshold: float = 0.1,
    device: str = "cpu",
) -> dict[str, Any]:
    model, meta = load_checkpoint(checkpoint, resolve_device(device))
    model.to("cpu")
    scene = load_scene_file(scene_path)
    robot = meta["dataset"].get("robot")
    pred = predict_scene(model, scene, robot=robot, obstruction_threshold=obstruction_threshold)
    pred["model"] = meta["model_config"].model
    pred["checkpoint"] = str(checkpoint)
    write_json(out, pred)
    if png is not None:
        draw_prediction(scene, pred, png, title=f"{scene.scene_id} — {pred['model'].upper()} ({robot})")
    return pred
