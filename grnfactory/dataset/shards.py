"""Parquet shards: atomic writes, checksums, and reads that name the broken file.

A shard is written to ``.<name>.tmp-<pid>`` (hidden: dataset discovery skips it) and renamed into place only when complete, so a reader
never sees a half-written shard and an interrupted run leaves nothing that looks finished. Every
table carries ``grnfactory.schema`` (name) and ``grnfactory.schema_version`` in its Arrow metadata.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from grnfactory.errors import DatasetError

SCHEMA_NAME_KEY = b"grnfactory.schema"
SCHEMA_VERSION_KEY = b"grnfactory.schema_version"


def with_version(schema: pa.Schema, name: str, version: int) -> pa.Schema:
    """``schema`` with the grnfactory name/version metadata attached."""
    meta = dict(schema.metadata or {})
    meta[SCHEMA_NAME_KEY] = name.encode()
    meta[SCHEMA_VERSION_KEY] = str(version).encode()
    return schema.with_metadata(meta)


def sha256_of(path: Path, chunk: int = 1 << 20) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while block := f.read(chunk):
            h.update(block)
    return h.hexdigest()


def temporary_path(path: Path) -> Path:
    """Where ``path`` is written before its atomic rename: hidden, so no reader ever lists it."""
    return path.with_name(f".{path.name}.tmp-{os.getpid()}")


def write_atomic_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` via a temporary file + fsync + rename."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = temporary_path(path)
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def write_atomic_json(path: Path, obj: Any) -> None:
    """Atomic JSON write; NaN/inf are refused (ValueError) rather than written as invalid JSON."""
    write_atomic_bytes(path, (json.dumps(obj, indent=2, sort_keys=False, allow_nan=False) + "\n").encode())


def write_shard(path: Path, table: pa.Table) -> dict[str, Any]:
    """Write ``table`` atomically to ``path``; return ``{"file", "rows", "sha256", "bytes"}``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = temporary_path(path)
    pq.write_table(table, tmp, compression="zstd")
    with open(tmp, "rb") as f:
        os.fsync(f.fileno())
    os.replace(tmp, path)
    return {"file": path.name, "rows": table.num_rows, "sha256": sha256_of(path), "bytes": path.stat().st_size}


def read_shard(path: Path, schema_name: str, max_version: int, outdated: str = "") -> pa.Table:
    """Read a shard, checking it is a grnfactory table of ``schema_name`` we know how to read.

    Raises DatasetError naming the file when it is missing, truncated, corrupt or of another schema.
    ``outdated`` (what to do about it) is appended when the shard's version is older than ``max_version``
    and the reader reads no other (label shards: only the current version).
    """
    try:
        table = pq.read_table(path)
    except FileNotFoundError:
        raise DatasetError(f"{path}: shard is missing") from None
    except (pa.ArrowInvalid, pa.ArrowException, OSError) as exc:
        raise DatasetError(f"{path}: corrupt or truncated shard ({str(exc).splitlines()[0]})") from None
    meta = table.schema.metadata or {}
    name = meta.get(SCHEMA_NAME_KEY, b"").decode()
    if name != schema_name:
        raise DatasetError(f"{path}: expected a {schema_name!r} shard, found {name or 'no grnfactory schema'!r}")
    try:
        version = int(meta.get(SCHEMA_VERSION_KEY, b"0"))
    except ValueError:
        raise DatasetError(f"{path}: unreadable schema version") from None
    if outdated and 1 <= version < max_version:
        raise DatasetError(
            f"{path} was written with {schema_name} schema v{version}; this grnfactory reads v{max_version}: {outdated}"
        )
    if not 1 <= version <= max_version:
        raise DatasetError(
            f"{path}: schema version {version} is not supported (this grnfactory reads <= {max_version})"
        )
    return table


def remove_stale_temporaries(directory: Path) -> list[Path]:
    """Delete leftovers ``*.tmp-<pid>`` of interrupted writes; return what was removed."""
    removed = []
    if directory.is_dir():
        for p in directory.rglob("*.tmp-*"):
            p.unlink(missing_ok=True)
            removed.append(p)
    return removed
