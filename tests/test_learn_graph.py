"""Scene graph: the neighbour rule, edge layout, labels and masks, the vectorised builder vs a loop."""

import math

import numpy as np
import pytest

from grnfactory.errors import DatasetError, ModelError
from grnfactory.labels import GRASP_TYPES, AnnotationStatus, GraspTypeLabels, ObjectAnnotation, failing_stage_of
from grnfactory.learn.graph import (
    EDGE_PROXIMITY,
    EDGE_SELF,
    EDGE_SUPPORT,
    NEIGHBOUR_K,
    SUP_DOWN,
    SUP_SELF,
    SUP_UP,
    build_graph,
    node_features,
    planning_frame,
)
from grnfactory.scene import ObjectKind, Placement, Pose, Scene, SceneObject
from tests.learn_fixtures import make_scene


def _obj(oid, kind, dims, abs_pose, frame, parent_abs, fixed=True, support=False):
    return SceneObject(
        oid,
        kind,
        dims,
        parent_abs.relative(abs_pose),
        abs_pose,
        frame,
        fixed,
        support,
        placement=None if fixed else Placement.RANDOM,
    )


def hand_scene() -> Scene:
    """base; counter at x=0.6; object0 on it; obstacle1 0.5 m from object0 (a neighbour); obstacle2 far;
    object1 on the base exactly at the threshold distance from object0."""
    base = Pose(0, 0, -0.05, 0)
    counter = Pose(0.6, 0, 0.2, 0)
    o0 = Pose(0.6, 0.0, 0.45, 0.5)
    objs = [
        SceneObject("base", ObjectKind.BASE, (2, 2, 0.1), base, base, "world", True, True),
        _obj("counter0_top", ObjectKind.STRUCTURE, (0.4, 0.3, 0.4), counter, "base", base, support=True),
        _obj("obstacle1", ObjectKind.OBSTACLE, (0.2, 0.1, 0.3), Pose(0.6, 0.5, 0.15, 0), "base", base),
        _obj("obstacle2", ObjectKind.OBSTACLE, (0.2, 0.1, 0.3), Pose(-0.9, 0.0, 0.15, 0), "base", base),
    ]
    # threshold(object0, object1) = (0.1 + 0.1 + 0.6) / 2 = 0.4 m; put object1 exactly 0.4 m away in xy
    objs.append(_obj("object0", ObjectKind.MOVABLE, (0.1, 0.05, 0.1), o0, "counter0_top", counter, fixed=False))
    objs.append(
        _obj("object1", ObjectKind.MOVABLE, (0.05, 0.1, 0.1), Pose(0.6, -0.4, 0.05, 0), "base", base, fixed=False)
    )
    return Scene("scene_1", "hand", "panda", "test", 1, 0, tuple(objs))


def test_hand_computed_edges():
    g = build_graph(hand_scene())
    ids = g.object_ids
    edges = {(ids[s], ids[t], int(k)) for (s, t), k in zip(g.edge_index.T, g.edge_kind)}
    assert edges == {
        ("object0", "object0", EDGE_SELF),
        ("counter0_top", "object0", EDGE_SUPPORT),
        ("object1", "object0", EDGE_PROXIMITY),  # exactly at the 0.4 m threshold: <= keeps it
        ("object1", "object1", EDGE_SELF),
        ("base", "object1", EDGE_SUPPORT),
        ("object0", "object1", EDGE_PROXIMITY),
        ("counter0_top", "object1", EDGE_PROXIMITY),  # 0.4 m <= (0.4 + 0.1 + 0.6)/2
    }
    # obstacle1 is 0.5 m from object0 and its threshold is (0.2 + 0.1 + 0.6)/2 = 0.45 m: no edge;
    # base is never a proximity neighbour; fixed targets get no edges; edges are grouped by target
    t = g.edge_index[1]
    assert np.all(np.diff(t) >= 0)
    assert set(ids[i] for i in t) == {"object0", "object1"}
    assert g.x[ids.index("object0")].tolist() == pytest.approx([0.1, 0.05, 0.1, 0.6, 0.0, 0.45, 0.5])


def test_yaw_is_wrapped_and_frame_transform_applies():
    s = make_scene(np.random.default_rng(1), 0)
    x = node_features(s)
    assert np.all((x[:, 6] >= 0) & (x[:, 6] < 2 * math.pi))
    t = np.eye(4)
    t[:3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]  # +90 deg about z
    t[:3, 3] = [0.1, 0.2, -0.3]
    xt = node_features(s, t)
    assert xt[:, 3] == pytest.approx(-x[:, 4] + 0.1)
    assert xt[:, 4] == pytest.approx(x[:, 3] + 0.2)
    assert xt[:, 5] == pytest.approx(x[:, 5] - 0.3)
    assert np.mod(xt[:, 6] - x[:, 6] - math.pi / 2 + 1e-9, 2 * math.pi) == pytest.approx(1e-9, abs=1e-7)
    # the neighbour rule is rigid-motion invariant, so the graph's edges do not change
    assert np.array_equal(build_graph(s, None, t).edge_index, build_graph(s).edge_index)
    bad = np.eye(4)
    bad[:3, :3] = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]
    with pytest.raises(ModelError, match="rotation about z"):
        node_features(s, bad)


def test_planning_frame_hook():
    assert planning_frame("panda") is None  # identity: scenes are already in the panda base frame
    from grnfactory.robots import get_robot

    t = planning_frame("pr2_right")
    assert t is not None and np.allclose(t, get_robot("pr2_right").scene_to_planning_frame)
    s = make_scene(np.random.default_rng(2), 0)
    assert node_features(s, t)[:, 3:6] == pytest.approx(node_features(s)[:, 3:6] + t[:3, 3])


