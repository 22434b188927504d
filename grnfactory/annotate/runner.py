"""``annotate_dataset``: the parallel, resumable annotation run over a dataset directory.

Layout: ``labels/<robot>/labels-<split>-<NNNNN>.parquet``, label shard k of a split holding the
scenes [k*C, (k+1)*C) of that split in scene-shard order (C = ``scenes_per_shard``, recorded in
the manifest), rows in scene then object order. A shard is written (atomically, by the parent
only) when all of its scenes are done, then ``labels/<robot>/_manifest.json`` is rewritten with its
checksum and the checksums of the scene shards it was made from (a chunk whose scene shards have
changed since is refused, with the ``--fresh`` hint; so is a label set of an older label schema).
A rerun skips every shard that the manifest lists with a matching checksum and scene
range (or a superset of it: a later run with a smaller ``--limit`` keeps every finished shard and
its rows, never cuts one down) and redoes the rest, so an interrupted run (SIGINT or SIGKILL) ends with exactly the rows of
an uninterrupted one. One scene is one work unit of the executor (:mod:`grnfactory.executor`: inline,
local pool or Ray); a scene whose worker crashes is retried by the executor, then split into one
unit per object, and an object that still crashes a worker becomes an error row.
"""

from __future__ import annotations

import os
import shutil
import time
from collections import deque
from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from grnfactory import __version__
from grnfactory.annotate.params import AnnotateParams, default_params
from grnfactory.annotate.worker import FAULT_ENV, annotate_scene_task, init_worker
from grnfactory.dataset import layout
from grnfactory.dataset.labels_io import outdated_labels_hint, write_label_shard
from grnfactory.dataset.manifest import LabelShardEntry, LabelsManifest
from grnfactory.dataset.reader import Dataset
from grnfactory.dataset.shards import remove_stale_temporaries, sha256_of
from grnfactory.errors import DatasetError
from grnfactory.executor import ExecutorSpec, Unit, WorkerInit, make_executor, run_units
from grnfactory.labels import AnnotationStatus, ObjectAnnotation
from grnfactory.robots.quiet import quiet_stdout
from grnfactory.scene import Scene

DEFAULT_SCENES_PER_SHARD = 32


@dataclass
class _Chunk:
    split: str
    shard: int
    scenes: list[Scene]
    results: dict[int, dict[str, ObjectAnnotation]] = field(default_factory=dict)  # scene index -> id -> row

    @property
    def key(self) -> str:
        return f"{self.split}-{self.shard:05d}"

    @property
    def n_objects(self) -> int:
        return sum(len(s.movable) for s in self.scenes)


def _chunks(ds: Dataset, limit: int | None, per_shard: int) -> Iterator[_Chunk]:
    """Fixed chunks of scenes per split, in order; ``limit`` caps the total number of scenes."""
    taken = 0
    for split in layout.SPLITS:
        buf: list[Scene] = []
        shard = 0
        for entry in ds.scene_entries(split):
            for scene in ds.read_scene_entry(entry):
                if limit is not None and taken >= limit:
                    break
                buf.append(scene)
                taken += 1
                if len(buf) == per_shard:
                    yield _Chunk(split, shard, buf)
                    buf, shard = [], shard + 1
        if buf:
            yield _Chunk(split, shard, buf)


def _file_ok(entry: LabelShardEntry | None, directory: Path) -> bool:
    """The manifest entry's shard file exists with the recorded size and checksum."""
    if entry is None:
        return False
    path = directory / entry.file
    return path.is_file() and path.stat().st_size == entry.bytes and sha256_of(path) == entry.sha256


def _entry_matches(
    entry: LabelShardEntry | None, chunk: _Chunk, directory: Path, ds: Dataset, robot: str, scenes_per_shard: int
) -> bool:
    """The finished shard holds this chunk's scenes: exactly them, or (a run with a larger --limit
    made it) the full shard whose first len(chunk) scenes they are. A shard is never cut down.
    DatasetError if it was made from scene shards that have changed since (stale labels)."""
    if entry is None or entry.first_scene != chunk.scenes[0].scene_id:
        return False
    if entry.n_scenes < len(chunk.scenes):
        return False
    if entry.n_scenes == len(chunk.scenes) and entry.last_scene != chunk.scenes[-1].scene_id:
        return False
    if not _file_ok(entry, directory):
        return False
    ds.check_label_sources(robot, entry, scenes_per_shard)
    return True


