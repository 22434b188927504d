"""Label statistics as an exactly mergeable accumulator (paper Figs. 5-6 and more).

One :class:`LabelStats` is filled per label shard; accumulators merge by adding integer counts,
fixed-bin histograms and exact rational sums, so ``stats(a ∪ b) == merge(stats(a), stats(b))``
bit for bit whatever the shard boundaries. Quantiles come from the fixed-bin histograms (the upper
edge of the bin holding the quantile), never from sorted raw values, so nothing grows with the set.

What is counted (``ok`` rows only unless said):
- ``rows`` / ``ok`` / ``error``: annotation rows by status.
- ``action``: feasible / infeasible / undecided (labels.md: only planner timeouts -> undecided).
- ``failing_stage``: the stage of each infeasible action.
- ``types[G]``: feasible / infeasible / undecided, ik_feasible / ik_infeasible, candidates tried.
- ``causes[G]``: for each *decided infeasible* type, the cause given by the published derivation
  (formats.md §2.1) of its exported row; so ``"None"`` counts F = 0 types with no recorded cause
  (all candidates failed approach, planning or lift), exactly as the published code counts them.
- ``stage_causes[G]``: the same types by grnfactory's own outcomes: ``IK`` if no candidate has an
  IK solution, else the furthest stage any candidate reached: ``Motion Planning`` (approach,
  planning or lift), ``Collision`` (gripper or arm collision), ``Unknown`` (imported records).
- ``outcomes[G]``: candidate outcome counts.
- ``go_hist[G]``: grasp-obstruction ratios of the derived obstructors, 20 bins (b/20, (b+1)/20].
- ``by_placement`` / ``by_support``: action feasible / infeasible / undecided per placement mode
  and per support kind (ground, rack, bar, basket, counter, …, from the scene objects).
- ``maps``: x-y histograms of pick positions (robot base frame, :data:`MAP_RANGE` m, bins of
  :data:`MAP_BIN` m) for feasible and infeasible actions, on the ground and on other supports.
- ``time``: planning time per object, log-spaced bins (:data:`TIME_EDGES`), split by action verdict,
  with exact count, sum (a Fraction), min and max.
"""

from __future__ import annotations

import math
import re
from collections import Counter
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from grnfactory.labels import GRASP_TYPES, AnnotationStatus, GraspTypeLabels, ObjectAnnotation
from grnfactory.scene import ObjectKind, Scene
from grnfactory.toolkit.grn_format import derive_type, export_failing_stage, type_ic

GO_BINS = 20
MAP_RANGE = 1.6  # m: maps cover [-MAP_RANGE, MAP_RANGE]^2 around the robot base
MAP_BIN = 0.04  # m
MAP_N = int(round(2 * MAP_RANGE / MAP_BIN))
#: Planning-time bin edges (s): 10 log bins per decade from 1 ms to 10^4 s; plus under/overflow bins.
TIME_EDGES: np.ndarray = 10.0 ** (np.arange(-30, 41) / 10.0)
VERDICTS: tuple[str, ...] = ("feasible", "infeasible", "undecided")
MAP_GROUPS: tuple[str, ...] = ("ground", "elevated")


@dataclass(frozen=True)
class ObjectInfo:
    """What statistics need from the scene about one movable object."""

    placement: str
    support_kind: str
    x: float
    y: float
    z: float


def support_kind(scene: Scene, object_id: str) -> str:
    """The kind of the object's support: ``ground`` (base), a structure family (``rack`` from
    ``rack0``), ``obstacle``, or ``object`` (stacked on a movable box)."""
    obj = scene.get(object_id)
    sup = scene.get(obj.frame_id)
    if sup.kind is ObjectKind.BASE:
        return "ground"
    if sup.kind is ObjectKind.STRUCTURE:
        name = sup.structure or sup.id.split("_")[0]
        return re.sub(r"\d+$", "", name) or name
    if sup.kind is ObjectKind.OBSTACLE:
        return "obstacle"
    return "object"


def object_infos(scenes: Iterable[Scene]) -> dict[tuple[str, str, str], ObjectInfo]:
    """(split, scene_id, object_id) -> ObjectInfo for every movable object."""
    out: dict[tuple[str, str, str], ObjectInfo] = {}
    for s in scenes:
        for o in s.movable:
            p = o.abs_pose
            out[(s.split, s.scene_id, o.id)] = ObjectInfo(
                o.placement.value if o.placement is not None else "unknown", support_kind(s, o.id), p.x, p.y, p.z
            )
    return out


