"""Checked shard reading for the toolkit: every column is verified before a row is decoded.

The base readers (:mod:`grnfactory.dataset.labels_io`, :mod:`~grnfactory.dataset.scenes_io`) check the
schema name and version. A shard written by other tools may still carry a column of the wrong type or
a null where the schema forbids one; decoding such a row would fail deep inside with an unhelpful
message. Here each column is compared with the declared schema first and the first problem is
reported as ``<file>: column <name>: <what is wrong>``.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TypeVar

import pyarrow as pa

from grnfactory.dataset import labels_io, layout, scenes_io
from grnfactory.dataset.shards import read_shard
from grnfactory.errors import DatasetError
from grnfactory.labels import ObjectAnnotation
from grnfactory.scene import Scene

T = TypeVar("T")


def _nested_nulls(arr: pa.Array, typ: pa.DataType) -> int:
    """Nulls inside the items of a list/struct/map column that its declared type does not allow
    (list items, map keys and values, non-nullable struct members); the top level excluded."""
    n = 0
    if pa.types.is_map(typ):
        n += arr.keys.null_count + arr.items.null_count
    elif pa.types.is_struct(typ):
        for i in range(typ.num_fields):
            f = typ.field(i)
            child = arr.field(i)
            if not f.nullable:
                n += child.null_count
            n += _nested_nulls(child, f.type)
    elif pa.types.is_list(typ) or pa.types.is_fixed_size_list(typ) or pa.types.is_large_list(typ):
        flat = arr.flatten()
        n += flat.null_count + _nested_nulls(flat, typ.value_type)
    return n


def _strict_labels_schema() -> pa.Schema:
    """LABELS_SCHEMA with the obstructor members (id, count) required: the record cannot hold a null
    there, although the Arrow struct declares them nullable."""
    fields = []
    for f in labels_io.LABELS_SCHEMA:
        if f.name.endswith("_obstructors"):
            item = f.type.value_type
            strict = pa.struct([item.field(i).with_nullable(False) for i in range(item.num_fields)])
            f = f.with_type(pa.list_(strict))
        fields.append(f)
    return pa.schema(fields)


def check_table(table: pa.Table, schema: pa.Schema, source: str) -> None:
    """Raise DatasetError naming ``source`` and the column if ``table`` does not match ``schema``.

    Checks, per declared field: present, same Arrow type (list item names and nullability
    ignored), no nulls where the field is not nullable, none inside list or map items or in
    non-nullable struct members.
    """
    for f in schema:
        if f.name not in table.column_names:
            raise DatasetError(f"{source}: column {f.name!r} is missing")
        col = table.column(f.name)
        if not _same_type(col.type, f.type):
            raise DatasetError(f"{source}: column {f.name!r} has type {col.type}, expected {f.type}")
        if not f.nullable and col.null_count:
            first = next(i for i, v in enumerate(col.is_null().to_pylist()) if v)
            raise DatasetError(f"{source}: column {f.name!r} has {col.null_count} null value(s) (first at row {first})")
        nested = sum(_nested_nulls(chunk, f.type) for chunk in col.chunks)
        if nested:
            raise DatasetError(f"{source}: column {f.name!r} has {nested} null value(s) inside its items")


def _same_type(a: pa.DataType, b: pa.DataType) -> bool:
    # Parquet may rename list item fields ("item" vs "element"); compare structure, not names.
    if a.equals(b):
        return True
    if pa.types.is_list(a) and pa.types.is_list(b):
        return _same_type(a.value_type, b.value_type)
    if pa.types.is_fixed_size_list(a) and pa.types.is_fixed_size_list(b):
        return a.list_size == b.list_size and _same_type(a.value_type, b.value_type)
    if pa.types.is_map(a) and pa.types.is_map(b):
        return _same_type(a.key_type, b.key_type) and _same_type(a.item_type, b.item_type)
    if pa.types.is_struct(a) and pa.types.is_struct(b):
        return a.num_fields == b.num_fields and all(
            a.field(i).name == b.field(i).name and _same_type(a.field(i).type, b.field(i).type)
            for i in range(a.num_fields)
        )
    return False


def read_scenes_checked(path: Path) -> list[Scene]:
    table = read_shard(path, scenes_io.SCENES_SCHEMA_NAME, scenes_io.SCENES_SCHEMA_VERSION)
    check_table(table, scenes_io.SCENES_SCHEMA, str(path))
    return scenes_io.table_to_scenes(table, source=str(path))


def read_labels_checked(path: Path) -> list[ObjectAnnotation]:
    table = read_shard(path, labels_io.LABELS_SCHEMA_NAME, labels_io.LABELS_SCHEMA_VERSION)
    check_table(table, _strict_labels_schema(), str(path))
    try:
        return labels_io.table_to_annotations(table, source=str(path))
    except DatasetError as exc:
        msg = str(exc)
        raise DatasetError(msg if msg.startswith(str(path)) else f"{path}: {msg}") from None


def label_robots(root: Path) -> list[str]:
    """Robots that have a label directory with at least one shard, sorted."""
    d = Path(root) / layout.LABELS_DIR
    if not d.is_dir():
        return []
    return sorted(p.name for p in d.iterdir() if p.is_dir() and any(p.glob("labels-*.parquet")))


def resolve_robot(root: Path, robot: str | None) -> str:
    """``robot`` if given (and labelled), else the only labelled robot; DatasetError otherwise."""
    robots = label_robots(root)
    if robot is not None:
        if robot not in robots:
            raise DatasetError(f"{root}: no labels for robot {robot!r} (labelled: {', '.join(robots) or 'none'})")
        return robot
    if not robots:
        raise DatasetError(f"{root}: no label shards (run grnfactory annotate first)")
    if len(robots) > 1:
        raise DatasetError(f"{root}: labels for several robots ({', '.join(robots)}); choose one with --robot")
    return robots[0]


def iter_scene_shards(root: Path, split: str | None = None) -> Iterator[tuple[Path, list[Scene]]]:
    """(path, scenes) per scene shard, in split then shard order; DatasetError if there are none."""
    paths = scenes_io.scene_shard_paths(Path(root), split)
    if not paths:
        raise DatasetError(f"{root}: no scene shards{'' if split is None else f' for split {split!r}'}")
    for p in paths:
        yield p, read_scenes_checked(p)


def iter_label_shards(
    root: Path, robot: str, split: str | None = None
) -> Iterator[tuple[Path, list[ObjectAnnotation]]]:
    """(path, annotations) per label shard of ``robot``, in split then shard order."""
    paths = labels_io.label_shard_paths(Path(root), robot, split)
    for p in paths:
        yield p, read_labels_checked(p)


@contextmanager
def staged_output(out: Path) -> Iterator[Path]:
    """Build a new output directory under a temporary name; rename it to ``out`` on success.

    ``out`` must not exist or be empty. On any error the temporary directory is removed, so a failed
    command leaves neither a half-written dataset nor anything that looks finished.
    """
    out = Path(out)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise DatasetError(f"{out}: output directory is not empty")
    tmp = out.with_name(f".{out.name}.tmp-{os.getpid()}")
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir(parents=True)
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    if out.exists():
        out.rmdir()
    os.replace(tmp, out)


def progress(items: Iterable[T], desc: str, unit: str, enabled: bool, total: int | None = None) -> Iterator[T]:
    """``items`` with a tqdm bar on stderr, closed whatever happens (an error line then starts clean)."""
    from grnfactory.progress import tqdm

    if total is None and hasattr(items, "__len__"):
        total = len(items)  # type: ignore[arg-type]
    with tqdm(total=total, desc=desc, unit=unit, disable=not enabled) as bar:
        for item in items:
            yield item
            bar.update()
