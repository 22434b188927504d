"""Scene generation: invariants over many seeds under exact and independent checks, determinism."""

import math
from dataclasses import replace

import numpy as np
import pytest

from grnfactory.dataset.scenes_io import read_scene_shard, write_scene_shard
from grnfactory.errors import GenerationError
from grnfactory.generate import generate_scene, generate_scene_from_seed, scene_seed
from grnfactory.generate.boxes import CONTACT_EPS, BoxWorld, interpenetrating_pairs
from grnfactory.generate.validate import scene_problems, schema_problems
from grnfactory.recipes import Range, list_recipes, load_recipe
from grnfactory.scene import ObjectKind, Placement, Scene

RECIPES = {r.name: r for r in list_recipes()}


def _sat_overlap(c1, h1, y1, c2, h2, y2, eps=CONTACT_EPS) -> bool:
    """Independent reference: upright boxes overlap iff z intervals and the 2D rectangles (SAT) overlap,
    after shrinking both by eps per face (the contact rule)."""
    h1, h2 = np.asarray(h1) - eps, np.asarray(h2) - eps
    if abs(c1[2] - c2[2]) >= h1[2] + h2[2]:
        return False
    axes1 = [np.array([math.cos(y1), math.sin(y1)]), np.array([-math.sin(y1), math.cos(y1)])]
    axes2 = [np.array([math.cos(y2), math.sin(y2)]), np.array([-math.sin(y2), math.cos(y2)])]
    d = np.asarray(c2[:2]) - np.asarray(c1[:2])
    for a in axes1 + axes2:
        r1 = h1[0] * abs(a @ axes1[0]) + h1[1] * abs(a @ axes1[1])
        r2 = h2[0] * abs(a @ axes2[0]) + h2[1] * abs(a @ axes2[1])
        if abs(d @ a) >= r1 + r2:
            return False
    return True


@pytest.mark.parametrize("name", sorted(RECIPES))
def test_invariants_over_many_seeds(name):
    r = RECIPES[name]
    split = list(r.splits)[-1]
    n = 12 if r.movable.count >= 10 else 40
    modes = set()
    for i in range(n):
        s = generate_scene(r, split, i)
        assert scene_problems(s, r) == [], (name, i)
        modes |= {o.placement for o in s.movable}
        assert s.objects[0].id == "base" and s.objects[0].abs_pose.z + s.objects[0].dimensions[2] / 2 == 0.0
        for o in s.objects:
            if o.kind is ObjectKind.STRUCTURE:
                assert o.id.count("_") == 1 and o.id.startswith(o.structure + "_")
            if "holder" in o.id:
                assert o.structure in o.id and not o.support
    expected = {Placement.RANDOM, Placement.PROXIMITY} | ({Placement.UNDERNEATH} if r.placement.underneath else set())
    assert modes == expected


def _sat_pairs(centres, half, yaws) -> set[tuple[int, int]]:
    return {
        (i, j)
        for i in range(len(centres))
        for j in range(i + 1, len(centres))
        if _sat_overlap(centres[i], half[i], yaws[i], centres[j], half[j], yaws[j])
    }


@pytest.mark.parametrize("name", ["panda-3d-4", "panda-tabletop-4", "pr2-3d-4", "panda-3d-20"])
def test_fcl_check_agrees_with_an_independent_sat_reference_over_many_seeds(name):
    """The generator's exact test (fcl) against a separate SAT implementation, on real scenes (which must
    hold no overlapping pair by either) and on perturbed copies (where many pairs overlap or touch)."""
    rng = np.random.default_rng(7)
    r = RECIPES[name]
    split = list(r.splits)[-1]
    overlapping = 0
    for i in range(8 if r.movable.count >= 10 else 25):
        s = generate_scene(r, split, i)
        centres, half, yaws = s.box_arrays()
        assert interpenetrating_pairs(centres, half, yaws) == [] and _sat_pairs(centres, half, yaws) == set(), (name, i)
        moved = centres + rng.normal(0, 0.02, centres.shape) * (rng.random(len(centres)) < 0.5)[:, None]
        got = set(interpenetrating_pairs(moved, half, yaws))
        assert got == _sat_pairs(moved, half, yaws), (name, i)
        overlapping += len(got)
    assert overlapping > 10  # the perturbation did produce overlaps for the two to agree on


def test_box_world_contact_rule():
    w = BoxWorld()
    w.add((0.0, 0.0, 0.05), (0.1, 0.1, 0.05), 0.0)
    assert not w.collides((0.0, 0.0, 0.15), (0.05, 0.05, 0.05), 0.3)  # resting on top: contact, allowed
    assert not w.collides((0.2, 0.0, 0.05), (0.1, 0.1, 0.05), 0.0)  # face to face beside it
    assert w.collides((0.0, 0.0, 0.15 - 1e-4), (0.05, 0.05, 0.05), 0.3)  # sunk 0.1 mm into it
    assert w.collides((0.2 - 1e-4, 0.0, 0.05), (0.1, 0.1, 0.05), 0.0)
    assert w.collides((0.12, 0.12, 0.05), (0.05, 0.05, 0.05), math.pi / 4)  # a corner cutting in
    assert not w.collides((0.14, 0.14, 0.05), (0.05, 0.05, 0.05), math.pi / 4)  # its edge clears the corner