def _load_manifest(root: Path, expect: LabelsManifest) -> LabelsManifest | None:
    """The existing labels manifest if it was made with ``expect``'s robot, params and chunk size."""
    m = LabelsManifest.read(root, expect.robot)
    if m is None:
        return None
    for key in ("robot", "params", "scenes_per_shard"):
        if getattr(m, key) != getattr(expect, key):
            raise DatasetError(
                f"{LabelsManifest.path(root, expect.robot)}: existing labels were made with a different {key} "
                f"({getattr(m, key)!r} != {getattr(expect, key)!r}); "
                f"{outdated_labels_hint(expect.robot)}"
            )
    return m


def annotate_dataset(
    root: Path,
    robot_name: str,
    workers: int = 1,
    limit: int | None = None,
    planner: str | None = None,
    params: AnnotateParams | None = None,
    scenes_per_shard: int = DEFAULT_SCENES_PER_SHARD,
    progress: bool = True,
    fresh: bool = False,
    executor: str = "local",
    ray_address: str | None = None,
) -> dict[str, Any]:
    """Annotate the movable objects of a dataset for ``robot_name``; returns the labels manifest (as a dict).

    ``workers=0`` runs inline in this process (same code, same rows); ``executor`` local|ray picks
    the backend (:mod:`grnfactory.executor`; ``ray_address`` joins a Ray cluster). Resumable: see
    module doc. ``fresh`` first deletes ``labels/<robot>`` (labels of an older schema, other params,
    or stale).
    Raises DatasetError (no scenes, incompatible or stale existing labels) and RobotError (unknown robot).
    """
    from grnfactory.robots import robot_names

    root = Path(root)
    spec = ExecutorSpec(executor, workers, ray_address).check()
    if robot_name not in robot_names():
        from grnfactory.errors import RobotError

        raise RobotError(f"unknown robot {robot_name!r}; known: {', '.join(robot_names())}")
    ds = Dataset(root)  # the checked scene manifest; refuses stray scene files
    if not ds.scene_entries():
        raise DatasetError(f"{root}: no scene shards (run `grnfactory generate` first)")
    params = (params or default_params(robot_name)).with_planner(planner)
    directory = layout.labels_dir(root, robot_name)
    if fresh and directory.exists():
        shutil.rmtree(directory)
    base = LabelsManifest(
        robot=robot_name,
        params=params.to_dict(),
        scenes_per_shard=scenes_per_shard,
        grnfactory_version=__version__,
        dense_resolution_rad=params.dense_resolution,
        seeding="numpy Generator per object from sha256(robot|split|scene_id|object_id)",
    )
    old = _load_manifest(root, base)
    manifest = base if old is None else replace(base, shards=old.shards)
    directory.mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(directory)
    for p in directory.iterdir():
        if not layout.is_metadata_or_temporary(p.name) and layout.parse_label_shard_name(p.name) is None:
            raise DatasetError(f"{p}: not a label shard of this layout (stray or copied file): remove it")

    chunks = list(_chunks(ds, limit, scenes_per_shard))
    todo = [
        c
        for c in chunks
        if not _entry_matches(manifest.shards.get(c.key), c, directory, ds, robot_name, scenes_per_shard)
    ]
    total = sum(c.n_objects for c in chunks)
    done_objects = total - sum(c.n_objects for c in todo)

    def finish(chunk: _Chunk) -> None:
        nonlocal manifest
        rows = _rows_in_order(chunk)
        path = layout.label_shard_path(root, robot_name, chunk.split, chunk.shard)
        start = chunk.shard * scenes_per_shard
        sources = ds.scene_sources(chunk.split, start, start + len(chunk.scenes))
        written = write_label_shard(path, rows, [s.to_dict() for s in sources])
        entry = LabelShardEntry(
            file=written["file"],
            rows=written["rows"],
            sha256=written["sha256"],
            bytes=written["bytes"],
            split=chunk.split,
            shard=chunk.shard,
            n_scenes=len(chunk.scenes),
            first_scene=chunk.scenes[0].scene_id,
            last_scene=chunk.scenes[-1].scene_id,
            errors=sum(a.status is AnnotationStatus.ERROR for a in rows),
            scene_shards=sources,
        )
        manifest = manifest.with_shard(entry)
        manifest.write(root)

    from grnfactory.progress import tqdm

    bar = tqdm(
        total=total,
        initial=done_objects,
        unit="obj",
        desc=f"annotate {robot_name}",
        disable=not progress,
        dynamic_ncols=True,
        smoothing=0.1,
    )
    t0 = time.perf_counter()
    try:
        _run(todo, robot_name, params, spec, finish, bar)
    finally:
        bar.close()
    # Finished shards beyond this run's --limit are kept (never throw labels away); only entries
    # whose file is gone or damaged are dropped.
    keys = {c.key for c in chunks}
    kept: dict[str, LabelShardEntry] = {}
    for k, e in manifest.shards.items():
        if k in keys or _file_ok(e, directory):
            if k not in keys:
                ds.check_label_sources(robot_name, e, scenes_per_shard)
            kept[k] = e
        else:  # an unlisted file is never read: remove the damaged one
            (directory / e.file).unlink(missing_ok=True)
    manifest = replace(
        manifest, shards=kept, complete=True, last_run_s=round(time.perf_counter() - t0, 3), last_run_workers=workers
    )
    manifest.write(root)
    return manifest.to_dict()