def _reference_edges(scene: Scene) -> set[tuple[int, int, int]]:
    """A slow, loop-based statement of the documented rule."""
    objs = scene.objects
    out = set()
    for t, o in enumerate(objs):
        if o.fixed:
            continue
        out.add((t, t, EDGE_SELF))
        out.add((scene.index_of(o.frame_id), t, EDGE_SUPPORT))
        for s, n in enumerate(objs):
            if s == t or n.id == "base" or n.id == o.frame_id:
                continue
            d = math.hypot(o.abs_pose.x - n.abs_pose.x, o.abs_pose.y - n.abs_pose.y)
            if d <= (max(o.dimensions[:2]) + max(n.dimensions[:2]) + NEIGHBOUR_K) / 2:
                out.add((s, t, EDGE_PROXIMITY))
    return out


def test_vectorised_edges_match_loop_reference():
    rng = np.random.default_rng(7)
    for i in range(20):
        s = make_scene(rng, i, n_fixed=int(rng.integers(2, 15)), n_movable=int(rng.integers(1, 8)))
        g = build_graph(s)
        got = {(int(a), int(b), int(k)) for (a, b), k in zip(g.edge_index.T, g.edge_kind)}
        assert got == _reference_edges(s)
        assert len(got) == g.n_edges  # no duplicates


def test_support_hierarchy_edges():
    g = build_graph(hand_scene())
    ids = g.object_ids
    e = {(ids[s], ids[t], int(k)) for (s, t), k in zip(g.sup_edge_index.T, g.sup_edge_kind)}
    assert ("object0", "counter0_top", SUP_UP) in e and ("counter0_top", "object0", SUP_DOWN) in e
    assert ("obstacle2", "base", SUP_UP) in e and ("object1", "object1", SUP_SELF) in e
    assert not any(k == SUP_SELF and a.startswith(("counter", "obstacle", "base")) for a, _, k in e)
    assert len(e) == 2 * (len(ids) - 1) + 2


def _types(obstructors=(), undecided_left=False):
    out = []
    for g in GRASP_TYPES:
        if g == "Left" and undecided_left:
            out.append(GraspTypeLabels(g, 4, {"planner_timeout": 4}, 0))
        elif g == "Rear":
            out.append(GraspTypeLabels(g, 4, {"no_ik": 4}, 4))
        elif g == "Front":
            out.append(GraspTypeLabels(g, 4, {"eef_obstructed": 3, "feasible": 1}, 0, obstructors))
        else:
            out.append(GraspTypeLabels(g, 4, {"arm_collision": 4}, 0, obstructors))
    return tuple(out)


def _row(oid, types):
    feas = any(t.feasible for t in types)
    return ObjectAnnotation(
        "scene_1",
        oid,
        "test",
        "panda",
        AnnotationStatus.OK,
        types,
        failing_stage_of(types),
        0.1,
        "x",
        1.0,
        np.zeros((2, 7)) if feas else None,
    )


def test_labels_and_masks():
    s = hand_scene()
    rows = {"object0": _row("object0", _types((("object1", 2), ("obstacle2", 1)), undecided_left=True))}
    g = build_graph(s, rows)
    i0, i1 = s.index_of("object0"), s.index_of("object1")
    assert g.f[i0].tolist() == [1, 0, 1, 0, 0, 0]
    assert g.f_mask[i0].tolist() == [True, True, True, True, True, False]  # Left only timed out: undecided
    assert g.ik[i0].tolist() == [1, 1, 0, 1, 1] and g.ik_mask[i0].all()
    assert not g.f_mask[i1].any() and not g.ik_mask[i1].any()  # object1 has no label row
    src, dst = g.edge_index
    e = np.flatnonzero((src == i1) & (dst == i0))[0]
    assert g.go[e].tolist() == [0.5, 0.5, 0.0, 0.5, 0.0] and g.go_mask[e].all()
    assert not g.go_mask[g.edge_kind == EDGE_SELF].any()
    assert not g.go_mask[dst == i1].any()
    # obstacle2 is no neighbour of object0: its ratio is lost, and the coverage says so
    assert g.go_mass == pytest.approx(3 * (0.5 + 0.25))  # Top, Front, Right name obstructors
    assert g.go_covered == pytest.approx(3 * 0.5)
    # an undecided action masks F_a
    rows = {"object0": _row("object0", tuple(GraspTypeLabels(t, 2, {"planner_timeout": 2}, 0) for t in GRASP_TYPES))}
    g = build_graph(s, rows)
    assert not g.f_mask[i0].any() and g.ik_mask[i0].all()
    # an error row masks everything
    g = build_graph(
        s, {"object0": ObjectAnnotation("scene_1", "object0", "test", "panda", AnnotationStatus.ERROR, error="x")}
    )
    assert not g.f_mask.any() and not g.ik_mask.any() and not g.go_mask.any()


def test_label_for_unknown_object_is_rejected():
    with pytest.raises(DatasetError, match="label row for 'counter0_top', which is not a movable object"):
        build_graph(hand_scene(), {"counter0_top": _row("counter0_top", _types())})


def test_generated_scenes_build_graphs_that_follow_the_rule():
    from grnfactory.generate import generate_scene
    from grnfactory.recipes import load_recipe

    for name, split in (("panda-3d-4", "train"), ("panda-3d-20", "test")):
        recipe = load_recipe(name)
        for i in range(3):
            s = generate_scene(recipe, split, i)
            g = build_graph(s)
            got = {(int(a), int(b), int(k)) for (a, b), k in zip(g.edge_index.T, g.edge_kind)}
            assert got == _reference_edges(s)
            assert int((g.edge_kind == EDGE_SELF).sum()) == len(s.movable)
