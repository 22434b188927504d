"""Scene model: pose composition, conventions, dict and Parquet round trips."""

import math

import pytest

from grnfactory.dataset.scenes_io import read_scene_shard, write_scene_shard
from grnfactory.errors import SceneError
from grnfactory.scene import IDENTITY, ObjectKind, Placement, Pose, Scene, SceneObject


def _scene() -> Scene:
    base_pose = Pose(0, 0, -0.05, 0)
    table_rel = Pose(0.6, 0.0, 0.4, math.pi / 2)
    table_abs = base_pose.compose(table_rel)
    obj_rel = Pose(0.1, 0.0, 0.41, 0.3)
    return Scene(
        scene_id="scene_7",
        recipe="demo",
        robot="panda",
        split="test",
        index=7,
        seed=123,
        objects=(
            SceneObject("base", ObjectKind.BASE, (2.0, 2.0, 0.1), base_pose, base_pose, "world", True, True),
            SceneObject(
                "counter0_top",
                ObjectKind.STRUCTURE,
                (0.8, 0.5, 0.7),
                table_rel,
                table_abs,
                "base",
                True,
                True,
                "counter0",
            ),
            SceneObject(
                "object0",
                ObjectKind.MOVABLE,
                (0.06, 0.04, 0.12),
                obj_rel,
                table_abs.compose(obj_rel),
                "counter0_top",
                False,
                False,
                None,
                Placement.RANDOM,
            ),
        ),
    )


def test_compose_and_relative_are_inverse():
    a, b = Pose(0.3, -0.2, 0.1, 1.1), Pose(0.5, 0.25, 0.3, -0.4)
    back = a.relative(a.compose(b))
    assert back.as_tuple() == pytest.approx(b.as_tuple())
    assert IDENTITY.compose(b) == b


def test_compose_rotates_counter_clockwise():
    p = Pose(1, 0, 0, math.pi / 2).compose(Pose(1, 0, 0, 0))
    assert (p.x, p.y) == pytest.approx((1.0, 1.0))


def test_conventions_and_round_trips(tmp_path):
    s = _scene()
    s.check_conventions()
    assert Scene.from_dict(s.to_dict()) == s
    write_scene_shard(tmp_path / "s.parquet", [s, s])
    assert read_scene_shard(tmp_path / "s.parquet") == [s, s]
    grn = s.to_grn_json()
    assert list(grn["objects"]) == ["base", "counter0_top", "object0"]
    assert grn["objects"]["object0"]["abs_pose"][3:5] == [0.0, 0.0]


def test_reserved_ids_rejected():
    s = _scene()
    o = s.objects[1]
    bad = Scene(
        s.scene_id,
        s.recipe,
        s.robot,
        s.split,
        s.index,
        s.seed,
        (
            s.objects[0],
            SceneObject("link_shelf", o.kind, o.dimensions, o.pose, o.abs_pose, o.frame_id, True, True),
            s.objects[2],
        ),
    )
    with pytest.raises(SceneError, match="reserved word"):
        bad.check_conventions()
