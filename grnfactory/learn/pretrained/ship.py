"""Add a trained checkpoint to the shipped models (maintainers; run from a source checkout).

    python -m grnfactory.learn.pretrained.ship CKPT NAME --description TEXT [--annotator TEXT]
        [--metrics results.json --row GRN]

Re-saves CKPT as float32 version-2 checkpoint ``<NAME>.pt`` beside this file (with its training
config, dataset fingerprint and content hash, the history dropped to keep it small) and records it
in ``index.json``; ``--metrics`` copies one row of an ``eval --json`` file into the index entry.
"""

from __future__ import annotations

import argparse
import hashlib
import json
from pathlib import Path
from typing import Any

from grnfactory.learn.pretrained import HERE, INDEX, shipped_models


def ship(
    src: Path,
    name: str,
    description: str,
    annotator: str | None = None,
    test_metrics: dict[str, Any] | None = None,
    dest: Path = HERE,
) -> Path:
    """Write ``dest/<name>.pt`` from ``src`` and its index entry; returns the new file."""
    import torch

    from grnfactory.learn.checkpoint import load_checkpoint, save_checkpoint

    model, meta = load_checkpoint(src)
    model = model.float()
    out = save_checkpoint(
        dest / f"{name}.pt",
        model,
        meta["model_config"],
        stage=meta["stage"],
        stages_done=meta.get("stages_done", []),
        dataset={**meta["dataset"], "annotator": annotator},
        train_config=meta.get("train_config"),
        metrics=meta.get("metrics"),
        history=None,
    )
    torch.load(out, weights_only=True)  # readable back
    index = shipped_models() if dest == HERE else {}
    summary = meta["dataset"].get("summary", {})
    keep = ("action_f1", "grasp_f1_mean", "grasp_f1_std", "ik_f1_mean", "go_mae_mean", "go_mae_published_mean")
    index[name] = {
        "file": out.name,
        "sha256": hashlib.sha256(out.read_bytes()).hexdigest(),
        "model": meta["model_config"].model,
        "robot": meta["dataset"].get("robot"),
        "description": description,
        "annotator": annotator,
        "train_fingerprint": meta["dataset"].get("fingerprint"),
        "train_scenes": summary.get("scenes"),
        "train_root": summary.get("root"),
        "model_config": meta["model_config"].to_dict(),
        "test_metrics": {k: test_metrics[k] for k in keep if k in test_metrics} if test_metrics else None,
    }
    (dest / INDEX.name).write_text(json.dumps(dict(sorted(index.items())), indent=2, allow_nan=False) + "\n")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("ckpt", type=Path)
    ap.add_argument("name")
    ap.add_argument("--description", required=True)
    ap.add_argument("--annotator", default=None)
    ap.add_argument("--metrics", type=Path, default=None, help="an `eval --json` file")
    ap.add_argument("--row", default="GRN", help="its result row to record")
    args = ap.parse_args()
    metrics = json.loads(args.metrics.read_text())["results"][args.row] if args.metrics else None
    print(ship(args.ckpt, args.name, args.description, args.annotator, metrics))


if __name__ == "__main__":
    main()
