"""Dataset signatures (what must agree to merge) and the manifests the toolkit fills.

The signature of a dataset comes from its checked scene manifest and labels manifests
(:mod:`grnfactory.dataset.manifest`, read through :class:`~grnfactory.dataset.reader.Dataset`):

- scene schema name and version; the scene robot;
- the recipe family: with a recipe, its name together with its content except ``splits`` and
  ``shard_size`` (the same scene distribution, any split sizes or seeds); an imported set (no
  recipe) by the recipe name of its scenes;
- the labelled robots, with their label schema version and annotation parameters (labels made with
  another planner budget are another label set).

Manifests written by merge / split / import (the whole output is staged, then renamed into place):

- ``DIR/_manifest.json`` (:class:`SceneManifest`): the recipe of the inputs (None for an imported set);
- ``labels/<robot>/_manifest.json`` (:class:`LabelsManifest`) in annotate's layout (one entry per
  complete chunk of ``scenes_per_shard`` scenes, with the scene shards it was made from), so
  ``annotate`` resumes on the result and redoes only the chunks that are missing labels;
- ``DIR/_toolkit.json``: which command made the set from what (provenance).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pyarrow.parquet as pq

from grnfactory.dataset import layout
from grnfactory.dataset.labels_io import LABELS_SCHEMA_NAME, LABELS_SCHEMA_VERSION
from grnfactory.dataset.manifest import (
    LabelShardEntry,
    LabelsManifest,
    SceneManifest,
    SceneShardEntry,
    SplitInfo,
    package_versions,
)
from grnfactory.dataset.reader import Dataset
from grnfactory.dataset.scenes_io import SCENES_SCHEMA_NAME
from grnfactory.dataset.shards import sha256_of, write_atomic_json
from grnfactory.errors import DatasetError

DEFAULT_SCENES_PER_LABEL_SHARD = 32  # annotate's default chunk, used when an input records none
_NOT_FAMILY = ("splits", "shard_size")


def generate_manifest(root: Path) -> SceneManifest:
    """The checked scene manifest ``DIR/_manifest.json``."""
    return SceneManifest.read(Path(root))


def labels_manifest(root: Path, robot: str) -> LabelsManifest | None:
    """The checked labels manifest of ``robot`` (None if ``labels/<robot>`` has none)."""
    return LabelsManifest.read(Path(root), robot)


@dataclass(frozen=True)
class Signature:
    """What must agree for two datasets to be merged (see :func:`incompatibility`)."""

    root: str
    scene_schema: tuple[str, int]
    recipe_name: str
    recipe_content: str | None  # canonical JSON of the recipe minus splits/shard_size, if known
    robot: str
    label_schemas: tuple[tuple[str, str, int], ...]  # (robot, schema name, version), sorted
    label_params: tuple[tuple[str, str | None], ...]  # (robot, canonical JSON of params or None)

    @property
    def label_robots(self) -> tuple[str, ...]:
        return tuple(r for r, _, _ in self.label_schemas)


def signature(root: Path) -> Signature:
    """Read the signature of a dataset directory (DatasetError if it is itself inconsistent)."""
    ds = Dataset(Path(root))
    m = ds.manifest
    if not m.shard_entries():
        raise DatasetError(f"{root}: no scene shards")
    content = None
    if m.recipe is not None:
        content = json.dumps({k: v for k, v in m.recipe.items() if k not in _NOT_FAMILY}, sort_keys=True)
    labels: list[tuple[str, str, int]] = []
    params: list[tuple[str, str | None]] = []
    for robot in ds.label_robots():
        lm = ds.labels_manifest(robot)
        labels.append((robot, LABELS_SCHEMA_NAME, LABELS_SCHEMA_VERSION))
        params.append((robot, json.dumps(lm.params, sort_keys=True)))
    return Signature(
        str(root),
        (SCENES_SCHEMA_NAME, m.scene_schema_version),
        m.recipe_name,
        content,
        m.robot,
        tuple(labels),
        tuple(params),
    )


def _first_difference(a: str, b: str) -> str:
    da, db = json.loads(a), json.loads(b)
    keys = sorted(set(da) | set(db))
    return next((k for k in keys if da.get(k) != db.get(k)), "?")


def incompatibility(a: Signature, b: Signature) -> str | None:
    """Why datasets ``a`` and ``b`` cannot be combined, or None if they can."""
    if a.scene_schema != b.scene_schema:
        return f"scene schema {a.scene_schema[0]} v{a.scene_schema[1]} in {a.root} vs v{b.scene_schema[1]} in {b.root}"
    if a.robot != b.robot:
        return f"scene robot {a.robot!r} in {a.root} vs {b.robot!r} in {b.root}"
    if a.recipe_name != b.recipe_name:
        return f"recipe family {a.recipe_name!r} in {a.root} vs {b.recipe_name!r} in {b.root}"
    if (a.recipe_content is None) != (b.recipe_content is None):
        has, lacks = (a, b) if a.recipe_content is not None else (b, a)
        return f"{has.root} has a generate manifest (recipe {has.recipe_name!r}), {lacks.root} has none"
    if a.recipe_content != b.recipe_content:
        key = _first_difference(a.recipe_content, b.recipe_content)  # type: ignore[arg-type]
        return f"recipe {a.recipe_name!r} differs between {a.root} and {b.root} (section {key!r})"
    if a.label_robots != b.label_robots:
        return f"labelled robots [{', '.join(a.label_robots)}] in {a.root} vs [{', '.join(b.label_robots)}] in {b.root}"
    for (r, _, va), (_, _, vb) in zip(a.label_schemas, b.label_schemas):
        if va != vb:
            return f"label schema for {r!r} v{va} in {a.root} vs v{vb} in {b.root}"
    for (r, pa_), (_, pb) in zip(a.label_params, b.label_params):
        if pa_ != pb:
            what = "recorded" if pa_ is None or pb is None else _first_difference(pa_, pb)
            return f"annotation params for {r!r} differ between {a.root} and {b.root} ({what!r})"
    return None


# --- writing -----------------------------------------------------------------------------------
def _listed_scene_shards(root: Path, split: str) -> list[Path]:
    """The scene shards this toolkit command wrote into ``root`` for ``split``, in shard order."""
    d = layout.scenes_dir(root, split)
    found = [(layout.parse_scene_shard_name(p.name), p) for p in d.iterdir()] if d.is_dir() else []
    return [p for parsed, p in sorted((k, p) for k, p in found if k is not None and k[0] == split)]


def _scene_entry(root: Path, p: Path) -> SceneShardEntry:
    t = pq.read_table(p, columns=["index", "objects"])
    idx = t.column("index").to_pylist()
    movable = sum(sum(1 for o in objs if not o["fixed"]) for objs in t.column("objects").to_pylist())
    return SceneShardEntry(
        file=p.relative_to(root).as_posix(),
        rows=t.num_rows,
        first_index=idx[0] if idx else 0,
        last_index=idx[-1] if idx else -1,
        movable_objects=movable,
        sha256=sha256_of(p),
        bytes=p.stat().st_size,
    )


def write_generate_manifest(root: Path, template: SceneManifest | None, shard_size: int | None = None) -> SceneManifest:
    """``DIR/_manifest.json`` for the scene shards now in ``root``.

    ``template`` is the first input's manifest: recipe, robot and seed come from it (None: an
    imported set, recipe None, name and robot from the scenes); counts, shards and each split's
    ``first_scene_seed`` (the seed of its ``scene_0``) from the shards; a split's ``seed`` is the
    recipe's seed for that split name (nominal after a merge or a re-split, whose scenes keep their
    own seeds; ``_toolkit.json`` says where they came from).
    """
    root = Path(root)
    recipe = template.recipe if template is not None else None
    splits: dict[str, SplitInfo] = {}
    names: set[tuple[str, str]] = set()
    for s in layout.SPLITS:
        paths = _listed_scene_shards(root, s)
        if not paths:
            continue
        entries = tuple(_scene_entry(root, p) for p in paths)
        t = pq.read_table(paths[0], columns=["seed", "recipe", "robot"])
        first_seed = t.column("seed")[0].as_py() if t.num_rows else 0
        names.update(zip(t.column("recipe").to_pylist(), t.column("robot").to_pylist()))
        split_seed = ((recipe or {}).get("splits", {}).get(s) or {}).get("seed")
        if split_seed is None and template is not None and s in template.splits:
            split_seed = template.splits[s].seed
        splits[s] = SplitInfo(sum(e.rows for e in entries), int(split_seed or 0), max(0, int(first_seed)), entries)
    if template is not None:
        recipe_name, robot = template.recipe_name, template.robot
        size = int(template.shard_size if shard_size is None else shard_size)
    else:
        if len(names) != 1:
            raise DatasetError(f"{root}: scenes of several recipes or robots {sorted(names)}")
        recipe_name, robot = next(iter(names))
        size = int(shard_size or max((e.rows for v in splits.values() for e in v.shards), default=1) or 1)
    m = SceneManifest(
        recipe_name=recipe_name,
        robot=robot,
        recipe=recipe,
        seed=template.seed if template is not None else None,
        shard_size=size,
        splits=splits,
        package_versions=package_versions(),
    )
    m.write(root)
    return m


def write_labels_manifest(
    root: Path, robot: str, scenes_per_shard: int, template: LabelsManifest | dict[str, Any] | None
) -> LabelsManifest:
    """``labels/<robot>/_manifest.json`` in annotate's layout for the label shards now in ``root``.

    Needs the scene manifest (written first). Label shard k of a split must hold the scenes at
    positions [k*C, (k+1)*C) of that split (C = ``scenes_per_shard``) with a row for every movable
    object; only such shards get an entry, and ``complete`` is true only if every chunk of every
    split has one. ``template`` (a manifest or a dict with ``params``, ``dense_resolution_rad``,
    ``seeding``) gives the annotation parameters.
    """
    from grnfactory import __version__

    root = Path(root)
    ds = Dataset(root)
    if isinstance(template, LabelsManifest):
        tmpl: dict[str, Any] = {
            "params": template.params,
            "dense_resolution_rad": template.dense_resolution_rad,
            "seeding": template.seeding,
        }
    else:
        tmpl = dict(template or {})
    # annotate's chunks are positional: chunk k = the scenes at positions [k*C, (k+1)*C) of a split
    order: dict[str, list[str]] = {}
    n_movable: dict[tuple[str, str], int] = {}
    for s in ds.splits:
        for e in ds.scene_entries(s):
            t = pq.read_table(root / e.file, columns=["scene_id", "objects"])
            for sid, objs in zip(t.column("scene_id").to_pylist(), t.column("objects").to_pylist()):
                order.setdefault(s, []).append(sid)
                n_movable[(s, sid)] = sum(1 for o in objs if not o["fixed"])
    shards: dict[str, LabelShardEntry] = {}
    d = layout.labels_dir(root, robot)
    for p in sorted(d.iterdir()) if d.is_dir() else []:
        parsed = layout.parse_label_shard_name(p.name)
        if parsed is None:
            continue
        split, k = parsed
        t = pq.read_table(p, columns=["scene_id", "status"])
        ids = t.column("scene_id").to_pylist()
        expect_ids = order.get(split, [])[k * scenes_per_shard : (k + 1) * scenes_per_shard]
        seen = list(dict.fromkeys(ids))
        # a chunk's first scenes only (annotate --limit) is kept: annotate extends such a shard
        if not seen or seen != expect_ids[: len(seen)] or t.num_rows != sum(n_movable[(split, i)] for i in seen):
            p.unlink()  # not a chunk annotate could have written: it redoes it (an unlisted shard is never read)
            continue
        expect_ids = seen
        start = k * scenes_per_shard
        entry = LabelShardEntry(
            file=p.name,
            rows=t.num_rows,
            sha256=sha256_of(p),
            bytes=p.stat().st_size,
            split=split,
            shard=k,
            n_scenes=len(expect_ids),
            first_scene=expect_ids[0],
            last_scene=expect_ids[-1],
            errors=sum(v == "error" for v in t.column("status").to_pylist()),
            scene_shards=ds.scene_sources(split, start, start + len(expect_ids)),
        )
        shards[entry.key] = entry
    chunks = sum(-(-len(v) // scenes_per_shard) for v in order.values())
    full = all(
        e.n_scenes == min(scenes_per_shard, len(order[e.split]) - e.shard * scenes_per_shard) for e in shards.values()
    )
    m = LabelsManifest(
        robot=robot,
        params=tmpl.get("params") or {},
        scenes_per_shard=scenes_per_shard,
        shards=dict(sorted(shards.items())),
        complete=len(shards) == chunks and full,
        grnfactory_version=__version__,
        dense_resolution_rad=tmpl.get("dense_resolution_rad"),
        seeding=tmpl.get("seeding"),
    )
    m.write(root)
    return m


def write_toolkit_record(root: Path, record: dict[str, Any]) -> None:
    write_atomic_json(layout.toolkit_path(Path(root)), record)


def scenes_per_label_shard(root: Path, robot: str) -> int:
    """The chunk size C recorded by a dataset's labels manifest (annotate's default if none)."""
    lm = labels_manifest(root, robot)
    return lm.scenes_per_shard if lm is not None else DEFAULT_SCENES_PER_LABEL_SHARD


def write_dataset_manifests(
    root: Path,
    created_by: str,
    generate_template: SceneManifest | None,
    label_templates: Mapping[str, tuple[int, LabelsManifest | dict[str, Any] | None]],
    provenance: dict[str, Any],
    shard_size: int | None = None,
) -> None:
    """Every manifest of a dataset built by the toolkit: the scene manifest first (the labels
    manifests record its checksums), then the labels manifests and the provenance record."""
    write_generate_manifest(root, generate_template, shard_size)
    for robot, (c, tmpl) in label_templates.items():
        write_labels_manifest(root, robot, c, tmpl)
    write_toolkit_record(root, {"created_by": created_by, **provenance})
