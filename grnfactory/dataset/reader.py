"""The one checked reader of a dataset directory: every command reads scenes and labels through it.

:class:`Dataset` reads exactly the shards the manifests list (:mod:`grnfactory.dataset.manifest`) and,
before a row is used, proves:

- no extra file in a shard folder (a ``…-copy.parquet`` is refused, not read as data);
- each shard has the recorded size and sha256, its grnfactory schema and version, every column of the
  declared type without forbidden nulls, and the recorded number of rows;
- ids that become path components (scene ids, object ids, split, robot) are safe names; scenes sit in
  their split at the listed indices; numbers (poses, dimensions, times, trajectories) are finite and
  within physical bounds;
- a label shard was made from the scene shards as they are now (their sha256 is recorded in the
  labels manifest and in the shard) and holds exactly one row per movable object of its chunk of
  scenes: no duplicate, no row for a nonexistent object, no movable object left out.

Every failure is one :class:`~grnfactory.errors.DatasetError` line naming the file.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pyarrow as pa
import pyarrow.compute as pc

from grnfactory.dataset import labels_io, layout, scenes_io
from grnfactory.dataset.manifest import LabelShardEntry, LabelsManifest, SceneManifest, SceneShardEntry, SceneSource
from grnfactory.dataset.shards import read_shard, sha256_of
from grnfactory.errors import DatasetError
from grnfactory.labels import ObjectAnnotation
from grnfactory.scene import Scene

#: bounds of a plausible scene, in metres / radians: beyond them a number is corrupt, not a scene
MAX_COORDINATE_M = 1e4
MAX_ANGLE_RAD = 1e4
MAX_TIME_S = 1e9
MAX_JOINT = 1e3


# --- table checks ----------------------------------------------------------------------------------
def _nested_nulls(arr: pa.Array, typ: pa.DataType) -> int:
    """Nulls inside the items of a list/struct/map column that its declared type does not allow."""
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


def _same_type(a: pa.DataType, b: pa.DataType) -> bool:
    # Parquet may rename list item fields ("item" vs "element"); compare structure, not names.
    if a.equals(b):
        return True
    if pa.types.is_list(a) and pa.types.is_list(b):
        return _same_type(a.value_type, b.value_type)
    if pa.types.is_fixed_size_list(a) and pa.types.is_fixed_size_list(b):
        return a.list_size == b.list_size and _same_type(a.value_type, b.value_type)
    if pa.types.is_struct(a) and pa.types.is_struct(b):
        return a.num_fields == b.num_fields and all(
            a.field(i).name == b.field(i).name and _same_type(a.field(i).type, b.field(i).type)
            for i in range(a.num_fields)
        )
    return False


def _strict_labels_schema() -> pa.Schema:
    """LABELS_SCHEMA with every struct member required: the record cannot hold a null there."""
    fields = []
    for f in labels_io.LABELS_SCHEMA:
        if pa.types.is_list(f.type) and pa.types.is_struct(f.type.value_type):
            item = f.type.value_type
            f = f.with_type(pa.list_(pa.struct([item.field(i).with_nullable(False) for i in range(item.num_fields)])))
        fields.append(f)
    return pa.schema(fields)


def check_table(table: pa.Table, schema: pa.Schema, source: str) -> None:
    """Raise DatasetError naming ``source`` and the column if ``table`` does not match ``schema``
    (present, same Arrow type, no nulls where not nullable, none inside list items or required
    struct members)."""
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


def _flat_floats(col: pa.ChunkedArray) -> pa.Array:
    arrs = [c for c in col.chunks]
    out = pa.concat_arrays(arrs) if arrs else pa.array([], pa.float64())
    while pa.types.is_list(out.type) or pa.types.is_fixed_size_list(out.type):
        out = out.flatten()
    return out


def check_numbers(values: pa.Array, what: str, source: str, low: float, high: float) -> None:
    """DatasetError unless every value is finite and in [low, high]."""
    if len(values) == 0:
        return
    bad = pc.invert(pc.is_finite(values))
    n_bad = pc.sum(bad).as_py() or 0
    if n_bad:
        raise DatasetError(f"{source}: {what}: {n_bad} value(s) are NaN or infinite")
    lo, hi = pc.min(values).as_py(), pc.max(values).as_py()
    if lo < low or hi > high:
        v = lo if lo < low else hi
        raise DatasetError(f"{source}: {what}: value {v:g} is outside [{low:g}, {high:g}]")


def _check_scene_numbers(table: pa.Table, source: str) -> None:
    objs = pa.concat_arrays(table.column("objects").chunks).flatten() if table.num_rows else None
    if objs is None or len(objs) == 0:
        return
    check_numbers(_flat_floats(pa.chunked_array([objs.field("dimensions")])), "dimensions (m)", source, 0.0, 1e3)
    for name in ("pose", "abs_pose"):
        poses = objs.field(name).flatten()  # x, y, z, yaw per object
        n = len(poses) // 4
        xyz = pc.take(poses, pa.array([4 * i + j for i in range(n) for j in range(3)], pa.int64()))
        yaw = pc.take(poses, pa.array([4 * i + 3 for i in range(n)], pa.int64()))
        check_numbers(xyz, f"{name} x, y, z (m)", source, -MAX_COORDINATE_M, MAX_COORDINATE_M)
        check_numbers(yaw, f"{name} yaw (rad)", source, -MAX_ANGLE_RAD, MAX_ANGLE_RAD)


def _check_label_numbers(table: pa.Table, source: str) -> None:
    for name in ("planning_time_s", "planner_budget_s"):
        check_numbers(_flat_floats(table.column(name)), name, source, 0.0, MAX_TIME_S)
    st = table.column("stage_times_s")
    if table.num_rows:
        values = pa.concat_arrays(st.chunks).flatten().field("value")
        check_numbers(values, "stage_times_s", source, 0.0, MAX_TIME_S)
    check_numbers(_flat_floats(table.column("trajectory")), "trajectory", source, -MAX_JOINT, MAX_JOINT)


# --- the reader --------------------------------------------------------------------------------------
class Dataset:
    """A dataset directory opened for checked reading (the scene manifest is read and checked here)."""

    def __init__(self, root: Path, check_files: bool = True) -> None:
        """``check_files=False`` skips the stray-file check (``validate`` lists such files itself)."""
        self.root = Path(root)
        if not self.root.is_dir():
            raise DatasetError(f"{self.root}: not a dataset directory")
        self.manifest = SceneManifest.read(self.root)
        layout.check_component(self.manifest.robot, "robot", str(layout.manifest_path(self.root)))
        self._labels: dict[str, LabelsManifest] = {}
        self._index: dict[str, list[tuple[str, tuple[str, ...]]]] = {}  # scene shard file -> its scenes' ids
        if check_files:
            self._check_scene_files()

    # --- scenes ------------------------------------------------------------------------------
    @property
    def splits(self) -> list[str]:
        return list(self.manifest.splits)

    def _check_scene_files(self) -> None:
        listed = {e.file for e in self.manifest.shard_entries()}
        sroot = self.root / layout.SCENES_DIR
        if not sroot.is_dir():
            if listed:
                raise DatasetError(f"{sroot}: missing (the scene manifest lists {len(listed)} shards)")
            return
        for p in sorted(sroot.rglob("*")):
            if p.is_dir() or layout.is_metadata_or_temporary(p.name):
                continue
            rel = p.relative_to(self.root).as_posix()
            if rel not in listed:
                raise DatasetError(
                    f"{p}: not listed in {layout.MANIFEST} (a stray or copied file is never read as data): remove it"
                )

    def scene_entries(self, split: str | None = None) -> list[SceneShardEntry]:
        if split is not None and split not in layout.SPLITS:
            raise DatasetError(f"unknown split {split!r} (splits: {', '.join(layout.SPLITS)})")
        return self.manifest.shard_entries(split)

    def _verified_file(self, path: Path, size: int, sha256: str, what: str) -> None:
        if not path.is_file():
            raise DatasetError(f"{path}: {what} listed in the manifest is missing")
        if path.stat().st_size != size or sha256_of(path) != sha256:
            raise DatasetError(f"{path}: {what} does not match its manifest checksum (modified, replaced or corrupt)")

    def read_scene_entry(self, entry: SceneShardEntry) -> list[Scene]:
        """The scenes of one listed shard, every check of the module docstring applied."""
        path = self.root / entry.file
        self._verified_file(path, entry.bytes, entry.sha256, "scene shard")
        table = read_shard(path, scenes_io.SCENES_SCHEMA_NAME, scenes_io.SCENES_SCHEMA_VERSION)
        src = str(path)
        check_table(table, scenes_io.SCENES_SCHEMA, src)
        if table.num_rows != entry.rows:
            raise DatasetError(f"{src}: {table.num_rows} rows, the manifest says {entry.rows}")
        _check_scene_numbers(table, src)
        scenes = scenes_io.table_to_scenes(table, source=src)
        self._index.setdefault(entry.file, [(sc.scene_id, tuple(o.id for o in sc.movable)) for sc in scenes])
        split = entry.split
        for k, s in enumerate(scenes):
            layout.check_component(s.scene_id, "scene id", src)
            for o in s.objects:
                layout.check_component(o.id, "object id", f"{src}: {s.scene_id}")
            layout.check_component(s.robot, "robot", f"{src}: {s.scene_id}")
            if s.split != split:
                raise DatasetError(f"{src}: {s.scene_id} belongs to split {s.split!r}, not {split!r}")
            if s.recipe != self.manifest.recipe_name:
                raise DatasetError(
                    f"{src}: {s.scene_id} comes from recipe {s.recipe!r}, the manifest says {self.manifest.recipe_name!r}"
                )
            if s.robot != self.manifest.robot:
                raise DatasetError(
                    f"{src}: {s.scene_id} is for robot {s.robot!r}, the manifest says {self.manifest.robot!r}"
                )
            if s.index != entry.first_index + k or s.scene_id != f"scene_{s.index}":
                raise DatasetError(
                    f"{src}: row {k} is {s.scene_id} (index {s.index}), expected scene_{entry.first_index + k}"
                )
        return scenes

    def iter_scene_shards(self, split: str | None = None) -> Iterator[tuple[Path, list[Scene]]]:
        """(path, scenes) per listed scene shard, split then shard order; DatasetError if none."""
        entries = self.scene_entries(split)
        if not entries:
            raise DatasetError(f"{self.root}: no scene shards{'' if split is None else f' for split {split!r}'}")
        for e in entries:
            scenes = self.read_scene_entry(e)
            yield self.root / e.file, scenes

    def iter_scenes(self, split: str | None = None) -> Iterator[Scene]:
        for _, scenes in self.iter_scene_shards(split):
            yield from scenes

    def find_scene(self, scene_id: str, split: str | None = None) -> Scene:
        for s in self.iter_scenes(split):
            if s.scene_id == scene_id:
                return s
        raise DatasetError(f"{self.root}: no scene {scene_id!r}{'' if split is None else f' in split {split!r}'}")

    def chunk_index(self, split: str, start: int, stop: int) -> list[tuple[str, tuple[str, ...]]]:
        """(scene id, movable object ids) of the scenes at positions [start, stop) of ``split``, read
        (checked) from the shards that hold them only; cached per shard."""
        out: list[tuple[str, tuple[str, ...]]] = []
        pos = 0
        for e in self.scene_entries(split):
            if pos < stop and start < pos + e.rows:
                if e.file not in self._index:
                    self._index[e.file] = self._read_index(e)
                rows = self._index[e.file]
                out += rows[max(0, start - pos) : max(0, stop - pos)]
            pos += e.rows
        return out

    def _read_index(self, entry: SceneShardEntry) -> list[tuple[str, tuple[str, ...]]]:
        """(scene id, movable ids) of a listed shard from its verified columns, without decoding the
        scenes (their full checks run when the scenes themselves are read)."""
        path = self.root / entry.file
        self._verified_file(path, entry.bytes, entry.sha256, "scene shard")
        table = read_shard(path, scenes_io.SCENES_SCHEMA_NAME, scenes_io.SCENES_SCHEMA_VERSION)
        check_table(table, scenes_io.SCENES_SCHEMA, str(path))
        if table.num_rows != entry.rows:
            raise DatasetError(f"{path}: {table.num_rows} rows, the manifest says {entry.rows}")
        objs = table.column("objects").combine_chunks()
        flat = objs.flatten()
        ids, fixed = flat.field("id").to_pylist(), flat.field("fixed").to_pylist()
        offsets = objs.offsets.to_pylist()
        sids = table.column("scene_id").to_pylist()
        for i, sid in enumerate(sids):
            layout.check_component(sid, "scene id", str(path))
            for j in range(offsets[i], offsets[i + 1]):
                layout.check_component(ids[j], "object id", f"{path}: {sid}")
        return [
            (sid, tuple(ids[j] for j in range(offsets[i], offsets[i + 1]) if not fixed[j]))
            for i, sid in enumerate(sids)
        ]

    def scene_sources(self, split: str, start: int, stop: int) -> tuple[SceneSource, ...]:
        """The listed scene shards holding positions [start, stop) of ``split``, with their sha256."""
        out, pos = [], 0
        for e in self.scene_entries(split):
            if pos < stop and start < pos + e.rows:
                out.append(SceneSource(e.file, e.sha256))
            pos += e.rows
        return tuple(out)

    # --- labels ------------------------------------------------------------------------------
    def label_robots(self) -> list[str]:
        """Robots with a non-empty labels folder, sorted."""
        d = self.root / layout.LABELS_DIR
        if not d.is_dir():
            return []
        return sorted(p.name for p in d.iterdir() if p.is_dir() and any(p.iterdir()))

    def labels_manifest(self, robot: str) -> LabelsManifest:
        """The checked labels manifest of ``robot`` (DatasetError if there is none or it is outdated)."""
        layout.check_component(robot, "robot")
        if robot not in self._labels:
            m = LabelsManifest.read(self.root, robot)
            if m is None:
                raise DatasetError(
                    f"{layout.labels_dir(self.root, robot)}: no labels manifest (run `grnfactory annotate` first)"
                )
            if m.robot != robot:
                raise DatasetError(f"{LabelsManifest.path(self.root, robot)}: labels are for robot {m.robot!r}")
            self._check_label_files(robot, m)
            self._labels[robot] = m
        return self._labels[robot]

    def _check_label_files(self, robot: str, m: LabelsManifest) -> None:
        listed = {e.file for e in m.shards.values()}
        for p in sorted(layout.labels_dir(self.root, robot).iterdir()):
            if layout.is_metadata_or_temporary(p.name):
                continue
            if p.name not in listed:
                hint = (
                    "an interrupted annotate: rerun it"
                    if layout.parse_label_shard_name(p.name)
                    else "a stray or copied file is never read as data: remove it"
                )
                raise DatasetError(f"{p}: not listed in {layout.MANIFEST} ({hint})")

    def label_entries(self, robot: str, split: str | None = None) -> list[LabelShardEntry]:
        m = self.labels_manifest(robot)
        order = {s: i for i, s in enumerate(layout.SPLITS)}
        entries = [e for e in m.shards.values() if split in (None, e.split)]
        return sorted(entries, key=lambda e: (order[e.split], e.shard))

    def check_label_sources(self, robot: str, entry: LabelShardEntry, scenes_per_shard: int | None = None) -> None:
        """DatasetError unless ``entry`` was made from the scene shards as the scene manifest lists them now.

        ``scenes_per_shard``: the labels' chunk size when the caller knows it (``annotate`` resuming a
        run: the labels folder may still hold the unlisted shard the interrupted run wrote last, which
        reading the checked manifest would refuse); else read from the labels manifest."""
        c = scenes_per_shard if scenes_per_shard is not None else self.labels_manifest(robot).scenes_per_shard
        start = entry.shard * c
        now = self.scene_sources(entry.split, start, start + entry.n_scenes)
        if tuple(entry.scene_shards) != now:
            was = {s.file: s.sha256 for s in entry.scene_shards}
            changed = sorted({s.file for s in now if was.get(s.file) != s.sha256} | (set(was) - {s.file for s in now}))
            raise DatasetError(
                f"{layout.labels_dir(self.root, robot) / entry.file}: stale labels, made from scene shards that have "
                f"changed or gone since ({', '.join(changed) or 'scene range'}): {labels_io.outdated_labels_hint(robot)}"
            )

    def read_label_entry(self, robot: str, entry: LabelShardEntry) -> list[ObjectAnnotation]:
        """The rows of one listed label shard, every check of the module docstring applied."""
        path = layout.labels_dir(self.root, robot) / entry.file
        src = str(path)
        self._verified_file(path, entry.bytes, entry.sha256, "label shard")
        self.check_label_sources(robot, entry)
        table = read_shard(
            path,
            labels_io.LABELS_SCHEMA_NAME,
            labels_io.LABELS_SCHEMA_VERSION,
            outdated=labels_io.outdated_labels_hint(robot),
        )
        embedded = labels_io.scene_sources_of(table)
        if embedded is not None and embedded != [s.to_dict() for s in entry.scene_shards]:
            raise DatasetError(f"{src}: records other scene shards than its manifest entry (copied from another set?)")
        check_table(table, _strict_labels_schema(), src)
        if table.num_rows != entry.rows:
            raise DatasetError(f"{src}: {table.num_rows} rows, the manifest says {entry.rows}")
        _check_label_numbers(table, src)
        try:
            anns = labels_io.table_to_annotations(table, source=src)
        except DatasetError as exc:
            msg = str(exc)
            raise DatasetError(msg if msg.startswith(src) else f"{src}: {msg}") from None
        c = self.labels_manifest(robot).scenes_per_shard
        chunk = self.chunk_index(entry.split, entry.shard * c, entry.shard * c + entry.n_scenes)
        if (
            len(chunk) != entry.n_scenes
            or not chunk
            or chunk[0][0] != entry.first_scene
            or chunk[-1][0] != entry.last_scene
        ):
            raise DatasetError(f"{src}: its scene range {entry.first_scene}..{entry.last_scene} is not in the scenes")
        expected = [(sid, oid) for sid, movable in chunk for oid in movable]
        got = [(a.scene_id, a.object_id) for a in anns]
        for a in anns:
            if a.robot != robot or a.split != entry.split:
                raise DatasetError(f"{src}: row {a.scene_id}/{a.object_id} is for {a.split}/{a.robot}")
        if got != expected:
            _explain_rows(src, got, expected)
        return anns

    def iter_label_shards(self, robot: str, split: str | None = None) -> Iterator[tuple[Path, list[ObjectAnnotation]]]:
        """(path, rows) per listed label shard of ``robot``, split then shard order."""
        for e in self.label_entries(robot, split):
            yield layout.labels_dir(self.root, robot) / e.file, self.read_label_entry(robot, e)

    def iter_annotations(self, robot: str, split: str | None = None) -> Iterator[ObjectAnnotation]:
        entries = self.label_entries(robot, split)
        if not entries:
            raise DatasetError(
                f"{self.root}: no label shards for robot {robot!r}{'' if split is None else f' and split {split!r}'}"
            )
        for e in entries:
            yield from self.read_label_entry(robot, e)


def _explain_rows(src: str, got: list[tuple[str, str]], expected: list[tuple[str, str]]) -> None:
    seen: set[tuple[str, str]] = set()
    want = set(expected)
    for k in got:
        if k in seen:
            raise DatasetError(f"{src}: duplicated label row {k[0]}/{k[1]}")
        if k not in want:
            raise DatasetError(f"{src}: label row {k[0]}/{k[1]} names no movable object of its scenes")
        seen.add(k)
    missing = [k for k in expected if k not in seen]
    if missing:
        raise DatasetError(
            f"{src}: no label row for movable object {missing[0][0]}/{missing[0][1]} ({len(missing)} missing)"
        )
    raise DatasetError(f"{src}: label rows are not in scene then object order")


def open_dataset(root: Path) -> Dataset:
    """:class:`Dataset` of ``root`` (DatasetError if it is no readable grnfactory dataset)."""
    return Dataset(root)
