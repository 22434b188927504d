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


def test_fcl_check_agrees_with_an_independent_sat_reference():
    rng = np.random.default_rng(7)
    r = RECIPES["panda-3d-20"]
    s = generate_scene(r, "test", 3)
    centres, half, yaws = s.box_arrays()
    # perturb the real scene so that a good share of pairs overlap, touch or nearly touch
    centres = centres + rng.normal(0, 0.02, centres.shape) * (rng.random(len(centres)) < 0.5)[:, None]
    got = set(interpenetrating_pairs(centres, half, yaws))
    ref = {(i, j) for i in range(len(centres)) for j in range(i + 1, len(centres))
           if _sat_overlap(centres[i], half[i], yaws[i], centres[j], half[j], yaws[j])}
    assert got == ref and len(ref) > 5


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
    broken = Scene(s.scene_id, s.recipe, s.robot, s.split, s.index, s.seed,
                   tuple(sunk if x.id == o.id else x for x in s.objects))
    problems = scene_problems(broken, r)
    assert f"test/scene_0: {o.id} does not rest on its support {o.frame_id}" in problems
    assert any(p.endswith(f"and {o.id} interpenetrate") or f": {o.id} and " in p for p in problems)


def test_underneath_objects_are_below_a_surface():
    r = RECIPES["panda-3d-4"]
    count = 0
    for i in range(60):
        s = generate_scene(r, "train", i)
        for o in s.movable:
            if o.placement is Placement.UNDERNEATH:
                count += 1
                top = o.abs_pose.z + o.dimensions[2] / 2
                above = [x for x in s.fixed_objects if x.support and x.abs_pose.z - x.dimensions[2] / 2 >= top - 1e-9
                         and math.hypot(x.abs_pose.x - o.abs_pose.x, x.abs_pose.y - o.abs_pose.y) < max(x.dimensions[:2])]
                assert above, (i, o.id)
    assert count >= 10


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
    tight = replace(r, movable=replace(r.movable, count=40), max_tries=20, max_scene_tries=2,
                    structures=replace(r.structures, min=0, max=0, types=(), rack=None, bar=None, basket=None, counter=None),
                    placement=replace(r.placement, underneath=0.0),
                    workspace=replace(r.workspace, movable_radius=Range((0.3, 0.35))))
    with pytest.raises(GenerationError) as info:
        generate_scene(tight, "train", 3)
    msg = str(info.value)
    assert msg.startswith("recipe 'demo', train scene_3: could not place object")
    assert msg.endswith("within 20 tries (2 scene attempts); widen the workspace or lower the counts")
