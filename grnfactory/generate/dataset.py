"""``generate_dataset``: a recipe into sharded scene Parquet files plus a manifest written last.

Layout: :mod:`grnfactory.dataset.layout`. The run's specification (recipe, seed, split sizes, shard
size, grnfactory version, and hashes of the recipe and of the generation code) is written first to
``DIR/_generate.json``; a rerun with another specification is refused, so data is never overwritten and
shards made by different code are never mixed. A rerun with the same one resumes: stale temporaries are removed, every
finished shard is read back and checked (ids and recipe) and kept, the rest are generated. Workers
(spawn/forkserver) generate whole shards as Arrow tables; the parent alone writes them, atomically.
"""

from __future__ import annotations

import hashlib
import json
import sys
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from grnfactory.dataset import layout
from grnfactory.dataset.manifest import (
    MANIFEST_SCHEMA_NAME,
    MANIFEST_SCHEMA_VERSION,
    SceneManifest,
    SceneShardEntry,
    SplitInfo,
    outdated_scenes_message,
    package_versions,
    read_json_object,
)
from grnfactory.dataset.scenes_io import read_scene_shard, scenes_to_table
from grnfactory.dataset.shards import remove_stale_temporaries, sha256_of, write_atomic_json, write_shard
from grnfactory.errors import DatasetError, GrnFactoryError
from grnfactory.executor import ExecutorSpec, Outcome, Unit, WorkerInit, make_executor, run_units
from grnfactory.generate.sampler import generate_scene, scene_seed
from grnfactory.recipes import Recipe

SPEC_FILE = layout.SPEC_FILE
#: the typed scene manifest generate returns (the one class of :mod:`grnfactory.dataset.manifest`)
Manifest = SceneManifest
__all__ = ["MANIFEST_SCHEMA_NAME", "MANIFEST_SCHEMA_VERSION", "Manifest", "generate_dataset", "read_manifest"]


@dataclass(frozen=True)
class ShardTask:
    """Scenes ``start`` .. ``stop - 1`` of ``split`` into shard number ``shard``."""

    split: str
    shard: int
    start: int
    stop: int
    seed: int | None


def read_manifest(root: Path) -> SceneManifest:
    """The checked scene manifest ``DIR/_manifest.json`` (DatasetError if missing or invalid)."""
    return SceneManifest.read(Path(root))


# --- workers (module level: picklable under spawn/forkserver) -------------------------------------
_WORKER_RECIPE: Recipe | None = None


def _init_worker(recipe_dict: dict[str, Any], source: str) -> None:
    global _WORKER_RECIPE
    _WORKER_RECIPE = Recipe.from_dict(recipe_dict, source=source)


def _make_shard(recipe: Recipe, task: ShardTask):  # -> (ShardTask, pa.Table | None, n_movable, error | None)
    try:
        scenes = [generate_scene(recipe, task.split, i, task.seed) for i in range(task.start, task.stop)]
    except GrnFactoryError as exc:
        return task, None, 0, str(exc)
    return task, scenes_to_table(scenes), sum(len(s.movable) for s in scenes), None


def _work(task: ShardTask):
    assert _WORKER_RECIPE is not None
    return _make_shard(_WORKER_RECIPE, task)


def _run_tasks(
    recipe: Recipe, todo: list[ShardTask], workers: int, executor: str, ray_address: str | None
) -> Iterator[Outcome]:
    """Outcomes of the shard tasks (value: ``_make_shard``'s tuple), in completion order."""
    if executor == "local":
        # one shard: no pool to start
        workers = 0 if len(todo) <= 1 else min(workers, len(todo))
    spec = ExecutorSpec(executor, workers, ray_address)
    init = WorkerInit(_init_worker, (recipe.to_dict(), recipe.source))
    with make_executor(spec, init) as ex:
        yield from run_units(ex, deque(Unit(task, _work, (task,)) for task in todo))


# --- the driver -----------------------------------------------------------------------------------
#: the modules whose code decides what a scene shard holds (hashed into the run specification)
_CODE_MODULES = (
    "recipes.py",
    "scene.py",
    "generate/sampler.py",
    "generate/structures.py",
    "generate/boxes.py",
    "dataset/scenes_io.py",
    "dataset/shards.py",
)
_SPEC_KEYS = ("grnfactory_version", "code_sha256", "recipe_sha256", "recipe", "seed", "shard_size", "splits")


