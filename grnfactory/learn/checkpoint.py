"""Checkpoints: a model's weights with its architecture config, training config and dataset fingerprint.

File = ``torch.save`` of a plain dict (loaded with ``weights_only=True``: no pickled code runs)::

    format: "grnfactory.checkpoint", version: 1, grnfactory_version,
    model_config: ModelConfig.to_dict(), train_config: dict, stage: str, stages_done: [str],
    dataset: {fingerprint, robot, summary}, metrics: {validation metrics}, history: [...],
    state_dict: {name: tensor}

Anything else — not a torch file, another format, a newer version, an unknown config key, weights
that do not fit the architecture — is rejected with a ModelError naming the file.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch
from torch import nn

from grnfactory import __version__
from grnfactory.errors import ModelError
from grnfactory.learn.models import ModelConfig, build_model

CHECKPOINT_FORMAT = "grnfactory.checkpoint"
CHECKPOINT_VERSION = 1
REQUIRED = ("format", "version", "model_config", "state_dict", "dataset", "stage")


def save_checkpoint(
    path: Path,
    model: nn.Module,
    cfg: ModelConfig,
    *,
    stage: str,
    stages_done: list[str],
    dataset: dict[str, Any],
    train_config: dict[str, Any] | None = None,
    metrics: dict[str, Any] | None = None,
    history: list[dict[str, Any]] | None = None,
) -> Path:
    """Write a checkpoint atomically (temporary file, then rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    blob = {
        "format": CHECKPOINT_FORMAT,
        "version": CHECKPOINT_VERSION,
        "grnfactory_version": __version__,
        "model_config": cfg.to_dict(),
        "train_config": train_config or {},
        "stage": stage,
        "stages_done": list(stages_done),
        "dataset": dataset,
        "metrics": metrics or {},
        "history": history or [],
        "state_dict": {k: v.detach().cpu() for k, v in model.state_dict().items()},
    }
    tmp = path.with_name(path.name + ".tmp")
    torch.save(blob, tmp)
    tmp.replace(path)
    return path


def read_checkpoint(path: Path) -> dict[str, Any]:
    """The checkpoint dict, validated (ModelError otherwise)."""
    path = Path(path)
    if not path.is_file():
        raise ModelError(f"{path}: checkpoint not found")
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types (UnpicklingError, RuntimeError, EOFError, …)
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        why = f"{type(exc).__name__}: {first[:120]}" if first and not first.isdigit() else type(exc).__name__
        raise ModelError(f"{path}: not a readable checkpoint file ({why})") from None
    if not isinstance(blob, dict) or blob.get("format") != CHECKPOINT_FORMAT:
        raise ModelError(f"{path}: not a grnfactory checkpoint")
    missing = [k for k in REQUIRED if k not in blob]
    if missing:
        raise ModelError(f"{path}: checkpoint lacks {', '.join(missing)}")
    if not isinstance(blob["version"], int) or not 1 <= blob["version"] <= CHECKPOINT_VERSION:
        raise ModelError(
            f"{path}: checkpoint version {blob['version']!r} is not supported (this grnfactory reads <= {CHECKPOINT_VERSION})"
        )
    if not isinstance(blob["state_dict"], dict) or not all(
        isinstance(v, torch.Tensor) for v in blob["state_dict"].values()
    ):
        raise ModelError(f"{path}: checkpoint state_dict is malformed")
    return blob


def load_checkpoint(path: Path, device: str = "cpu") -> tuple[nn.Module, dict[str, Any]]:
    """(model in eval mode on ``device``, checkpoint dict without the weights)."""
    blob = read_checkpoint(path)
    try:
        cfg = ModelConfig.from_dict(dict(blob["model_config"]))
    except (ModelError, TypeError, ValueError) as exc:
        raise ModelError(f"{path}: bad model config: {exc}") from None
    model = build_model(cfg)
    load_weights(model, blob["state_dict"], str(path))
    model.to(device).eval()
    meta = {k: v for k, v in blob.items() if k != "state_dict"}
    meta["model_config"] = cfg
    return model, meta


def load_weights(model: nn.Module, state: dict[str, torch.Tensor], source: str) -> None:
    """Load ``state`` strictly, turning key or shape mismatches into one ModelError line."""
    own = model.state_dict()
    missing = sorted(set(own) - set(state))
    unexpected = sorted(set(state) - set(own))
    if missing or unexpected:
        raise ModelError(
            f"{source}: weights do not match the architecture (missing {missing[:3]}, unexpected {unexpected[:3]})"
        )
    bad = [k for k in own if own[k].shape != state[k].shape]
    if bad:
        raise ModelError(
            f"{source}: weight {bad[0]} has shape {tuple(state[bad[0]].shape)}, expected {tuple(own[bad[0]].shape)}"
        )
    model.load_state_dict(state)
