"""Checkpoints: a model's weights with its architecture config, training config and dataset fingerprint.

File = ``torch.save`` of a plain dict (loaded with ``weights_only=True``: no pickled code runs)::

    format: "grnfactory.checkpoint", version: 2, grnfactory_version,
    model_config: ModelConfig.to_dict(), train_config: dict, stage: str, stages_done: [str],
    dataset: {fingerprint, robot, summary}, metrics: {validation metrics}, history: [...],
    state_dict: {name: tensor}, content_sha256: str

``content_sha256`` (version 2) is the sha256 of every other field: the weights' names, dtypes, shapes
and bytes, and the canonical JSON of the rest (:func:`content_hash`). It is checked at every load, so
a damaged file (a flipped byte in the weights, an edited config) is refused instead of predicting
something else. Version-1 files (no hash) are still read, but their ``meta["verified"]`` is False.

Anything else — not a torch file, another format, a newer version, a hash mismatch, an unknown config
key, weights that do not fit the architecture, non-finite weights — is rejected with a ModelError
naming the file. :func:`resolve_checkpoint` turns a shipped model's name (``panda-3d-4``) or a path
into a file path; every command that takes a checkpoint goes through it.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import torch
from torch import nn

from grnfactory import __version__
from grnfactory.errors import ModelError
from grnfactory.learn.models import ModelConfig, build_model

CHECKPOINT_FORMAT = "grnfactory.checkpoint"
CHECKPOINT_VERSION = 2
REQUIRED = ("format", "version", "model_config", "state_dict", "dataset", "stage")
HASH_KEY = "content_sha256"


def content_hash(blob: dict[str, Any]) -> str:
    """sha256 over a checkpoint dict without its ``content_sha256``: each weight's name, dtype,
    shape and raw bytes (sorted by name), then the sorted-key JSON of every other field."""
    h = hashlib.sha256()
    state = blob.get("state_dict", {})
    for name in sorted(state):
        t = state[name].detach().cpu().contiguous()
        h.update(f"{name}|{t.dtype}|{tuple(t.shape)}|".encode())
        h.update(t.reshape(-1).view(torch.uint8).numpy().tobytes() if t.numel() else b"")
    rest = {k: v for k, v in blob.items() if k not in ("state_dict", HASH_KEY)}
    h.update(json.dumps(rest, sort_keys=True, default=str).encode())
    return h.hexdigest()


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
    blob[HASH_KEY] = content_hash(blob)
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
    if blob["version"] >= 2:
        if not isinstance(blob.get(HASH_KEY), str):
            raise ModelError(f"{path}: checkpoint lacks its content hash ({HASH_KEY})")
        if content_hash(blob) != blob[HASH_KEY]:
            raise ModelError(f"{path}: checkpoint content hash mismatch: the file is damaged or was edited")
    bad = [k for k, v in blob["state_dict"].items() if v.is_floating_point() and not bool(torch.isfinite(v).all())]
    if bad:
        raise ModelError(f"{path}: checkpoint weight {bad[0]} contains NaN or inf")
    return blob


def load_checkpoint(path: Path | str, device: str = "cpu") -> tuple[nn.Module, dict[str, Any]]:
    """(model in eval mode on ``device``, checkpoint dict without the weights; ``meta["verified"]``
    says whether a content hash was checked). ``path`` may be a shipped model's name."""
    path = resolve_checkpoint(path)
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
    meta["verified"] = HASH_KEY in blob
    return model, meta


def resolve_checkpoint(name_or_path: Path | str) -> Path:
    """The checkpoint file for a shipped model's name (``grnfactory models`` lists them, e.g.
    ``panda-3d-4``) or for a path. A path that exists wins over a name; anything else is a
    ModelError naming the shipped models."""
    from grnfactory.learn.pretrained import pretrained_path, shipped_names

    p = Path(name_or_path)
    if p.exists():
        return p
    found = pretrained_path(str(name_or_path))
    if found is not None:
        return found
    names = ", ".join(shipped_names()) or "none"
    raise ModelError(f"{name_or_path}: no such checkpoint file or shipped model (shipped: {names})")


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