def recipe_sha256(recipe: Recipe) -> str:
    """SHA-256 of the recipe's canonical JSON (sorted keys): equal iff the parameters are equal."""
    return hashlib.sha256(json.dumps(recipe.to_dict(), sort_keys=True).encode()).hexdigest()


def code_sha256() -> str:
    """SHA-256 over the source of the modules that decide the shards' contents (``_CODE_MODULES``)."""
    pkg = Path(__file__).resolve().parent.parent
    h = hashlib.sha256()
    for rel in _CODE_MODULES:
        h.update(rel.encode() + b"\0" + (pkg / rel).read_bytes() + b"\0")
    return h.hexdigest()


def run_spec(
    recipe: Recipe, splits: Iterable[str], n_scenes: int | None, seed: int | None, shard_size: int
) -> dict[str, Any]:
    """What a run produces; two runs with equal specs produce identical shards."""
    from grnfactory import __version__

    out: dict[str, Any] = {
        "grnfactory_version": __version__,
        "code_sha256": code_sha256(),
        "recipe_sha256": recipe_sha256(recipe),
        "recipe": recipe.to_dict(),
        "seed": seed,
        "shard_size": shard_size,
        "splits": {},
    }
    for s in splits:
        if s not in recipe.splits:
            raise DatasetError(f"recipe {recipe.name!r} has no split {s!r} (it has {', '.join(recipe.splits)})")
        n = recipe.splits[s].scenes if n_scenes is None else n_scenes
        out["splits"][s] = {"scenes": int(n), "seed": int(recipe.splits[s].seed if seed is None else seed)}
    return out


def _check_spec(root: Path, spec: dict[str, Any]) -> None:
    path = root / SPEC_FILE
    if path.exists():
        try:
            old = read_json_object(path, "run specification")
        except DatasetError as exc:
            raise DatasetError(f"{exc}; refusing to resume: use another --out directory") from None
        if old != spec:
            diff = [k for k in _SPEC_KEYS if old.get(k) != spec.get(k)]
            what = ", ".join(diff) or "specification"
            if "grnfactory_version" in diff or "code_sha256" in diff:
                what += f" (written by grnfactory {old.get('grnfactory_version', '?')}, this is {spec['grnfactory_version']})"
            raise DatasetError(
                f"{root}: already holds a dataset generated with a different {what} "
                f"(see {SPEC_FILE}); refusing to mix or overwrite it: use another --out directory"
            )
        return
    if root.exists() and not root.is_dir():
        raise DatasetError(f"{root}: exists and is not a directory")
    if root.exists() and (root / layout.LEGACY_MANIFEST).is_file():
        raise DatasetError(outdated_scenes_message(str(root), 1))
    if root.exists() and any(p.name != SPEC_FILE for p in root.iterdir()):
        raise DatasetError(f"{root}: directory is not empty and holds no {SPEC_FILE}; refusing to write into it")
    write_atomic_json(path, spec)


def _remove_own_temporaries(root: Path) -> list[Path]:
    """Leftovers of this command's interrupted writes only: under ``scenes/`` and the two JSON files it
    writes at the top (never ``labels/`` or anything else another command owns)."""
    removed = remove_stale_temporaries(root / layout.SCENES_DIR)
    for name in (SPEC_FILE, layout.MANIFEST):
        for p in root.glob(f".{name}.tmp-*"):
            p.unlink(missing_ok=True)
            removed.append(p)
    return removed


def _finished_entry(path: Path, recipe: Recipe, task: ShardTask) -> SceneShardEntry | None:
    """The manifest row of an existing shard if it is complete and is exactly ``task``, else None."""
    try:
        scenes = read_scene_shard(path)
    except DatasetError:
        return None
    ids = [s.scene_id for s in scenes]
    if ids != [f"scene_{i}" for i in range(task.start, task.stop)] or any(
        s.recipe != recipe.name or s.split != task.split for s in scenes
    ):
        return None
    return _entry(path, task, len(scenes), sum(len(s.movable) for s in scenes))


