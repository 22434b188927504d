"""The ``predict --png`` picture: label placement rule, no obstruction arrows from supports, 3D robot."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from grnfactory.labels import GRASP_TYPES
from grnfactory.view.figure import Label, cause_lines, place_labels, prediction_figure


def _boxes_overlap(a, b) -> bool:
    return not (a[2] <= b[0] or b[2] <= a[0] or a[3] <= b[1] or b[3] <= a[1])


def test_place_labels_never_overlaps_and_drops_by_priority():
    labels = [Label(f"object{k}", (100.0, 100.0), float(k)) for k in range(30)]
    out = place_labels(labels, lambda t: (40.0, 10.0), (0, 0, 400, 400))
    assert [lab.text for lab, _ in out] == [f"object{k}" for k in range(30)]  # input order kept
    boxes = [b for _, b in out if b is not None]
    assert 1 < len(boxes) < 30
    assert all(not _boxes_overlap(a, b) for a, b in itertools.combinations(boxes, 2))
    # the rule keeps the most important labels: whatever is placed comes before whatever is dropped
    placed = [k for k, (_, b) in enumerate(out) if b is not None]
    dropped = [k for k, (_, b) in enumerate(out) if b is None]
    assert max(placed) < min(dropped)
    # nothing leaves the bounds: an anchor in the corner still gets an inside spot or none
    corner = place_labels([Label("x", (1.0, 1.0), 0.0)], lambda t: (40.0, 10.0), (0, 0, 400, 400))
    assert corner[0][1] is not None and corner[0][1][0] >= 0 and corner[0][1][1] >= 0


@pytest.fixture(scope="module")
def crowded():
    """A real panda-3d-20 scene (20 movable boxes) and a prediction in `grnfactory predict`'s format in
    which the support of every object obstructs its side grasps."""
    from grnfactory.generate.sampler import generate_scene
    from grnfactory.recipes import load_recipe

    scene = generate_scene(load_recipe("panda-3d-20"), "test", 0)
    objects = []
    for k, o in enumerate(scene.movable):
        grasps = {}
        for i, g in enumerate(GRASP_TYPES):
            p = (0.15 + 0.17 * ((k + i) % 5)) % 1.0
            obs = [{"id": o.frame_id, "ratio": 0.6}, {"id": scene.movable[(k + 1) % 20].id, "ratio": 0.3}]
            grasps[g] = {
                "p_feasible": p,
                "feasible": p >= 0.5,
                "p_ik": 0.2 if i == 0 else 0.9,
                "obstructors": obs if p < 0.5 else [],
                "cause": None if p >= 0.5 else ("no_ik" if i == 0 else "obstructed"),
            }
        pa = max(e["p_feasible"] for e in grasps.values())
        objects.append({"id": o.id, "p_action": pa, "action_feasible": pa >= 0.5, "grasps": grasps})
    return scene, {"scene_id": scene.scene_id, "robot": "panda", "objects": objects}


def test_prediction_picture_on_a_crowded_scene(crowded, tmp_path):
    import matplotlib.pyplot as plt

    from grnfactory.view.model import arrow_length

    scene, pred = crowded
    fig, info = prediction_figure(scene, pred, title="crowded")
    try:
        fig.canvas.draw()
        r = fig.canvas.get_renderer()
        # every text in the figure that is an object label: pairwise disjoint on the canvas
        label_texts = {lab.text for lab, b in info["labels"] if b is not None}
        assert len(label_texts) >= 5
        boxes = [t.get_window_extent(r) for t in fig.texts if t.get_text() in label_texts]
        assert len(boxes) == len(label_texts)
        for a, b in itertools.combinations(boxes, 2):
            assert not _boxes_overlap((a.x0, a.y0, a.x1, a.y1), (b.x0, b.y0, b.x1, b.y1))
        # arrows: exactly one per movable object and grasp type, each starting next to its own object,
        # so no arrow ever starts at a support (the base sits at the robot's origin)
        assert len(info["arrows"]) == 5 * len(scene.movable)
        for oid, _g, tail in info["arrows"]:
            o = scene.get(oid)
            centre = np.array([o.abs_pose.x, o.abs_pose.y, o.abs_pose.z])
            assert np.linalg.norm(tail - centre) <= arrow_length(o) + np.linalg.norm(o.dimensions) / 2 + 1e-9
        # the base obstructs (it is the support of objects on the floor) but is never shaded or drawn
        focus = info["focus"]
        assert focus is not None and "base" not in info["shaded"]
        assert any("support" in line for line in info["lines"])
        # the robot is in the 3D view: its ~3.5k mesh triangles form one collection
        ax = fig.axes[0]
        assert max(len(c.get_paths()) for c in ax.collections) >= 3000
        fig.savefig(tmp_path / "crowded.png")
    finally:
        plt.close(fig)
    assert (tmp_path / "crowded.png").stat().st_size > 20000


def test_cause_panel_is_truncated_with_a_count(crowded):
    scene, pred = crowded
    lines = cause_lines(scene, pred, 20, None)
    assert len(lines) <= 20
    assert lines[-1].startswith("… ") and "more objects" in lines[-1]
