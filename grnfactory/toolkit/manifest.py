"""Manifests the toolkit writes (import, merge, split) and the dataset signature it compares.

The toolkit trusts the shards over any manifest: the signature of a dataset (schema versions, scene
robot, recipe family, labelled robots) is read from the shards' Arrow metadata and their ``recipe`` /
``robot`` columns, so a dataset written by ``generate``/``annotate`` and one written by this toolkit
compare the same way. Manifests written here are plain JSON, written last and atomically:

``DIR/manifest.json``::

    {"schema": "grnfactory.manifest", "schema_version": 1, "created_by": "...", "recipe": "...",
     "recipe_family": "...", "robot": "...", "scene_schema": {"name": ..., "version": ...},
     "splits": {"train": {"n_scenes": N, "shards": [{"file", "rows", "sha256", "bytes"}, ...]}, ...},
     "provenance": [...]}

``DIR/labels/<robot>/manifest.json``: the same keys with ``label_schema`` and ``n_rows`` per split.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pyarrow.parquet as pq

from grnfactory.dataset import layout
from grnfactory.dataset.labels_io import LABELS_SCHEMA_NAME, label_shard_paths
from grnfactory.dataset.scenes_io import SCENES_SCHEMA_NAME, scene_shard_paths
from grnfactory.dataset.shards import SCHEMA_NAME_KEY, SCHEMA_VERSION_KEY, sha256_of, write_atomic_json
from grnfactory.errors import DatasetError

MANIFEST_SCHEMA = "grnfactory.manifest"
MANIFEST_VERSION = 1


def recipe_family(recipe: str) -> str:
    """The family a recipe belongs to for merging: its name (the same recipe, any seeds).

    Kept as one function so that a finer rule (e.g. from a recipe's own ``family`` field) has a
    single place to live.
    """
    return recipe


def _schema_of(path: Path) -> tuple[str, int]:
    try:
        meta = pq.read_schema(path).metadata or {}
    except Exception as exc:  # pyarrow raises several unrelated types for a broken footer
        raise DatasetError(f"{path}: corrupt or truncated shard ({str(exc).splitlines()[0]})") from None
    try:
        return meta.get(SCHEMA_NAME_KEY, b"").decode(), int(meta.get(SCHEMA_VERSION_KEY, b"0"))
    except ValueError:
        raise DatasetError(f"{path}: unreadable schema version") from None


@dataclass(frozen=True)
class Signature:
    """What must agree for two datasets to be merged (see :func:`incompatibility`)."""

    root: str
    scene_schema: tuple[str, int]
    recipe_family: str
    recipes: tuple[str, ...]
    robot: str
    label_schemas: tuple[tuple[str, str, int], ...]  # (robot, schema name, version), sorted

    @property
    def label_robots(self) -> tuple[str, ...]:
        return tuple(r for r, _, _ in self.label_schemas)


def signature(root: Path) -> Signature:
    """Read the signature of a dataset directory from its shards (DatasetError if inconsistent)."""
    root = Path(root)
    paths = scene_shard_paths(root)
    if not paths:
        raise DatasetError(f"{root}: no scene shards")
    schemas = {_schema_of(p) for p in paths}
    if len(schemas) != 1 or next(iter(schemas))[0] != SCENES_SCHEMA_NAME:
        raise DatasetError(f"{root}: scene shards of mixed or unknown schemas {sorted(schemas)}")
    recipes: set[str] = set()
    robots: set[str] = set()
    for p in paths:
        try:
            t = pq.read_table(p, columns=["recipe", "robot"])
        except Exception as exc:
            raise DatasetError(f"{p}: cannot read columns recipe/robot ({str(exc).splitlines()[0]})") from None
        recipes.update(t.column("recipe").to_pylist())
        robots.update(t.column("robot").to_pylist())
    families = {recipe_family(r) for r in recipes}
    if len(families) != 1:
        raise DatasetError(f"{root}: scenes of several recipe families {sorted(families)}")
    if len(robots) != 1:
        raise DatasetError(f"{root}: scenes for several robots {sorted(robots)}")
    labels: list[tuple[str, str, int]] = []
    ldir = root / layout.LABELS_DIR
    if ldir.is_dir():
        for rd in sorted(p for p in ldir.iterdir() if p.is_dir()):
            lpaths = label_shard_paths(root, rd.name)
            if not lpaths:
                continue
            ls = {_schema_of(p) for p in lpaths}
            if len(ls) != 1 or next(iter(ls))[0] != LABELS_SCHEMA_NAME:
                raise DatasetError(f"{rd}: label shards of mixed or unknown schemas {sorted(ls)}")
            name, version = next(iter(ls))
            labels.append((rd.name, name, version))
    return Signature(str(root), next(iter(schemas)), next(iter(families)), tuple(sorted(recipes)),
                     next(iter(robots)), tuple(labels))


def incompatibility(a: Signature, b: Signature) -> str | None:
    """Why datasets ``a`` and ``b`` cannot be combined, or None if they can."""
    if a.scene_schema != b.scene_schema:
        return f"scene schema {a.scene_schema[0]} v{a.scene_schema[1]} in {a.root} vs v{b.scene_schema[1]} in {b.root}"
    if a.robot != b.robot:
        return f"scene robot {a.robot!r} in {a.root} vs {b.robot!r} in {b.root}"
    if a.recipe_family != b.recipe_family:
        return f"recipe family {a.recipe_family!r} in {a.root} vs {b.recipe_family!r} in {b.root}"
    if a.label_robots != b.label_robots:
        return (f"labelled robots [{', '.join(a.label_robots)}] in {a.root} vs "
                f"[{', '.join(b.label_robots)}] in {b.root}")
    for (r, _, va), (_, _, vb) in zip(a.label_schemas, b.label_schemas):
        if va != vb:
            return f"label schema for {r!r} v{va} in {a.root} vs v{vb} in {b.root}"
    return None


def _entry(p: Path) -> dict[str, Any]:
    return {"file": p.name, "rows": pq.read_metadata(p).num_rows, "sha256": sha256_of(p), "bytes": p.stat().st_size}


def write_dataset_manifests(root: Path, created_by: str, provenance: list[dict[str, Any]] | None = None) -> None:
    """(Re)write ``DIR/manifest.json`` and every ``labels/<robot>/manifest.json`` from the shards."""
    root = Path(root)
    sig = signature(root)
    splits: dict[str, Any] = {}
    for s in layout.SPLITS:
        entries = [_entry(p) for p in scene_shard_paths(root, s)]
        if entries:
            splits[s] = {"n_scenes": sum(e["rows"] for e in entries), "shards": entries}
    common = {"schema": MANIFEST_SCHEMA, "schema_version": MANIFEST_VERSION, "created_by": created_by,
              "recipe": sig.recipes[0] if len(sig.recipes) == 1 else list(sig.recipes),
              "recipe_family": sig.recipe_family, "robot": sig.robot}
    for robot, name, version in sig.label_schemas:
        lsplits: dict[str, Any] = {}
        for s in layout.SPLITS:
            entries = [_entry(p) for p in label_shard_paths(root, robot, s)]
            if entries:
                lsplits[s] = {"n_rows": sum(e["rows"] for e in entries), "shards": entries}
        write_atomic_json(layout.labels_manifest_path(root, robot),
                          {**common, "robot": robot, "scene_robot": sig.robot,
                           "label_schema": {"name": name, "version": version}, "splits": lsplits})
    write_atomic_json(layout.manifest_path(root), {
        **common, "scene_schema": {"name": sig.scene_schema[0], "version": sig.scene_schema[1]},
        "splits": splits, "provenance": provenance or []})