def _counter_dict(c: Counter) -> dict[str, int]:
    return {k: int(v) for k, v in sorted(c.items()) if v}


@dataclass
class LabelStats:
    """Mergeable label statistics (see the module docstring for every field)."""

    rows: int = 0
    ok: int = 0
    error: int = 0
    missing_scene: int = 0  # label rows whose object is not in the scene shards
    action: Counter = field(default_factory=Counter)
    failing_stage: Counter = field(default_factory=Counter)
    types: dict[str, Counter] = field(default_factory=lambda: {g: Counter() for g in GRASP_TYPES})
    causes: dict[str, Counter] = field(default_factory=lambda: {g: Counter() for g in GRASP_TYPES})
    stage_causes: dict[str, Counter] = field(default_factory=lambda: {g: Counter() for g in GRASP_TYPES})
    outcomes: dict[str, Counter] = field(default_factory=lambda: {g: Counter() for g in GRASP_TYPES})
    go_hist: dict[str, np.ndarray] = field(
        default_factory=lambda: {g: np.zeros(GO_BINS, dtype=np.int64) for g in GRASP_TYPES}
    )
    by_placement: dict[str, Counter] = field(default_factory=dict)
    by_support: dict[str, Counter] = field(default_factory=dict)
    maps: dict[str, np.ndarray] = field(
        default_factory=lambda: {
            f"{grp}/{v}": np.zeros((MAP_N, MAP_N), dtype=np.int64) for grp in MAP_GROUPS for v in VERDICTS
        }
    )
    map_outside: int = 0
    time_hist: dict[str, np.ndarray] = field(
        default_factory=lambda: {v: np.zeros(len(TIME_EDGES) + 1, dtype=np.int64) for v in VERDICTS}
    )
    time_sum: dict[str, Fraction] = field(default_factory=lambda: {v: Fraction(0) for v in VERDICTS})
    time_min: dict[str, float] = field(default_factory=lambda: {v: math.inf for v in VERDICTS})
    time_max: dict[str, float] = field(default_factory=lambda: {v: -math.inf for v in VERDICTS})

    # --- filling ------------------------------------------------------------------------------
    def add(self, a: ObjectAnnotation, info: ObjectInfo | None) -> None:
        """Count one annotation row; ``info`` is its scene-side data (None if the scene is absent)."""
        self.rows += 1
        if a.status is AnnotationStatus.ERROR:
            self.error += 1
            return
        self.ok += 1
        verdict = "feasible" if a.action_feasible else "undecided" if a.action_undecided else "infeasible"
        self.action[verdict] += 1
        if verdict == "infeasible":
            self.failing_stage[a.failing_stage] += 1
        stage = export_failing_stage(a)
        for t in a.types:
            g = t.grasp_type
            tc = self.types[g]
            tverdict = "feasible" if t.feasible else "undecided" if t.undecided else "infeasible"
            tc[tverdict] += 1
            tc["ik_feasible" if t.ik_feasible else "ik_infeasible"] += 1
            tc["grasps_tried"] += t.grasps_tried
            for name, n in t.outcomes.items():
                if n:
                    self.outcomes[g][name] += n
            ic = type_ic(t)
            if tverdict == "infeasible":
                self.causes[g][derive_type(ic, t.grasps_tried, int(t.feasible), stage)[3]] += 1
                self.stage_causes[g][stage_cause(t)] += 1
            # ratio = count/grasps_tried; its bin (b/20, (b+1)/20] from the integers, so no rounding
            for _, n in _derived_pairs(ic, t.grasps_tried):
                self.go_hist[g][(n * GO_BINS - 1) // t.grasps_tried] += 1
        sec = float(a.planning_time_s)
        self.time_hist[verdict][int(np.searchsorted(TIME_EDGES, sec, side="right"))] += 1
        self.time_sum[verdict] += Fraction(sec)
        self.time_min[verdict] = min(self.time_min[verdict], sec)
        self.time_max[verdict] = max(self.time_max[verdict], sec)
        if info is None:
            self.missing_scene += 1
            return
        self.by_placement.setdefault(info.placement, Counter())[verdict] += 1
        self.by_support.setdefault(info.support_kind, Counter())[verdict] += 1
        ix = math.floor((info.x + MAP_RANGE) / MAP_BIN)
        iy = math.floor((info.y + MAP_RANGE) / MAP_BIN)
        if 0 <= ix < MAP_N and 0 <= iy < MAP_N:
            grp = "ground" if info.support_kind == "ground" else "elevated"
            self.maps[f"{grp}/{verdict}"][ix, iy] += 1
        else:
            self.map_outside += 1

    # --- merging ------------------------------------------------------------------------------
    def merge(self, other: LabelStats) -> LabelStats:
        """A new accumulator holding both (exact: integer and rational additions, min/max)."""
        out = LabelStats()
        out.rows, out.ok, out.error = self.rows + other.rows, self.ok + other.ok, self.error + other.error
        out.missing_scene = self.missing_scene + other.missing_scene
        out.map_outside = self.map_outside + other.map_outside
        out.action = self.action + other.action
        out.failing_stage = self.failing_stage + other.failing_stage
        for name in ("types", "causes", "stage_causes", "outcomes"):
            a, b = getattr(self, name), getattr(other, name)
            setattr(out, name, {g: a[g] + b[g] for g in GRASP_TYPES})
        out.go_hist = {g: self.go_hist[g] + other.go_hist[g] for g in GRASP_TYPES}
        for name in ("by_placement", "by_support"):
            a, b = getattr(self, name), getattr(other, name)
            setattr(out, name, {k: a.get(k, Counter()) + b.get(k, Counter()) for k in sorted(set(a) | set(b))})
        out.maps = {k: self.maps[k] + other.maps[k] for k in self.maps}
        out.time_hist = {v: self.time_hist[v] + other.time_hist[v] for v in VERDICTS}
        out.time_sum = {v: self.time_sum[v] + other.time_sum[v] for v in VERDICTS}
        out.time_min = {v: min(self.time_min[v], other.time_min[v]) for v in VERDICTS}
        out.time_max = {v: max(self.time_max[v], other.time_max[v]) for v in VERDICTS}
        return out

    def __eq__(self, other: object) -> bool:
        return isinstance(other, LabelStats) and self.to_dict() == other.to_dict()

    # --- summaries ----------------------------------------------------------------------------
    def time_count(self, verdict: str) -> int:
        return int(self.time_hist[verdict].sum())

    def time_quantile(self, q: float, verdicts: Iterable[str] = VERDICTS) -> float | None:
        """Upper edge (s) of the fixed bin holding quantile ``q`` of planning time (None if empty);
        clamped to the exact maximum, so the overflow bin reports the true max."""
        vs = list(verdicts)
        hist = sum((self.time_hist[v] for v in vs), np.zeros(len(TIME_EDGES) + 1, dtype=np.int64))
        n = int(hist.sum())
        if n == 0:
            return None
        k = int(np.searchsorted(np.cumsum(hist), max(1, math.ceil(q * n)), side="left"))
        top = max(self.time_max[v] for v in vs)
        return float(min(TIME_EDGES[k], top)) if k < len(TIME_EDGES) else float(top)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able form. Maps are sparse ``[ix, iy, count]`` lists; sums are exact strings."""

        def times(v: str) -> dict[str, Any]:
            n = self.time_count(v)
            return {
                "count": n,
                "sum_s": float(self.time_sum[v]),
                "sum_exact": str(self.time_sum[v]),
                "mean_s": float(self.time_sum[v] / n) if n else None,
                "min_s": self.time_min[v] if n else None,
                "max_s": self.time_max[v] if n else None,
                "median_s": self.time_quantile(0.5, [v]),
                "p90_s": self.time_quantile(0.9, [v]),
                "hist": self.time_hist[v].tolist(),
            }

        return {
            "rows": self.rows,
            "ok": self.ok,
            "error": self.error,
            "missing_scene": self.missing_scene,
            "action": {v: int(self.action[v]) for v in VERDICTS},
            "failing_stage": _counter_dict(self.failing_stage),
            "types": {
                g: {k: int(self.types[g][k]) for k in VERDICTS + ("ik_feasible", "ik_infeasible", "grasps_tried")}
                for g in GRASP_TYPES
            },
            "causes": {g: _counter_dict(self.causes[g]) for g in GRASP_TYPES},
            "stage_causes": {g: _counter_dict(self.stage_causes[g]) for g in GRASP_TYPES},
            "outcomes": {g: _counter_dict(self.outcomes[g]) for g in GRASP_TYPES},
            "go_ratio_hist": {"bins": GO_BINS, **{g: self.go_hist[g].tolist() for g in GRASP_TYPES}},
            "by_placement": {k: {v: int(c[v]) for v in VERDICTS} for k, c in sorted(self.by_placement.items())},
            "by_support": {k: {v: int(c[v]) for v in VERDICTS} for k, c in sorted(self.by_support.items())},
            "maps": {
                "range_m": MAP_RANGE,
                "bin_m": MAP_BIN,
                "outside": self.map_outside,
                **{k: [[int(i), int(j), int(m[i, j])] for i, j in zip(*np.nonzero(m))] for k, m in self.maps.items()},
            },
            "planning_time": {"edges_s": TIME_EDGES.tolist(), **{v: times(v) for v in VERDICTS}},
        }


_MP_OUTCOMES = frozenset({"approach", "motion_planning", "lift"})
_COLLISION_OUTCOMES = frozenset({"eef_obstructed", "arm_collision", "self_collision"})


def stage_cause(t: GraspTypeLabels) -> str:
    """Cause of an infeasible type from its candidate outcomes (see ``stage_causes``)."""
    if not t.ik_feasible:
        return "IK"
    seen = {k for k, n in t.outcomes.items() if n}
    if seen & _MP_OUTCOMES:
        return "Motion Planning"
    if seen & _COLLISION_OUTCOMES:
        return "Collision"
    return "Unknown"


def stats_from_dict(d: dict[str, Any]) -> LabelStats:
    """Inverse of :meth:`LabelStats.to_dict` (e.g. to merge ``stats --json`` outputs of several sets).

    Raises DatasetError if the bins differ from this grnfactory's (then the histograms do not add).
    """
    from grnfactory.errors import DatasetError

    try:
        if (
            d["go_ratio_hist"]["bins"] != GO_BINS
            or d["maps"]["range_m"] != MAP_RANGE
            or d["maps"]["bin_m"] != MAP_BIN
            or d["planning_time"]["edges_s"] != TIME_EDGES.tolist()
        ):
            raise DatasetError("statistics were binned differently; they cannot be merged exactly")
        st = LabelStats(
            rows=int(d["rows"]), ok=int(d["ok"]), error=int(d["error"]), missing_scene=int(d["missing_scene"])
        )
        st.action = Counter(d["action"])
        st.failing_stage = Counter(d["failing_stage"])
        for g in GRASP_TYPES:
            st.types[g] = Counter(d["types"][g])
            st.causes[g] = Counter(d["causes"][g])
            st.stage_causes[g] = Counter(d["stage_causes"][g])
            st.outcomes[g] = Counter(d["outcomes"][g])
            st.go_hist[g] = np.array(d["go_ratio_hist"][g], dtype=np.int64)
        st.by_placement = {k: Counter(v) for k, v in d["by_placement"].items()}
        st.by_support = {k: Counter(v) for k, v in d["by_support"].items()}
        st.map_outside = int(d["maps"]["outside"])
        for k in st.maps:
            for i, j, n in d["maps"][k]:
                st.maps[k][i, j] = n
        for v in VERDICTS:
            t = d["planning_time"][v]
            st.time_hist[v] = np.array(t["hist"], dtype=np.int64)
            st.time_sum[v] = Fraction(t["sum_exact"])
            st.time_min[v] = math.inf if t["min_s"] is None else float(t["min_s"])
            st.time_max[v] = -math.inf if t["max_s"] is None else float(t["max_s"])
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise DatasetError(f"not a grnfactory stats JSON ({type(exc).__name__}: {exc})") from None
    return st


def _derived_pairs(ic: list[list[Any]], n_grasps: int) -> list[tuple[str, int]]:
    """The (obstructor, count) pairs the published derivation keeps (stops at an all-no_ik entry)."""
    out = []
    for name, count in ic:
        if name == "no_ik":
            if count == n_grasps:
                break
            continue
        if name == "robot" or "link" in name:
            continue
        out.append((name, int(count)))
    return out


def stats_of(annotations: Iterable[ObjectAnnotation], infos: dict[tuple[str, str, str], ObjectInfo]) -> LabelStats:
    """One accumulator over ``annotations`` (typically one shard)."""
    st = LabelStats()
    for a in annotations:
        st.add(a, infos.get((a.split, a.scene_id, a.object_id)))
    return st


def _shard_infos(task: tuple[Path, str]) -> dict[tuple[str, str, str], ObjectInfo]:
    """Worker: the ObjectInfo index of one listed scene shard (checked read)."""
    from grnfactory.dataset.reader import Dataset

    root, file = task
    ds = Dataset(root)
    entry = next(e for e in ds.scene_entries() if e.file == file)
    return object_infos(ds.read_scene_entry(entry))


def _shard_stats(task: tuple[Path, str, str, dict[tuple[str, str, str], ObjectInfo]]) -> LabelStats:
    """Worker: the accumulator of one listed label shard (checked read), given the infos of its objects."""
    from grnfactory.dataset.reader import Dataset

    root, robot, key, infos = task
    ds = Dataset(root)
    return stats_of(ds.read_label_entry(robot, ds.labels_manifest(robot).shards[key]), infos)


def _label_keys(ds, robot: str, entry) -> list[tuple[str, str, str]]:  # noqa: ANN001 - Dataset, LabelShardEntry
    """(split, scene_id, object_id) of the movable objects of a label shard's chunk of scenes."""
    c = ds.labels_manifest(robot).scenes_per_shard
    rows = ds.chunk_index(entry.split, entry.shard * c, entry.shard * c + entry.n_scenes)
    return [(entry.split, sid, oid) for sid, movable in rows for oid in movable]


def dataset_stats(
    root: Path,
    robot: str | None = None,
    split: str | None = None,
    show_progress: bool = False,
    workers: int = 1,
    executor: str = "local",
    ray_address: str | None = None,
) -> tuple[str, LabelStats]:
    """(robot, statistics) of a dataset directory, streamed one shard at a time.

    Scenes are read first into the small per-object :class:`ObjectInfo` index, then each label shard
    gives one accumulator, merged in shard order. ``workers > 1`` computes the per-shard indexes and
    accumulators in that many processes (``executor`` local|ray, see :mod:`grnfactory.executor`);
    the merge is exact and in shard order, so the result does not depend on either.
    """
    from grnfactory.dataset.reader import Dataset
    from grnfactory.errors import DatasetError
    from grnfactory.executor import ExecutorSpec, Unit, WorkerInit, make_executor, run_units
    from grnfactory.progress import tqdm
    from grnfactory.toolkit.io import resolve_robot

    root = Path(root)
    spec = ExecutorSpec(executor, 0 if executor == "local" and workers <= 1 else workers, ray_address).check()
    ds = Dataset(root)
    robot = resolve_robot(root, robot)
    scene_entries = ds.scene_entries(split)
    if not scene_entries:
        raise DatasetError(f"{root}: no scene shards{'' if split is None else f' for split {split!r}'}")
    label_entries = ds.label_entries(robot, split)
    if not label_entries:
        raise DatasetError(f"{root}: no label shards for robot {robot!r} and split {split!r}")
    total = LabelStats()
    with make_executor(spec, WorkerInit()) as ex:

        def ordered(fn, items) -> Iterator[Any]:  # noqa: ANN001
            # outcomes come in any order; hand them on in shard order (a small reorder buffer)
            buf: dict[int, Any] = {}
            nxt = 0
            for out in run_units(ex, (Unit(i, fn, (item,)) for i, item in enumerate(items))):
                if out.error is not None:
                    out.raise_for_error()
                    raise DatasetError(f"stats: {out.error}")
                buf[out.key] = out.value  # type: ignore[index]
                while nxt in buf:
                    yield buf.pop(nxt)
                    nxt += 1

        # the bar is a context manager so that an error line never lands on a half-drawn bar
        with tqdm(
            total=len(scene_entries) + len(label_entries), desc="stats", unit="shard", disable=not show_progress
        ) as bar:
            infos: dict[tuple[str, str, str], ObjectInfo] = {}
            for part in ordered(_shard_infos, [(root, e.file) for e in scene_entries]):
                infos.update(part)
                bar.update()
            tasks = (
                (root, robot, e.key, {k: infos[k] for k in _label_keys(ds, robot, e) if k in infos})
                for e in label_entries
            )
            for st in ordered(_shard_stats, tasks):
                total = total.merge(st)
                bar.update()
    return robot, total
