"""Scene shards: the explicit Arrow schema of :class:`~grnfactory.scene.Scene` rows.

Schema ``grnfactory.scenes`` version 1 (documented in ``schemas/scene.schema.json``): one row per
scene, its objects as an ordered list of structs (base first, movable last). Units, frames and the
pose order are in each field's Arrow metadata (``unit``, ``frame``, ``order``). Reading a dataset's
shards (manifest, checksums, ids) is :mod:`grnfactory.dataset.reader`'s job.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import pyarrow as pa

from grnfactory.dataset.shards import read_shard, with_version, write_shard
from grnfactory.errors import DatasetError, SceneError
from grnfactory.scene import Scene

SCENES_SCHEMA_NAME = "grnfactory.scenes"
SCENES_SCHEMA_VERSION = 1

_POSE_ORDER = "x, y, z, yaw (box centre; rotation about +z)"
_OBJECT = pa.struct(
    [
        pa.field("id", pa.string(), nullable=False),
        pa.field("kind", pa.string(), nullable=False),
        pa.field(
            "dimensions",
            pa.list_(pa.float64(), 3),
            nullable=False,
            metadata={b"unit": b"m", b"order": b"full extents l, w, h along the local x, y, z axes"},
        ),
        pa.field(
            "pose",
            pa.list_(pa.float64(), 4),
            nullable=False,
            metadata={b"unit": b"m, m, m, rad", b"order": _POSE_ORDER.encode(), b"frame": b"frame_id's object"},
        ),
        pa.field(
            "abs_pose",
            pa.list_(pa.float64(), 4),
            nullable=False,
            metadata={
                b"unit": b"m, m, m, rad",
                b"order": _POSE_ORDER.encode(),
                b"frame": b"robot base frame (+x forward, +z up, z = 0 on the base top)",
            },
        ),
        pa.field("frame_id", pa.string(), nullable=False),
        pa.field("fixed", pa.bool_(), nullable=False),
        pa.field("support", pa.bool_(), nullable=False),
        pa.field("structure", pa.string()),
        pa.field("placement", pa.string()),
    ]
)

SCENES_SCHEMA: pa.Schema = with_version(
    pa.schema(
        [
            pa.field("scene_id", pa.string(), nullable=False),
            pa.field("recipe", pa.string(), nullable=False),
            pa.field("robot", pa.string(), nullable=False),
            pa.field("split", pa.string(), nullable=False),
            pa.field("index", pa.int64(), nullable=False),
            pa.field("seed", pa.int64(), nullable=False),
            pa.field("objects", pa.list_(_OBJECT), nullable=False),
        ]
    ),
    SCENES_SCHEMA_NAME,
    SCENES_SCHEMA_VERSION,
)


def scenes_to_table(scenes: Iterable[Scene]) -> pa.Table:
    return pa.Table.from_pylist([s.to_dict() for s in scenes], schema=SCENES_SCHEMA)


def table_to_scenes(table: pa.Table, source: str = "<table>") -> list[Scene]:
    missing = [f.name for f in SCENES_SCHEMA if f.name not in table.column_names]
    if missing:
        raise DatasetError(f"{source}: missing scene columns {missing}")
    try:
        return [Scene.from_dict(d) for d in table.to_pylist()]
    except SceneError as exc:
        raise DatasetError(f"{source}: {exc}") from None


def write_scene_shard(path: Path, scenes: Iterable[Scene]) -> dict[str, Any]:
    """Write one scene shard atomically; returns the manifest entry (file, rows, sha256, bytes)."""
    return write_shard(path, scenes_to_table(scenes))


def read_scene_shard(path: Path) -> list[Scene]:
    return table_to_scenes(read_shard(path, SCENES_SCHEMA_NAME, SCENES_SCHEMA_VERSION), source=str(path))


# --- dataset-level conveniences: all go through the checked reader -------------------------------
def scene_shard_paths(root: Path, split: str | None = None) -> list[Path]:
    """The scene shards the scene manifest lists (of ``split``, or all), in split then shard order."""
    from grnfactory.dataset.reader import Dataset

    ds = Dataset(root)
    return [ds.root / e.file for e in ds.scene_entries(split)]


def iter_scenes(root: Path, split: str | None = None) -> Iterator[Scene]:
    """Every scene of a dataset directory, checked (one shard in memory at a time)."""
    from grnfactory.dataset.reader import Dataset

    return Dataset(root).iter_scenes(split)


def find_scene(root: Path, scene_id: str, split: str | None = None) -> Scene:
    """The scene ``scene_id`` (of ``split``, or of the first split that has it); DatasetError if absent."""
    from grnfactory.dataset.reader import Dataset

    return Dataset(root).find_scene(scene_id, split)
