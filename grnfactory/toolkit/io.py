"""Toolkit helpers over the checked dataset reader (:mod:`grnfactory.dataset.reader`): robot
resolution, shard iteration, staged output directories and progress bars."""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TypeVar

from grnfactory.dataset.reader import Dataset, check_table
from grnfactory.errors import DatasetError
from grnfactory.labels import ObjectAnnotation
from grnfactory.scene import Scene

T = TypeVar("T")
__all__ = ["check_table", "iter_label_shards", "iter_scene_shards", "label_robots", "resolve_robot", "staged_output"]


def label_robots(root: Path) -> list[str]:
    """Robots that have a non-empty label directory, sorted."""
    return Dataset(root).label_robots()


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
    """(path, scenes) per listed scene shard, in split then shard order; DatasetError if there are none."""
    return Dataset(root).iter_scene_shards(split)


def iter_label_shards(
    root: Path, robot: str, split: str | None = None
) -> Iterator[tuple[Path, list[ObjectAnnotation]]]:
    """(path, annotations) per listed label shard of ``robot``, in split then shard order."""
    return Dataset(root).iter_label_shards(robot, split)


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