def test_validation_catches_broken_scenes():
    r = RECIPES["panda-3d-4"]
    s = generate_scene(r, "test", 0)
    o = s.movable[0]
    sunk = replace(o, pose=replace(o.pose, z=o.pose.z - 0.01), abs_pose=replace(o.abs_pose, z=o.abs_pose.z - 0.01))
    broken = Scene(
        s.scene_id, s.recipe, s.robot, s.split, s.index, s.seed, tuple(sunk if x.id == o.id else x for x in s.objects)
    )
    problems = scene_problems(broken, r)
    assert f"test/scene_0: {o.id} does not rest on its support {o.frame_id}" in problems
    assert any(p.endswith(f"and {o.id} interpenetrate") or f": {o.id} and " in p for p in problems)


def _rect_corners(o) -> np.ndarray:
    p, (l, w, _) = o.abs_pose, o.dimensions
    c, sn = math.cos(p.yaw), math.sin(p.yaw)
    return np.array(
        [
            [p.x + c * a * l / 2 - sn * b * w / 2, p.y + sn * a * l / 2 + c * b * w / 2]
            for a, b in ((1, 1), (-1, 1), (-1, -1), (1, -1))
        ]
    )


def _inside(points: np.ndarray, o, tol: float = 1e-7) -> bool:
    """All points inside the footprint of ``o`` (convex polygon: same side of every edge)."""
    poly = _rect_corners(o)
    for k in range(4):
        a, b = poly[k], poly[(k + 1) % 4]
        edge, rel = b - a, points - a
        if np.any(edge[0] * rel[:, 1] - edge[1] * rel[:, 0] < -tol):
            return False
    return True


def _covering_surfaces(s: Scene, o) -> list:
    """Fixed support surfaces whose bottom is at or above o's top and whose footprint covers o's."""
    top = o.abs_pose.z + o.dimensions[2] / 2
    return [
        x
        for x in s.fixed_objects
        if x.support
        and x.id != o.frame_id
        and x.abs_pose.z - x.dimensions[2] / 2 >= top - 1e-9
        and _inside(_rect_corners(o), x)
    ]


@pytest.mark.parametrize("name", ["panda-3d-4", "pr2-3d-4", "panda-3d-10"])
def test_underneath_objects_are_covered_by_a_surface_above(name):
    r = RECIPES[name]
    split = list(r.splits)[-1]
    count = 0
    for i in range(60 if r.movable.count < 10 else 12):
        s = generate_scene(r, split, i)
        for o in s.movable:
            if o.placement is Placement.UNDERNEATH:
                count += 1
                assert _covering_surfaces(s, o), (name, i, o.id)
    assert count >= 10


def test_validation_rejects_underneath_boxes_not_fully_covered():
    r = RECIPES["panda-3d-4"]
    for i in range(200):
        s = generate_scene(r, "test", i)
        o = next((o for o in s.movable if o.placement is Placement.UNDERNEATH and o.frame_id == "base"), None)
        if o is not None:
            break
    cover = _covering_surfaces(s, o)[0]
    q = cover.abs_pose
    # slide the box along the cover's local x until its centre sits just inside the cover's edge: the
    # centre is still covered, a part of its footprint is not
    reach = cover.dimensions[0] / 2 - 1e-3
    dx, dy = q.x + math.cos(q.yaw) * reach - o.abs_pose.x, q.y + math.sin(q.yaw) * reach - o.abs_pose.y
    moved = replace(
        o,
        pose=replace(o.pose, x=o.pose.x + dx, y=o.pose.y + dy),
        abs_pose=replace(o.abs_pose, x=o.abs_pose.x + dx, y=o.abs_pose.y + dy),
    )
    broken = Scene(
        s.scene_id, s.recipe, s.robot, s.split, s.index, s.seed, tuple(moved if x.id == o.id else x for x in s.objects)
    )
    assert not _covering_surfaces(broken, moved)
    problems = scene_problems(broken, r)
    assert f"test/{s.scene_id}: {o.id} is placed underneath but no support surface covers it" in problems
    # tagged underneath on the open floor: no cover at all
    far = next(x for x in s.movable if x.placement is not Placement.UNDERNEATH and not _covering_surfaces(s, x))
    tagged = Scene(
        s.scene_id,
        s.recipe,
        s.robot,
        s.split,
        s.index,
        s.seed,
        tuple(replace(x, placement=Placement.UNDERNEATH) if x.id == far.id else x for x in s.objects),
    )
    assert f"test/{s.scene_id}: {far.id} is placed underneath but no support surface covers it" in scene_problems(
        tagged, r
    )


