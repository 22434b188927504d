"""Hand-built datasets for the toolkit tests: small valid scenes and consistent label records.

Labels are drawn at random but obey every invariant of labels.md (one outcome per candidate,
``no_ik_count >= count(no_ik)``, obstructors only from stage 1/3 failures, timeouts -> undecided,
a trajectory for every feasible action), so each writer/reader path sees realistic variety.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from grnfactory.dataset import layout
from grnfactory.dataset.labels_io import write_label_shard
from grnfactory.labels import (
    GRASP_TYPES,
    AnnotationStatus,
    GraspTypeLabels,
    ObjectAnnotation,
    Outcome,
    failing_stage_of,
)
from grnfactory.scene import ObjectKind, Placement, Pose, Scene, SceneObject


def make_scene(
    rng: np.random.Generator,
    split: str,
    index: int,
    recipe: str = "fixture-3d",
    robot: str = "panda",
    n_movable: int | None = None,
) -> Scene:
    """base, a two-board rack, a counter top, an obstacle, then 1-4 movable boxes on random supports."""
    base_p = Pose(0.0, 0.0, -0.05, 0.0)
    objs = [SceneObject("base", ObjectKind.BASE, (3.0, 3.0, 0.1), base_p, base_p, "world", True, True)]

    def add_fixed(oid, kind, dims, rel, frame, support, structure=None):
        parent = next(o for o in objs if o.id == frame).abs_pose
        objs.append(SceneObject(oid, kind, dims, rel, parent.compose(rel), frame, True, support, structure))

    yaw = float(rng.uniform(-math.pi, math.pi))
    r = float(rng.uniform(0.5, 0.9))
    add_fixed(
        "rack0_board0",
        ObjectKind.STRUCTURE,
        (0.4, 0.6, 0.02),
        Pose(r * math.cos(yaw), r * math.sin(yaw), 0.35, yaw),
        "base",
        True,
        "rack0",
    )
    add_fixed(
        "rack0_board1", ObjectKind.STRUCTURE, (0.4, 0.6, 0.02), Pose(0.0, 0.0, 0.3, 0.0), "rack0_board0", True, "rack0"
    )
    add_fixed(
        "counter0_top",
        ObjectKind.STRUCTURE,
        (0.5, 0.8, 0.7),
        Pose(float(rng.uniform(-0.9, -0.4)), float(rng.uniform(-0.6, 0.6)), 0.4, float(rng.uniform(0, 3))),
        "base",
        True,
        "counter0",
    )
    add_fixed(
        "obstacle0",
        ObjectKind.OBSTACLE,
        (0.1, 0.1, 0.3),
        Pose(float(rng.uniform(0.3, 1.0)), float(rng.uniform(-1.0, 1.0)), 0.2, 0.0),
        "base",
        False,
    )
    n = int(rng.integers(1, 5)) if n_movable is None else n_movable
    for k in range(n):
        sup = objs[int(rng.integers(0, 4))] if k == 0 else objs[int(rng.integers(0, len(objs)))]
        if not sup.support:
            sup = objs[0]
        dims = tuple(float(v) for v in rng.uniform(0.03, 0.12, size=3))
        rel = Pose(
            float(rng.uniform(-0.1, 0.1)),
            float(rng.uniform(-0.1, 0.1)),
            sup.dimensions[2] / 2 + dims[2] / 2,
            float(rng.uniform(-math.pi, math.pi)),
        )
        objs.append(
            SceneObject(
                f"object{k}",
                ObjectKind.MOVABLE,
                dims,
                rel,
                sup.abs_pose.compose(rel),
                sup.id,
                False,
                False,
                None,
                list(Placement)[int(rng.integers(0, 3))],
            )
        )
    s = Scene(f"scene_{index}", recipe, robot, split, index, int(rng.integers(0, 2**31)), tuple(objs))
    s.check_conventions()
    return s


_DECIDED = [
    Outcome.EEF_OBSTRUCTED,
    Outcome.NO_IK,
    Outcome.ARM_COLLISION,
    Outcome.SELF_COLLISION,
    Outcome.APPROACH,
    Outcome.MOTION_PLANNING,
    Outcome.LIFT,
]


def make_type(rng: np.random.Generator, g: str, scene: Scene, object_id: str, mode: str) -> GraspTypeLabels:
    """One type's labels; mode: 'feasible', 'infeasible', 'undecided', 'all_no_ik' or 'blocked'."""
    n = int(rng.integers(1, 13))
    others = [o.id for o in scene.objects if o.id != object_id]
    if mode == "all_no_ik":
        return GraspTypeLabels(g, n, {"no_ik": n}, n)
    if mode == "blocked":  # one object obstructs every candidate at stage 1
        blocker = others[int(rng.integers(0, len(others)))]
        return GraspTypeLabels(g, n, {"eef_obstructed": n}, int(rng.integers(0, n + 1)), ((blocker, n),))
    outcomes = [_DECIDED[i] for i in rng.integers(0, len(_DECIDED), size=n)]
    if mode == "feasible":
        outcomes[int(rng.integers(0, n))] = Outcome.FEASIBLE
        outcomes = [Outcome.NOT_PLANNED if o is Outcome.MOTION_PLANNING and rng.random() < 0.5 else o for o in outcomes]
    elif mode == "undecided":
        outcomes[int(rng.integers(0, n))] = Outcome.PLANNER_TIMEOUT
    counts: dict[str, int] = {}
    for o in outcomes:
        counts[o.value] = counts.get(o.value, 0) + 1
    # candidates blocked at stage 1 may also lack IK (IK is computed for all of them)
    no_ik = counts.get("no_ik", 0) + int(rng.integers(0, counts.get("eef_obstructed", 0) + 1))
    blocking = counts.get("eef_obstructed", 0) + counts.get("arm_collision", 0)
    obst: dict[str, int] = {}
    for _ in range(blocking):
        oid = others[int(rng.integers(0, len(others)))]
        obst[oid] = min(blocking, obst.get(oid, 0) + 1)
    pairs = tuple(sorted(obst.items(), key=lambda kv: (-kv[1], kv[0])))
    return GraspTypeLabels(g, n, counts, no_ik, pairs)


