"""Stage 4's complete search runs lazily: a type that stops planning never pays for it."""

from __future__ import annotations

import pytest

from grnfactory.annotate import ObjectAnnotator, default_params, task_rng
from grnfactory.labels import Outcome


@pytest.fixture(scope="module")
def panda():
    from grnfactory.robots import get_robot

    return get_robot("panda")


def _spied(panda, scene):
    """An annotator whose follower, complete search and planning are recorded (real components)."""
    ann = ObjectAnnotator(panda, scene, default_params("panda"))
    events: list[tuple[str, str]] = []  # (grasp type, "search" | "feasible"), in pipeline order
    held: dict = {}
    follow, search, plan_c = ann._follow, ann.straight.search, ann._plan_candidate

    def spy_follow(obj, rng, times, **kw):
        held["cands"] = follow(obj, rng, times, **kw)
        return held["cands"]

    def spy_search(obj, grasp, pregrasp, seeds=()):
        c = next(c for c in held["cands"] if c.pose is grasp)
        events.append((c.grasp_type, "search"))
        return search(obj, grasp, pregrasp, seeds)

    def spy_plan(c, *a):
        out = plan_c(c, *a)
        if out[0] is Outcome.FEASIBLE:
            events.append((c.grasp_type, "feasible"))
        return out

    ann._follow, ann.straight.search, ann._plan_candidate = spy_follow, spy_search, spy_plan
    return ann, events, held


def test_no_complete_search_after_the_type_stopped_planning(panda):
    # panda-3d-4 test scenes 33-35: feasible types with later candidates the follower gave up on
    # (the eager pipeline searched them and wrote `approach` / `lift`, which no label needs)
    from grnfactory.generate import generate_scene
    from grnfactory.recipes import load_recipe

    lazy = 0
    for idx in (33, 34, 35):
        scene = generate_scene(load_recipe("panda-3d-4"), "test", idx)
        ann, events, held = _spied(panda, scene)
        for o in scene.movable:
            events.clear()
            a = ann.annotate(o.id, task_rng("panda", scene.split, scene.scene_id, o.id))
            for g in {g for g, e in events if e == "feasible"}:
                first = events.index((g, "feasible"))
                assert (g, "search") not in events[first + 1 :]
            for c in held["cands"]:
                if c.outcome is Outcome.NOT_PLANNED:
                    t = a.type_labels(c.grasp_type)
                    assert t.feasible or t.undecided  # never in a type without a decision
                    # passed stages 1-3; stage 4 was left undecided: no search, and the follower
                    # never ran for it (it runs when the type reaches a candidate)
                    assert c.straight is None
                    if not c.followed:
                        assert not c.approach
                        lazy += 1
    assert lazy > 0  # the eager pipeline followed and searched (and labelled) every one of these