def test_tabletop_everything_stands_on_the_base():
    r = RECIPES["panda-tabletop-4"]
    n_obstacles = 0
    for i in range(40):
        s = generate_scene(r, "test", i)
        assert all(o.kind in (ObjectKind.BASE, ObjectKind.MOVABLE, ObjectKind.OBSTACLE) for o in s.objects)
        assert all(o.frame_id == "base" for o in s.objects[1:])
        n_obstacles = max(n_obstacles, sum(o.kind is ObjectKind.OBSTACLE for o in s.objects))
    assert n_obstacles >= 3  # the 0-4 range is used, not the old 0-2


def test_yaw_jitter_and_headroom_are_recipe_parameters():
    r = RECIPES["panda-3d-4"]

    def yaw_errors(recipe) -> list[float]:
        out = []
        for i in range(10):
            s = generate_scene(recipe, "test", i)
            # these parts sit at the structure frame's origin, so their bearing is the frame's
            for o in s.objects:
                if o.structure and o.id.split("_")[1] in ("shelf0", "top", "block", "floor"):
                    bearing = math.atan2(o.abs_pose.y, o.abs_pose.x)
                    out.append(abs((o.abs_pose.yaw - bearing + math.pi) % (2 * math.pi) - math.pi))
        return out

    straight = yaw_errors(replace(r, structures=replace(r.structures, yaw_jitter=0.0)))
    assert len(straight) >= 10 and max(straight) < 1e-9
    jittered = yaw_errors(r)
    assert max(jittered) <= r.structures.yaw_jitter + 1e-9 and max(jittered) > 0.2
    roomy = replace(r, placement=replace(r.placement, underneath_headroom=0.08))
    seen = 0
    for i in range(80):
        s = generate_scene(roomy, "test", i)
        for o in s.movable:
            if o.placement is Placement.UNDERNEATH:
                top = o.abs_pose.z + o.dimensions[2] / 2
                cover = min(x.abs_pose.z - x.dimensions[2] / 2 for x in _covering_surfaces(s, o))
                assert cover - top >= 0.08 - 1e-9
                seen += 1
    assert seen >= 5


def test_fallback_restart_or_renormalise():
    r = RECIPES["panda-tabletop-4"]
    # only proximity: the first box has no neighbour on an empty table, so "restart" can never succeed
    prox = replace(r, max_scene_tries=3, placement=replace(r.placement, random=0.0, proximity=1.0, fallback="restart"))
    with pytest.raises(GenerationError, match=r"could not place object0 \(proximity: no neighbour yet\)"):
        generate_scene(prox, "test", 0)
    # "renormalise" with no applicable mode left restarts too, naming why
    with pytest.raises(GenerationError, match=r"could not place object0 \(no applicable placement mode\)"):
        generate_scene(replace(prox, placement=replace(prox.placement, fallback="renormalise")), "test", 0)
    # the default mix: the first box falls back to random, later ones use proximity; each records its mode
    s = generate_scene(r, "test", 0)
    assert s.movable[0].placement is Placement.RANDOM


def test_deterministic_and_pure():
    r = RECIPES["panda-3d-4"]
    a = generate_scene(r, "val", 5)
    assert generate_scene(r, "val", 5) == a
    assert generate_scene_from_seed(r, "val", 5, a.seed) == a
    assert a.seed == scene_seed(r, "val", 5)
    assert generate_scene(r, "val", 6) != a and generate_scene(r, "test", 5) != a
    assert generate_scene(r, "val", 5, seed=1) != a
    seeds = {scene_seed(r, sp, i) for sp in ("train", "val", "test") for i in range(2000)}
    assert len(seeds) == 6000


def test_round_trips_and_schema(tmp_path):
    r = RECIPES["pr2-3d-4"]
    scenes = [generate_scene(r, "train", i) for i in range(5)]
    for s in scenes:
        assert Scene.from_dict(s.to_dict()) == s
        assert schema_problems("scene", s.to_dict(), s.scene_id) == []
    write_scene_shard(tmp_path / "s.parquet", scenes)
    assert read_scene_shard(tmp_path / "s.parquet") == scenes


def test_unsatisfiable_recipe_fails_clearly():
    r = load_recipe("demo")
    tight = replace(
        r,
        movable=replace(r.movable, count=40),
        max_tries=20,
        max_scene_tries=2,
        structures=replace(r.structures, min=0, max=0, types=(), rack=None, bar=None, basket=None, counter=None),
        placement=replace(r.placement, underneath=0.0),
        workspace=replace(r.workspace, movable_radius=Range((0.3, 0.35))),
    )
    with pytest.raises(GenerationError) as info:
        generate_scene(tight, "train", 3)
    msg = str(info.value)
    assert msg.startswith("recipe 'demo', train scene_3: could not place object")
    assert msg.endswith("within 20 tries (2 scene attempts); widen the workspace or lower the counts")
