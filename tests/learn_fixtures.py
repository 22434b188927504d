"""Hand-built fixtures for the learning tests: small box scenes and geometric, rule-made label rows.

The labels are NOT planner labels; they are a deterministic function of the world geometry, so that
(a) models can learn and overfit them, and (b) turning a box (dimension switch / π rotation) changes
which *named* side carries a label exactly as the augmentation's permutation says — the test of that
permutation's direction. Rule per movable object and grasp type (10 candidates each):

- approach point of a side = centre + n·(half extent along n + 0.08), n the face normal in the world
  (Front +x, Left +y, Rear −x, Right −y of the object frame, Top +z);
- IK feasible iff that point is within 0.75 m of (0, 0, 0.3) and ≥ 0.25 m from the z axis;
- a candidate (a symmetric set of points across the face) is obstructed by every other non-base,
  non-support box that contains its approach point (oriented-box test);
- feasible iff IK feasible and some candidate is unobstructed. Scenes with ``index % 7 == 3`` get
  their last object's types undecided (planner timeouts); ``index % 11 == 5`` gets an error row.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from grnfactory.dataset import layout
from grnfactory.dataset.labels_io import write_label_shard
from grnfactory.dataset.scenes_io import write_scene_shard
from grnfactory.labels import GRASP_TYPES, AnnotationStatus, GraspTypeLabels, ObjectAnnotation, failing_stage_of
from grnfactory.scene import ObjectKind, Placement, Pose, Scene, SceneObject

NORMALS = {"Top": (0, 0, 1), "Front": (1, 0, 0), "Rear": (-1, 0, 0), "Right": (0, -1, 0), "Left": (0, 1, 0)}


def make_scene(
    rng: np.random.Generator, index: int, n_fixed: int = 4, n_movable: int = 4, split: str = "train"
) -> Scene:
    """base, ``n_fixed`` counters/obstacles on the base, ``n_movable`` boxes on counters or the base."""
    base = Pose(0.0, 0.0, -0.05, 0.0)
    objs = [SceneObject("base", ObjectKind.BASE, (2.0, 2.0, 0.1), base, base, "world", True, True)]
    supports = [objs[0]]
    for k in range(n_fixed):
        dims = (float(rng.uniform(0.2, 0.5)), float(rng.uniform(0.2, 0.5)), float(rng.uniform(0.2, 0.6)))
        r, a = rng.uniform(0.35, 0.9), rng.uniform(-math.pi, math.pi)
        abs_p = Pose(r * math.cos(a), r * math.sin(a), dims[2] / 2, float(rng.uniform(-math.pi, math.pi)))
        is_counter = k % 2 == 0
        oid = f"counter{k}_top" if is_counter else f"obstacle{k}"
        kind = ObjectKind.STRUCTURE if is_counter else ObjectKind.OBSTACLE
        o = SceneObject(
            oid,
            kind,
            dims,
            base.relative(abs_p),
            abs_p,
            "base",
            True,
            is_counter,
            f"counter{k}" if is_counter else None,
        )
        objs.append(o)
        if is_counter:
            supports.append(o)
    for k in range(n_movable):
        sup = supports[int(rng.integers(len(supports)))]
        dims = (float(rng.uniform(0.04, 0.12)), float(rng.uniform(0.04, 0.12)), float(rng.uniform(0.05, 0.2)))
        if sup.id == "base":
            r, a = rng.uniform(0.3, 0.9), rng.uniform(-math.pi, math.pi)
            x, y = r * math.cos(a), r * math.sin(a)
        else:
            loc = Pose(
                float(rng.uniform(-0.3, 0.3)) * sup.dimensions[0],
                float(rng.uniform(-0.3, 0.3)) * sup.dimensions[1],
                0,
                0,
            )
            p = sup.abs_pose.compose(loc)
            x, y = p.x, p.y
        z = sup.abs_pose.z + sup.dimensions[2] / 2 + dims[2] / 2
        abs_p = Pose(x, y, z, float(rng.uniform(-math.pi, math.pi)))
        objs.append(
            SceneObject(
                f"object{k}",
                ObjectKind.MOVABLE,
                dims,
                sup.abs_pose.relative(abs_p),
                abs_p,
                sup.id,
                False,
                False,
                None,
                Placement.RANDOM,
            )
        )
    return Scene(f"scene_{index}", "fixture", "panda", split, index, int(rng.integers(1 << 31)), tuple(objs))


def _inside(p: np.ndarray, o: SceneObject) -> bool:
    c = np.array(o.abs_pose.as_tuple()[:3])
    d = p - c
    cy, sy = math.cos(o.abs_pose.yaw), math.sin(o.abs_pose.yaw)
    local = np.array([cy * d[0] + sy * d[1], -sy * d[0] + cy * d[1], d[2]])
    return bool(np.all(np.abs(local) <= np.array(o.dimensions) / 2))


def label_object(scene: Scene, oid: str) -> ObjectAnnotation:
    """The rule-made annotation row of one movable object (module docstring)."""
    o = scene.get(oid)
    c = np.array(o.abs_pose.as_tuple()[:3])
    cy, sy = math.cos(o.abs_pose.yaw), math.sin(o.abs_pose.yaw)
    rot = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1.0]])
    half = np.array(o.dimensions) / 2
    others = [q for q in scene.objects if q.id not in (oid, "base", o.frame_id)]
    undecided = scene.index % 7 == 3 and oid == scene.movable[-1].id
    types = []
    for g in GRASP_TYPES:
        n_local = np.array(NORMALS[g], dtype=float)
        n = rot @ n_local
        reach = c + n * (float(np.abs(n_local) @ half) + 0.08)
        ik = np.linalg.norm(reach - [0, 0, 0.3]) < 0.75 and np.hypot(reach[0], reach[1]) >= 0.25
        # 10 candidates: 5 along each of the two in-face local axes (a set symmetric under turns)
        axes = [a for a in range(3) if n_local[a] == 0]
        pts = []
        for a in axes:
            for t in (-0.4, -0.2, 0.0, 0.2, 0.4):
                off = np.zeros(3)
                off[a] = t * 2 * half[a]
                pts.append(reach + rot @ off)
        counts: dict[str, int] = {}
        outcomes: dict[str, int] = {}
        free = 0
        for p in pts:
            hit = [q.id for q in others if _inside(p, q)]
            for h in hit:
                counts[h] = counts.get(h, 0) + 1
            if hit:
                outcomes["eef_obstructed"] = outcomes.get("eef_obstructed", 0) + 1
            elif not ik:
                outcomes["no_ik"] = outcomes.get("no_ik", 0) + 1
            else:
                free += 1
        if free:
            if undecided:
                outcomes["planner_timeout"] = free
            else:
                outcomes["feasible"] = 1
                if free > 1:
                    outcomes["not_planned"] = free - 1
        obstructors = tuple(sorted(counts.items(), key=lambda kv: (-kv[1], kv[0])))
        types.append(GraspTypeLabels(g, len(pts), outcomes, 0 if ik else len(pts), obstructors))
    types_t = tuple(types)
    feasible = any(t.feasible for t in types_t)
    a = ObjectAnnotation(
        scene.scene_id,
        oid,
        scene.split,
        "panda",
        AnnotationStatus.OK,
        types_t,
        failing_stage_of(types_t),
        0.01,
        "fixture",
        1.0,
        np.zeros((2, 7)) if feasible else None,
    )
    a.validate()
    return a


def label_scene(scene: Scene) -> list[ObjectAnnotation]:
    rows = [label_object(scene, o.id) for o in scene.movable]
    if scene.index % 11 == 5:
        rows[0] = ObjectAnnotation(
            scene.scene_id, rows[0].object_id, scene.split, "panda", AnnotationStatus.ERROR, error="fixture error"
        )
    return rows


def write_dataset(root: Path, n_scenes: dict[str, int], seed: int = 0, n_fixed: int = 4, n_movable: int = 4) -> Path:
    """A grnfactory dataset directory with scene and ``panda`` label shards for each split."""
    rng = np.random.default_rng(seed)
    index = 0
    for split, n in n_scenes.items():
        scenes = []
        for _ in range(n):
            scenes.append(make_scene(rng, index, n_fixed, n_movable, split))
            index += 1
        for s in scenes:
            s.check_conventions()
        write_scene_shard(layout.scene_shard_path(root, split, 0), scenes)
        write_label_shard(layout.label_shard_path(root, "panda", split, 0), [a for s in scenes for a in label_scene(s)])
    from toolkit_fixtures import index_dataset

    index_dataset(root, chunk=max(n_scenes.values()))
    return root