def make_annotation(
    rng: np.random.Generator, scene: Scene, object_id: str, robot: str = "panda", error_rate: float = 0.05
) -> ObjectAnnotation:
    if rng.random() < error_rate:
        return ObjectAnnotation(
            scene.scene_id,
            object_id,
            scene.split,
            robot,
            AnnotationStatus.ERROR,
            planner="bitrrt",
            error="RuntimeError: fixture failure",
        )
    modes = ["feasible", "infeasible", "undecided", "all_no_ik", "blocked"]
    p = [0.3, 0.35, 0.05, 0.2, 0.1]
    types = tuple(make_type(rng, g, scene, object_id, modes[int(rng.choice(5, p=p))]) for g in GRASP_TYPES)
    feas = any(t.feasible for t in types)
    ftype = next((t.grasp_type for t in types if t.feasible), None)
    a = ObjectAnnotation(
        scene.scene_id,
        object_id,
        scene.split,
        robot,
        AnnotationStatus.OK,
        types,
        failing_stage_of(types),
        planning_time_s=float(10 ** rng.uniform(-2.5, 1.5)),
        planner="bitrrt",
        planner_budget_s=2.0,
        trajectory=rng.normal(size=(6, 7)) if feas else None,
        trajectory_grasp_type=ftype,
        trajectory_grasp_index=0 if feas else None,
        stage_times_s={"ik": 0.01},
    )
    a.validate()
    return a


