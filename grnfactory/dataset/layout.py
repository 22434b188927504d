"""The on-disk layout of a grnfactory dataset directory (path patterns live here and only here).

DIR/
  manifest.json                               generate manifest, written last
  scenes/<split>/scenes-<split>-<NNNNN>.parquet
  labels/<robot>/manifest.json                annotate manifest, rewritten after every shard
  labels/<robot>/labels-<split>-<NNNNN>.parquet
"""

from __future__ import annotations

from pathlib import Path

SPLITS: tuple[str, ...] = ("train", "val", "test")
MANIFEST = "manifest.json"
SCENES_DIR = "scenes"
LABELS_DIR = "labels"


def manifest_path(root: Path) -> Path:
    return Path(root) / MANIFEST


def scenes_dir(root: Path, split: str) -> Path:
    return Path(root) / SCENES_DIR / split


def scene_shard_path(root: Path, split: str, shard: int) -> Path:
    return scenes_dir(root, split) / f"scenes-{split}-{shard:05d}.parquet"


def labels_dir(root: Path, robot: str) -> Path:
    return Path(root) / LABELS_DIR / robot


def labels_manifest_path(root: Path, robot: str) -> Path:
    return labels_dir(root, robot) / MANIFEST


def label_shard_path(root: Path, robot: str, split: str, shard: int) -> Path:
    return labels_dir(root, robot) / f"labels-{split}-{shard:05d}.parquet"