def _rows_in_order(chunk: _Chunk) -> list[ObjectAnnotation]:
    return [chunk.results[i][o.id] for i, scene in enumerate(chunk.scenes) for o in scene.movable]


Task = tuple[int, int, "str | None"]  # (chunk index, scene index in chunk, only this object or None)


def _scene_unit(scene_dict: dict[str, Any], only: str | None) -> list[ObjectAnnotation]:
    """The work unit: one scene (or one object of it), C-level prints kept off this process's stdout."""
    with quiet_stdout():
        return annotate_scene_task(scene_dict, only)


def _init_inline(robot_name: str, params: AnnotateParams, faults: str) -> None:
    with quiet_stdout():
        init_worker(robot_name, params, silence=False, faults=faults)


def _run(todo: list[_Chunk], robot_name: str, params: AnnotateParams, spec: ExecutorSpec, finish, bar) -> None:
    """Annotate the chunks' scenes on the executor ``spec`` names and ``finish`` each chunk, in order.

    The executor returns a scene's rows or an error; a scene whose worker crashed (after the
    executor's retry) is split into one unit per object, and an object that still crashes a worker
    becomes an error row, as does a unit that raised outside the per-object guard.
    """
    from grnfactory.annotate.pipeline import error_annotation

    faults = os.environ.get(FAULT_ENV, "")
    init = WorkerInit(init_worker, (robot_name, params, True, faults))
    inline = WorkerInit(_init_inline, (robot_name, params, faults))

    for c in todo:
        c.results = {i: {} for i in range(len(c.scenes))}
    remaining = {ci: c.n_objects for ci, c in enumerate(todo)}
    next_to_finish = 0

    def unit(task: Task) -> Unit:
        return Unit(task, _scene_unit, (todo[task[0]].scenes[task[1]].to_dict(), task[2]))

    def flush() -> None:
        # Shards are finished in order, so the files on disk are always a prefix of the run.
        nonlocal next_to_finish
        while next_to_finish < len(todo) and remaining[next_to_finish] == 0:
            finish(todo[next_to_finish])
            todo[next_to_finish].results = {}
            next_to_finish += 1

    def deliver(task: Task, rows: list[ObjectAnnotation]) -> None:
        ci, si, _ = task
        for a in rows:
            todo[ci].results[si][a.object_id] = a
        remaining[ci] -= len(rows)
        bar.update(len(rows))
        flush()

    more: deque[Unit] = deque()
    # scene position of each chunk's first scene: the run may go at most `ahead` scenes past the
    # first scene of the oldest unfinished chunk, so a slow scene cannot make the results pile up
    starts = [0]
    for c in todo:
        starts.append(starts[-1] + len(c.scenes))
    taken = [0]

    def scenes() -> Iterator[Unit]:
        for ci, c in enumerate(todo):
            for si, s in enumerate(c.scenes):
                taken[0] = starts[ci] + si + 1
                if s.movable:
                    yield unit((ci, si, None))

    flush()
    with make_executor(spec, init, inline) as ex:
        ahead = max(len(c.scenes) for c in todo) + 2 * ex.capacity if todo else 0
        admit = lambda: taken[0] - starts[next_to_finish] < ahead
        for outcome in run_units(ex, scenes(), more, admit):
            task: Task = outcome.key  # type: ignore[assignment]
            scene = todo[task[0]].scenes[task[1]]
            if outcome.error is None:
                deliver(task, outcome.value)
            elif outcome.crashed and task[2] is None and len(scene.movable) > 1:
                # the scene crashes a worker: find the object(s) responsible, one unit each
                more.extend(unit((task[0], task[1], o.id)) for o in scene.movable)
            else:
                rows = [
                    error_annotation(scene, o.id, robot_name, params, outcome.error)
                    for o in scene.movable
                    if task[2] in (None, o.id)
                ]
                deliver(task, rows)
