"""Merge compatible datasets, and re-split one dataset into train/val/test.

Both renumber scenes per split (``scene_<i>``, ``index = i``), because scene ids are only unique
within one dataset and split, and rewrite the labels' ``scene_id`` and ``split`` to follow. A scene
keeps its ``seed``, so ``generate_scene(recipe, split, index, seed=scene.seed)`` still rebuilds it.
Label shards are re-chunked the way ``annotate`` lays them out (shard k of a split = scenes
[k*C, (k+1)*C), C taken from the input's labels manifest), so ``annotate`` can resume on the result.

- merge: inputs must have equal signatures (:func:`~grnfactory.toolkit.manifest.incompatibility`).
  Scene shards are streamed, one output shard per input shard. The same generated scene twice
  (equal recipe and seed >= 0) is refused: it would silently weight the set.
- split: every scene of every split is pooled in input order; a permutation drawn from ``seed``
  assigns the first round(f_train·n) to train, the next round(f_val·n) to val, the rest to test;
  inside a new split scenes keep their input order. Scenes are streamed.

Memory: scenes are streamed; the label rows of one robot (of one split for merge, of the whole set
for split; trajectories included) are held until written.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from grnfactory.dataset import layout
from grnfactory.dataset.labels_io import write_label_shard
from grnfactory.dataset.manifest import LabelsManifest
from grnfactory.dataset.reader import Dataset
from grnfactory.dataset.scenes_io import write_scene_shard
from grnfactory.errors import DatasetError
from grnfactory.labels import ObjectAnnotation
from grnfactory.scene import Scene
from grnfactory.toolkit.io import progress, staged_output
from grnfactory.toolkit.manifest import (
    generate_manifest,
    incompatibility,
    labels_manifest,
    scenes_per_label_shard,
    signature,
    write_dataset_manifests,
)

#: (new scene index, input order, record) — sorted before writing, so rows are in scene order
_Row = tuple[int, int, ObjectAnnotation]


def _renamed(scene: Scene, split: str, index: int) -> Scene:
    return replace(scene, scene_id=f"scene_{index}", split=split, index=index)


def _check_out(out: Path, inputs: list[Path]) -> None:
    for d in inputs:
        if out.resolve() == d.resolve():
            raise DatasetError(f"{out}: output is one of the inputs")


def _write_label_chunks(out: Path, robot: str, split: str, chunks: dict[int, list[_Row]]) -> None:
    for k, items in sorted(chunks.items()):
        items.sort(key=lambda t: (t[0], t[1]))
        write_label_shard(layout.label_shard_path(out, robot, split, k), [a for _, _, a in items])


def _templates(root: Path, robots: tuple[str, ...]) -> dict[str, tuple[int, LabelsManifest | None]]:
    return {r: (scenes_per_label_shard(root, r), labels_manifest(root, r)) for r in robots}


def merge_datasets(inputs: list[Path], out: Path, show_progress: bool = False) -> dict[str, int]:
    """Merge ``inputs`` (in order) into ``out``; returns scenes per split."""
    inputs = [Path(d) for d in inputs]
    out = Path(out)
    if len(inputs) < 2:
        raise DatasetError("merge needs at least two datasets")
    _check_out(out, inputs)
    sigs = [signature(d) for d in inputs]
    for s in sigs[1:]:
        why = incompatibility(sigs[0], s)
        if why:
            raise DatasetError(f"incompatible datasets: {why}")
    with staged_output(out) as tmp:
        counts, offsets = _merge_into(inputs, tmp, sigs[0].label_robots, show_progress)
        write_dataset_manifests(
            tmp,
            "grnfactory merge",
            generate_manifest(inputs[0]),
            _templates(inputs[0], sigs[0].label_robots),
            {"inputs": [{"source": str(d), "scene_offsets": o} for d, o in zip(inputs, offsets)]},
        )
    return counts


def _merge_into(
    inputs: list[Path], out: Path, label_robots: tuple[str, ...], show_progress: bool
) -> tuple[dict[str, int], list[dict]]:
    seen: dict[tuple[str, int], str] = {}
    n_out = {s: 0 for s in layout.SPLITS}
    offsets: list[dict[str, int]] = [{} for _ in inputs]
    chunk = {r: scenes_per_label_shard(inputs[0], r) for r in label_robots}
    for split in layout.SPLITS:
        shard_out = 0
        labels: dict[str, dict[int, list[_Row]]] = {r: {} for r in label_robots}
        for j, d in enumerate(inputs):
            offsets[j][split] = n_out[split]
            rename: dict[str, int] = {}
            ds = Dataset(d)
            for e in progress(ds.scene_entries(split), f"merge {d.name}/{split}", "shard", show_progress):
                scenes = []
                for sc in ds.read_scene_entry(e):
                    if sc.seed >= 0:
                        key = (sc.recipe, sc.seed)
                        if key in seen:
                            raise DatasetError(
                                f"incompatible datasets: {d}/{split}/{sc.scene_id} repeats "
                                f"{seen[key]} (recipe {sc.recipe!r}, seed {sc.seed})"
                            )
                        seen[key] = f"{d}/{split}/{sc.scene_id}"
                    rename[sc.scene_id] = n_out[split]
                    scenes.append(_renamed(sc, split, n_out[split]))
                    n_out[split] += 1
                write_scene_shard(layout.scene_shard_path(out, split, shard_out), scenes)
                shard_out += 1
            for robot in label_robots:
                order = sum(len(v) for v in labels[robot].values())
                for p, anns in ds.iter_label_shards(robot, split):
                    for a in anns:
                        if a.scene_id not in rename:
                            raise DatasetError(f"{p}: label row for {a.scene_id}/{a.object_id} has no scene in {d}")
                        ni = rename[a.scene_id]
                        labels[robot].setdefault(ni // chunk[robot], []).append(
                            (ni, order, replace(a, scene_id=f"scene_{ni}"))
                        )
                        order += 1
        for robot in label_robots:
            _write_label_chunks(out, robot, split, labels[robot])
    return {s: n for s, n in n_out.items() if n}, offsets


def parse_fractions(text: str) -> tuple[float, float, float]:
    """'0.7,0.1,0.2' -> (0.7, 0.1, 0.2); three non-negative numbers summing to 1."""
    try:
        vals = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise DatasetError(f"--fractions {text!r}: expected three numbers like 0.7,0.1,0.2") from None
    if len(vals) != 3 or not all(math.isfinite(v) and v >= 0 for v in vals) or abs(sum(vals) - 1.0) > 1e-9:
        raise DatasetError(f"--fractions {text!r}: need three non-negative fractions summing to 1")
    return vals


def split_assignment(n: int, fractions: tuple[float, float, float], seed: int) -> list[str]:
    """The new split of each of ``n`` pooled scenes (input order), deterministic in ``seed``."""
    n_train = int(round(fractions[0] * n))
    n_val = min(n - n_train, int(round(fractions[1] * n)))
    order = np.random.default_rng(seed).permutation(n)
    out = [""] * n
    for rank, i in enumerate(order):
        out[int(i)] = "train" if rank < n_train else "val" if rank < n_train + n_val else "test"
    return out


def split_dataset(
    root: Path,
    out: Path,
    fractions: tuple[float, float, float],
    seed: int,
    shard_size: int = 1000,
    show_progress: bool = False,
) -> dict[str, int]:
    """Re-split ``root`` into ``out`` (``shard_size`` scenes per scene shard); returns scenes per split."""
    root, out = Path(root), Path(out)
    _check_out(out, [root])
    if shard_size < 1:
        raise DatasetError("shard size must be >= 1")
    sig = signature(root)
    with staged_output(out) as tmp:
        counts = _split_into(root, tmp, fractions, seed, shard_size, sig.label_robots, show_progress)
        write_dataset_manifests(
            tmp,
            "grnfactory split",
            generate_manifest(root),
            _templates(root, sig.label_robots),
            {"source": str(root), "fractions": list(fractions), "seed": seed},
            shard_size=shard_size,
        )
    return counts


def _split_into(
    root: Path,
    out: Path,
    fractions: tuple[float, float, float],
    seed: int,
    shard_size: int,
    label_robots: tuple[str, ...],
    show_progress: bool,
) -> dict[str, int]:
    ds = Dataset(root)
    entries = ds.scene_entries()
    n = sum(e.rows for e in entries)
    assign = split_assignment(n, fractions, seed)
    mapping: dict[tuple[str, str], tuple[str, int]] = {}
    buf: dict[str, list[Scene]] = {s: [] for s in layout.SPLITS}
    count = {s: 0 for s in layout.SPLITS}
    shard = {s: 0 for s in layout.SPLITS}
    i = 0
    for e in progress(entries, "split scenes", "shard", show_progress):
        p = root / e.file
        for sc in ds.read_scene_entry(e):
            new_split = assign[i]
            i += 1
            if (sc.split, sc.scene_id) in mapping:
                raise DatasetError(f"{p}: scene id {sc.scene_id} appears twice in split {sc.split!r}")
            mapping[(sc.split, sc.scene_id)] = (new_split, count[new_split])
            buf[new_split].append(_renamed(sc, new_split, count[new_split]))
            count[new_split] += 1
            if len(buf[new_split]) == shard_size:
                write_scene_shard(layout.scene_shard_path(out, new_split, shard[new_split]), buf[new_split])
                shard[new_split] += 1
                buf[new_split] = []
    for s in layout.SPLITS:
        if buf[s]:
            write_scene_shard(layout.scene_shard_path(out, s, shard[s]), buf[s])
    for robot in label_robots:
        c = scenes_per_label_shard(root, robot)
        rows: dict[str, dict[int, list[_Row]]] = {s: {} for s in layout.SPLITS}
        order = 0
        for p, anns in progress(ds.iter_label_shards(robot), f"split labels {robot}", "shard", show_progress):
            for a in anns:
                key = (a.split, a.scene_id)
                if key not in mapping:
                    raise DatasetError(f"{p}: label row for {a.split}/{a.scene_id}/{a.object_id} has no scene")
                ns, ni = mapping[key]
                rows[ns].setdefault(ni // c, []).append((ni, order, replace(a, scene_id=f"scene_{ni}", split=ns)))
                order += 1
        for s in layout.SPLITS:
            _write_label_chunks(out, robot, s, rows[s])
    return {s: c for s, c in count.items() if c}