def make_dataset(
    root: Path,
    seed: int,
    n_scenes: dict[str, int] | None = None,
    shard_size: int = 3,
    recipe: str = "demo",
    robot: str | None = None,
    error_rate: float = 0.05,
    recipe_changes: dict | None = None,
    params: dict | None = None,
) -> dict[str, list[Scene]]:
    """A dataset made by the real generator (``demo`` recipe, resized) plus fixture labels.

    Writes the generate manifest (by ``generate_dataset``), label shards aligned with the scene
    shards, and an annotate-layout labels manifest (C = ``shard_size``) recording ``params``.
    """
    from grnfactory.generate import generate_dataset
    from grnfactory.recipes import Recipe, load_recipe
    from grnfactory.toolkit.io import iter_scene_shards
    from grnfactory.toolkit.manifest import write_labels_manifest

    rng = np.random.default_rng(seed)
    n_scenes = n_scenes or {"train": 5, "val": 2, "test": 3}
    d = load_recipe("demo").to_dict()
    d["name"] = recipe
    d["splits"] = {s: {"scenes": n, "seed": 100 + i} for i, (s, n) in enumerate(n_scenes.items())}
    d["shard_size"] = shard_size
    if robot is not None:
        d["robot"] = robot
    d.update(recipe_changes or {})
    rec = Recipe.from_dict(d, source="tests.toolkit_fixtures")
    generate_dataset(rec, root, workers=0, seed=seed, progress=False)
    out: dict[str, list[Scene]] = {}
    for p, scenes in iter_scene_shards(root):
        split, k = scenes[0].split, int(p.stem.split("-")[-1])
        out.setdefault(split, []).extend(scenes)
        anns = [make_annotation(rng, s, o.id, rec.robot, error_rate) for s in scenes for o in s.movable]
        write_label_shard(layout.label_shard_path(root, rec.robot, split, k), anns)
    from grnfactory.annotate.params import default_params

    write_labels_manifest(
        root,
        rec.robot,
        shard_size,
        {
            "params": {**default_params(rec.robot).to_dict(), **(params or {})},
            "dense_resolution_rad": default_params(rec.robot).dense_resolution,
        },
    )
    return out


def index_dataset(root: Path, robot: str = "panda", chunk: int = 32) -> None:
    """Write the manifests of a dataset whose shards a test wrote by hand (recipe None, like an
    imported set; label chunks of ``chunk`` scenes; the robot's default annotation params)."""
    from grnfactory.annotate.params import default_params
    from grnfactory.toolkit.manifest import write_dataset_manifests

    params = default_params(robot)
    write_dataset_manifests(
        root,
        "tests",
        None,
        {robot: (chunk, {"params": params.to_dict(), "dense_resolution_rad": params.dense_resolution})},
        {},
    )


def reseal(root: Path, robots: tuple[str, ...] = ("panda",)) -> None:
    """Rewrite every manifest checksum (and row count) to match the files as they are now: the
    dataset a hostile or careless tool would produce, consistent metadata around bad contents."""
    from dataclasses import replace

    import pyarrow.parquet as pq

    from grnfactory.dataset.manifest import LabelsManifest, SceneManifest
    from grnfactory.dataset.reader import Dataset
    from grnfactory.dataset.shards import sha256_of

    root = Path(root)

    def fix(e, p):
        try:
            rows = pq.read_metadata(p).num_rows
        except Exception:  # unreadable footer: keep the recorded count, the reader reports the file
            rows = e.rows
        return replace(e, sha256=sha256_of(p), bytes=p.stat().st_size, rows=rows)

    m = SceneManifest.read(root)
    splits = {s: replace(v, shards=tuple(fix(e, root / e.file) for e in v.shards)) for s, v in m.splits.items()}
    replace(m, splits=splits).write(root)
    ds = Dataset(root, check_files=False)
    for robot in robots:
        lm = LabelsManifest.read(root, robot)
        if lm is None:
            continue
        c = lm.scenes_per_shard
        shards = {
            k: replace(
                fix(e, layout.labels_dir(root, robot) / e.file),
                scene_shards=ds.scene_sources(e.split, e.shard * c, e.shard * c + e.n_scenes),
            )
            for k, e in lm.shards.items()
        }
        replace(lm, shards=shards).write(root)