def _entry(path: Path, task: ShardTask, rows: int, movable: int) -> SceneShardEntry:
    return SceneShardEntry(
        file=layout.scene_shard_relpath(task.split, task.shard),
        rows=rows,
        first_index=task.start,
        last_index=task.stop - 1,
        movable_objects=movable,
        sha256=sha256_of(path),
        bytes=path.stat().st_size,
    )


def generate_dataset(
    recipe: Recipe,
    out: Path,
    splits: Iterable[str] | None = None,
    n_scenes: int | None = None,
    workers: int = 1,
    seed: int | None = None,
    shard_size: int | None = None,
    progress: bool = True,
    log: Callable[[str], None] | None = None,
    executor: str = "local",
    ray_address: str | None = None,
) -> Manifest:
    """Generate (or resume) a dataset into ``out``; returns the manifest written last.

    ``splits`` defaults to all of the recipe's; ``n_scenes`` overrides each split's size; ``seed``
    overrides the splits' seeds; ``workers=0`` runs inline. ``executor`` local|ray picks the backend
    (:mod:`grnfactory.executor`; ``ray_address`` joins a Ray cluster). Output does not depend on either.
    """
    from grnfactory.progress import tqdm

    root = Path(out)
    ExecutorSpec(executor, workers, ray_address).check()
    splits = list(recipe.splits) if splits is None else list(splits)
    k = recipe.shard_size if shard_size is None else int(shard_size)
    if k < 1:
        raise DatasetError(f"shard size must be >= 1, got {k}")
    spec = run_spec(recipe, splits, n_scenes, seed, k)
    try:
        _check_spec(root, spec)
        stale = _remove_own_temporaries(root)
    except OSError as exc:
        raise DatasetError(f"{root}: cannot write ({exc.strerror or exc})") from None
    for p in stale:
        if log:
            log(f"removed stale temporary {p}")

    entries: dict[tuple[str, int], SceneShardEntry] = {}
    todo: list[ShardTask] = []
    for s in splits:
        n = spec["splits"][s]["scenes"]
        for j, start in enumerate(range(0, n, k)):
            task = ShardTask(s, j, start, min(n, start + k), seed)
            path = layout.scene_shard_path(root, s, j)
            entry = _finished_entry(path, recipe, task) if path.exists() else None
            if entry is not None:
                entries[(s, j)] = entry
            else:
                if path.exists() and log:
                    log(f"regenerating incomplete shard {path}")
                todo.append(task)

    done = sum(e.rows for e in entries.values())
    total = sum(spec["splits"][s]["scenes"] for s in splits)
    bar = tqdm(
        total=total, initial=done, unit="scene", desc=f"generate {recipe.name}", disable=not progress, file=sys.stderr
    )

    def write(result) -> None:  # noqa: ANN001 - (ShardTask, Table | None, int, str | None)
        task, table, movable, error = result
        if error is not None:
            raise DatasetError(error)
        path = layout.scene_shard_path(root, task.split, task.shard)
        try:
            write_shard(path, table)
        except OSError as exc:
            raise DatasetError(f"{path}: cannot write ({exc.strerror or exc})") from None
        entries[(task.split, task.shard)] = _entry(path, task, table.num_rows, movable)
        bar.update(table.num_rows)

    try:
        for outcome in _run_tasks(recipe, todo, workers, executor, ray_address):
            if outcome.error is not None:
                failed: ShardTask = outcome.key  # type: ignore[assignment]
                raise DatasetError(f"generating {failed.split} shard {failed.shard}: {outcome.error}")
            write(outcome.value)
    finally:
        bar.close()

    manifest = SceneManifest(
        recipe_name=recipe.name,
        robot=recipe.robot,
        recipe=recipe.to_dict(),
        seed=seed,
        shard_size=k,
        splits={
            s: SplitInfo(
                spec["splits"][s]["scenes"],
                spec["splits"][s]["seed"],
                scene_seed(recipe, s, 0, seed),
                tuple(entries[key] for key in sorted(entries) if key[0] == s),
            )
            for s in splits
        },
        package_versions=package_versions(),
    )
    try:
        manifest.write(root)
    except OSError as exc:
        raise DatasetError(f"{layout.manifest_path(root)}: cannot write ({exc.strerror or exc})") from None
    return manifest
