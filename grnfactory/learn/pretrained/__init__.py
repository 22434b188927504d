"""Trained checkpoints shipped with grnfactory (package data), selectable by name.

``index.json`` beside this file lists them: ``{name: {file, robot, model, dataset, description}}``.
Each file is an ordinary version-2 checkpoint (float32 weights, its training config, the dataset
fingerprint and a content hash), so ``grnfactory predict panda-3d-4 scene.json`` works without
training first. :func:`grnfactory.learn.checkpoint.resolve_checkpoint` is the one entry point for
callers; this module only reads the index (no torch import).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from grnfactory.errors import ModelError

HERE = Path(__file__).resolve().parent
INDEX = HERE / "index.json"


def shipped_models() -> dict[str, dict[str, Any]]:
    """name → index entry (``file``, ``robot``, ``model``, ``dataset``, ``description``, …)."""
    if not INDEX.is_file():
        return {}
    try:
        d = json.loads(INDEX.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ModelError(f"{INDEX}: the shipped-model index is damaged ({exc})") from None
    if not isinstance(d, dict) or not all(isinstance(v, dict) and isinstance(v.get("file"), str) for v in d.values()):
        raise ModelError(f"{INDEX}: the shipped-model index is malformed")
    return d


def shipped_names() -> list[str]:
    return sorted(shipped_models())


def pretrained_path(name: str) -> Path | None:
    """The file of the shipped model ``name``, or None when no shipped model has that name."""
    entry = shipped_models().get(name)
    if entry is None:
        return None
    path = HERE / Path(entry["file"]).name  # names only: the index cannot point outside this folder
    if not path.is_file():
        raise ModelError(f"shipped model {name!r}: {path} is missing (an incomplete installation)")
    return path
