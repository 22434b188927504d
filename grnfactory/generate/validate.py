"""Dataset and scene validation: each check returns a list of problems (strings), empty when all is well.

Scene invariants (with the recipe the scene was made from):
- id/order/frame conventions (:meth:`Scene.check_conventions`);
- no two boxes interpenetrate, exact fcl test with the contact rule of :mod:`grnfactory.generate.boxes`,
  and none intrudes on the robot's keep-out volume;
- every movable box and obstacle rests on its support (bottom face on the support's top face, whose
  ``support`` flag is set) with its whole footprint on that surface;
- every box placed ``underneath`` lies below a fixed support surface (the surface's bottom at or above
  the box's top) whose footprint covers the box's whole footprint;
- every box lies within the workspace; movable boxes within the recipe's movable radius.
Structure parts are anchored to ``base`` (their ``frame_id``) as in the published format; shelves
rest on their holders rather than on the base, so the contact check applies to movable boxes and
obstacles only.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from grnfactory.dataset import layout
from grnfactory.dataset.manifest import schema_problems, schema_validator  # noqa: F401 - re-exported
from grnfactory.dataset.reader import Dataset
from grnfactory.errors import DatasetError, GrnFactoryError, SceneError
from grnfactory.generate.boxes import CONTACT_EPS, footprint_corners, inside_rect, interpenetrating_pairs
from grnfactory.recipes import Recipe
from grnfactory.scene import ObjectKind, Placement, Scene

CONTACT_TOL = 1e-6  # m: a bottom face "on" a top face


def scene_problems(scene: Scene, recipe: Recipe | None = None) -> list[str]:
    """Every invariant ``scene`` breaks (see the module docstring); ``recipe`` enables workspace checks."""
    sid = f"{scene.split}/{scene.scene_id}"
    try:
        scene.check_conventions()
    except SceneError as exc:
        return [str(exc)]
    problems: list[str] = []
    centres, half, yaws = scene.box_arrays()
    ids = [o.id for o in scene.objects]
    if recipe is not None:
        lo, hi = np.array(recipe.keepout.min), np.array(recipe.keepout.max)
        centres = np.vstack([centres, (lo + hi) / 2])
        half = np.vstack([half, np.maximum((hi - lo) / 2, 1e-6)])
        yaws = np.append(yaws, 0.0)
        ids.append("<robot keep-out>")
    for i, j in interpenetrating_pairs(centres, half, yaws):
        problems.append(f"{sid}: {ids[i]} and {ids[j]} interpenetrate")
    for o in scene.objects:
        if o.kind not in (ObjectKind.MOVABLE, ObjectKind.OBSTACLE):
            continue
        sup = scene.get(o.frame_id)
        p, q = o.abs_pose, sup.abs_pose
        if not sup.support:
            problems.append(f"{sid}: {o.id} stands on {sup.id}, which is not a support surface")
        if abs((p.z - o.dimensions[2] / 2) - (q.z + sup.dimensions[2] / 2)) > CONTACT_TOL:
            problems.append(f"{sid}: {o.id} does not rest on its support {sup.id}")
        corners = footprint_corners(p.x, p.y, p.yaw, o.dimensions[0] / 2, o.dimensions[1] / 2)
        if not inside_rect(corners, q.x, q.y, q.yaw, sup.dimensions[0] / 2, sup.dimensions[1] / 2, tol=1e-7):
            problems.append(f"{sid}: {o.id} overhangs its support {sup.id}")
        if o.placement is Placement.UNDERNEATH and not _is_covered(scene, o):
            problems.append(f"{sid}: {o.id} is placed underneath but no support surface covers it")
        if recipe is not None:
            r_lo, r_hi = recipe.workspace.movable_radius
            if not r_lo - 1e-9 <= math.hypot(p.x, p.y) <= r_hi + 1e-9:
                problems.append(f"{sid}: {o.id} is outside the movable radius [{r_lo}, {r_hi}]")
    if recipe is not None:
        ws = recipe.workspace
        for o in scene.objects[1:]:
            p = o.abs_pose
            c = footprint_corners(p.x, p.y, p.yaw, o.dimensions[0] / 2, o.dimensions[1] / 2)
            if np.any(np.abs(c) > ws.half_extent_xy + 1e-9) or p.z + o.dimensions[2] / 2 > ws.z_max + 1e-9:
                problems.append(f"{sid}: {o.id} leaves the workspace")
        if len(scene.movable) != recipe.movable.count:
            problems.append(f"{sid}: {len(scene.movable)} movable objects, the recipe says {recipe.movable.count}")
    return problems


def _is_covered(scene: Scene, o) -> bool:  # noqa: ANN001 - SceneObject
    """Whether a fixed support surface above ``o`` (bottom >= o's top) covers o's whole footprint."""
    p = o.abs_pose
    top = p.z + o.dimensions[2] / 2
    corners = footprint_corners(p.x, p.y, p.yaw, o.dimensions[0] / 2, o.dimensions[1] / 2)
    for s in scene.objects:
        if s.support and s.fixed and s.id != o.frame_id:
            q = s.abs_pose
            if q.z - s.dimensions[2] / 2 >= top - CONTACT_EPS and inside_rect(
                corners, q.x, q.y, q.yaw, s.dimensions[0] / 2, s.dimensions[1] / 2, tol=1e-7
            ):
                return True
    return False


def manifest_schema_problems(data: dict) -> list[str]:
    return schema_problems("manifest", data, layout.MANIFEST)


def validate_dataset(root: Path, check_scenes: bool = True, progress: bool = False) -> list[str]:
    """Problems of dataset ``root``: manifest (schema), shard files (presence, checksums, row counts,
    readability by name), scene ids, and every scene's invariants. Empty list = valid."""
    from grnfactory.progress import tqdm

    root = Path(root)
    try:
        ds = Dataset(root, check_files=False)
    except DatasetError as exc:
        return [str(exc)]
    m = ds.manifest
    try:
        recipe = m.recipe_object()
    except GrnFactoryError as exc:
        return [f"{layout.MANIFEST}: recipe: {exc}"]
    problems: list[str] = []
    listed: set[Path] = set()
    bar = tqdm(total=len(m.shard_entries()), unit="shard", desc="validate", disable=not progress)
    for split, info in m.splits.items():
        expect = 0
        for e in info.shards:
            bar.update(1)
            listed.add((root / e.file).resolve())
            try:
                scenes = ds.read_scene_entry(e)  # presence, checksum, schema, rows, ids, indices, numbers
            except DatasetError as exc:
                problems.append(f"{e.file}: {str(exc).split(': ', 1)[-1]}")
                expect += e.rows  # reported once, by name; do not cascade into the count check
                continue
            expect += len(scenes)
            if check_scenes:
                for s in scenes:
                    problems += scene_problems(s, recipe)
        if expect != info.scenes:
            problems.append(f"split {split}: {expect} scenes in shards, the manifest says {info.scenes}")
    bar.close()
    for p in sorted((root / layout.SCENES_DIR).rglob("*")) if (root / layout.SCENES_DIR).is_dir() else []:
        if p.is_file() and p.resolve() not in listed:
            problems.append(f"{p.relative_to(root)}: not listed in {layout.MANIFEST} (stray or temporary file)")
    return problems
