"""The on-disk layout of a grnfactory dataset directory (path patterns and name parsing live here only).

::

  DIR/
    _generate.json                                generate's run specification, written first
    _manifest.json                                scene manifest, written last (dataset/manifest.py)
    _toolkit.json                                 provenance of a set made by merge/split/import
    scenes/<split>/scenes-<split>-<NNNNN>.parquet
    labels/<robot>/_manifest.json                 labels manifest, rewritten after every shard
    labels/<robot>/labels-<split>-<NNNNN>.parquet

Every metadata file starts with ``_`` so that Arrow's dataset discovery (pandas, pyarrow.dataset,
``datasets``) skips it: ``pandas.read_parquet("DIR/scenes")`` and ``pandas.read_parquet("DIR/labels/panda")``
work with default options. ``DIR`` itself mixes the scene and label schemas: open ``DIR/scenes`` or a
``DIR/labels/<robot>`` folder, never ``DIR``. Temporaries of interrupted writes start with ``.``.
"""

from __future__ import annotations

import re
from pathlib import Path

from grnfactory.errors import DatasetError

SPLITS: tuple[str, ...] = ("train", "val", "test")
MANIFEST = "_manifest.json"
SPEC_FILE = "_generate.json"
TOOLKIT_FILE = "_toolkit.json"
#: names written by grnfactory <= 0.x before the metadata files were renamed (recognised to explain)
LEGACY_MANIFEST = "manifest.json"
SCENES_DIR = "scenes"
LABELS_DIR = "labels"

_SCENE_SHARD = re.compile(r"^scenes-(train|val|test)-([0-9]{5})\.parquet$")
_LABEL_SHARD = re.compile(r"^labels-(train|val|test)-([0-9]{5})\.parquet$")
#: an id that may become a file or directory name: no separator, no leading dot, bounded length
_COMPONENT = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_-]{0,127}$")


def manifest_path(root: Path) -> Path:
    return Path(root) / MANIFEST


def spec_path(root: Path) -> Path:
    return Path(root) / SPEC_FILE


def toolkit_path(root: Path) -> Path:
    return Path(root) / TOOLKIT_FILE


def scenes_dir(root: Path, split: str) -> Path:
    return Path(root) / SCENES_DIR / split


def scene_shard_name(split: str, shard: int) -> str:
    return f"scenes-{split}-{shard:05d}.parquet"


def scene_shard_path(root: Path, split: str, shard: int) -> Path:
    return scenes_dir(root, split) / scene_shard_name(split, shard)


def scene_shard_relpath(split: str, shard: int) -> str:
    """The path of a scene shard relative to the dataset root, as manifests record it."""
    return f"{SCENES_DIR}/{split}/{scene_shard_name(split, shard)}"


def labels_dir(root: Path, robot: str) -> Path:
    return Path(root) / LABELS_DIR / robot


def labels_manifest_path(root: Path, robot: str) -> Path:
    return labels_dir(root, robot) / MANIFEST


def label_shard_name(split: str, shard: int) -> str:
    return f"labels-{split}-{shard:05d}.parquet"


def label_shard_path(root: Path, robot: str, split: str, shard: int) -> Path:
    return labels_dir(root, robot) / label_shard_name(split, shard)


def parse_scene_shard_name(name: str) -> tuple[str, int] | None:
    """(split, shard number) of a scene shard file name, None if it is not exactly one."""
    m = _SCENE_SHARD.match(name)
    return (m.group(1), int(m.group(2))) if m else None


def parse_label_shard_name(name: str) -> tuple[str, int] | None:
    """(split, shard number) of a label shard file name, None if it is not exactly one."""
    m = _LABEL_SHARD.match(name)
    return (m.group(1), int(m.group(2))) if m else None


def is_metadata_or_temporary(name: str) -> bool:
    """Files that dataset discovery ignores: ``_``-metadata and ``.``-temporaries."""
    return name.startswith(("_", "."))


def check_component(value: object, what: str, source: str = "") -> str:
    """``value`` if it is safe as one path component (scene id, object id, split, robot), else DatasetError."""
    if not isinstance(value, str) or not _COMPONENT.match(value):
        where = f"{source}: " if source else ""
        raise DatasetError(f"{where}{what} {str(value)[:80]!r} is not a safe name (letters, digits, _ and - only)")
    return value


def inside(root: Path, *parts: str) -> Path:
    """``root / parts`` after proving the result stays inside ``root`` (DatasetError otherwise)."""
    base = Path(root).resolve()
    path = base.joinpath(*parts).resolve()
    if path == base or base not in path.parents:
        raise DatasetError(f"refusing to write {'/'.join(parts)!r}: it resolves outside {root}")
    return path
