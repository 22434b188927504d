"""failing_stage vs undecided: the rule of grnfactory.labels.failing_stage_of and validate()."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from grnfactory.errors import DatasetError
from grnfactory.labels import (
    GRASP_TYPES,
    AnnotationStatus,
    GraspTypeLabels,
    ObjectAnnotation,
    Outcome,
    failing_stage_of,
)


def T(g: str, **outcomes: int) -> GraspTypeLabels:
    n = sum(outcomes.values())
    return GraspTypeLabels(g, n, dict(outcomes), no_ik_count=outcomes.get("no_ik", 0))


def types(*per_type: dict[str, int]) -> tuple[GraspTypeLabels, ...]:
    return tuple(T(g, **o) for g, o in zip(GRASP_TYPES, per_type))


def row(ts: tuple[GraspTypeLabels, ...], stage: str | None = None) -> ObjectAnnotation:
    feasible = any(t.feasible for t in ts)
    return ObjectAnnotation(
        "s",
        "object0",
        "train",
        "panda",
        AnnotationStatus.OK,
        ts,
        failing_stage=failing_stage_of(ts) if stage is None else stage,
        trajectory=np.zeros((2, 7)) if feasible else None,
    )


LIFT_AND_TIMEOUT = types(
    {"lift": 2, "no_ik": 1}, {"planner_timeout": 1}, {"no_ik": 3}, {"eef_obstructed": 2}, {"no_ik": 1}
)
LIFT_AND_CAPPED = types({"lift": 1}, {"planner_timeout": 2, "not_planned": 4}, {"no_ik": 3}, {"no_ik": 1}, {"no_ik": 1})
DECIDED = types({"lift": 1, "motion_planning": 1}, {"approach": 2}, {"no_ik": 3}, {"arm_collision": 1}, {"no_ik": 1})
FEASIBLE_AND_TIMEOUT = types(
    {"feasible": 1, "not_planned": 3}, {"planner_timeout": 1}, {"lift": 1}, {"no_ik": 1}, {"no_ik": 1}
)


def test_a_timeout_beats_a_decided_lift():
    assert failing_stage_of(LIFT_AND_TIMEOUT) == "undecided"
    assert failing_stage_of(LIFT_AND_CAPPED) == "undecided"
    for ts in (LIFT_AND_TIMEOUT, LIFT_AND_CAPPED):
        r = row(ts)
        r.validate()
        assert r.action_undecided and not r.action_feasible


def test_decided_actions_take_the_furthest_stage_and_feasible_wins():
    assert failing_stage_of(DECIDED) == "lift"
    assert (
        failing_stage_of(
            types({"no_ik": 2}, {"approach": 1}, {"arm_collision": 1}, {"no_ik": 1}, {"eef_obstructed": 1})
        )
        == "approach"
    )
    assert (
        failing_stage_of(types({"no_ik": 2}, {"eef_obstructed": 1}, {"no_ik": 1}, {"no_ik": 1}, {"no_ik": 1})) == "ik"
    )
    assert failing_stage_of(FEASIBLE_AND_TIMEOUT) == "none"
    row(DECIDED).validate()
    r = row(FEASIBLE_AND_TIMEOUT)
    r.validate()
    assert not r.action_undecided


@pytest.mark.parametrize(
    "ts,stage", [(LIFT_AND_TIMEOUT, "lift"), (LIFT_AND_CAPPED, "motion_planning"), (DECIDED, "undecided")]
)
def test_validate_rejects_inconsistent_undecided_rows(ts, stage):
    with pytest.raises(DatasetError, match="inconsistent with action_undecided"):
        row(ts, stage).validate()


def test_not_planned_without_a_feasible_or_timed_out_candidate_is_rejected():
    ts = types({"lift": 1, "not_planned": 2}, {"no_ik": 1}, {"no_ik": 1}, {"no_ik": 1}, {"no_ik": 1})
    with pytest.raises(DatasetError, match="neither feasible nor undecided"):
        row(ts).validate()
    ok = replace(ts[0], outcomes={"planner_timeout": 1, "not_planned": 2})
    row((ok,) + ts[1:]).validate()


def test_a_planner_error_is_undecided_and_named_in_the_row(monkeypatch):
    # Forces every planning query to end in PlanStatus.ERROR (as OMPL can) to test its mapping.
    import _annot_scenes as S

    import grnfactory.annotate.pipeline as pipeline
    from grnfactory.annotate import ObjectAnnotator, default_params, task_rng
    from grnfactory.planning import PlanResult, PlanStatus
    from grnfactory.robots import get_robot

    def erring_plan(start, goal, lower, upper, *args, **kwargs):
        return PlanResult(PlanStatus.ERROR, None, 0.0, 1.0, 0, "bitrrt", 0, "backend failed")

    monkeypatch.setattr(pipeline, "plan", erring_plan)
    robot, scene = get_robot("panda"), S.free_object()
    a = ObjectAnnotator(robot, scene, default_params("panda")).annotate(
        "object0", task_rng("panda", "test", scene.scene_id, "object0")
    )
    a.validate()
    assert a.status is AnnotationStatus.OK and not a.action_feasible and a.failing_stage == "undecided"
    assert sum(t.count(Outcome.PLANNER_TIMEOUT) for t in a.types) >= 1
    assert a.error is not None and "planner ERROR" in a.error and "backend failed" in a.error


@pytest.mark.parametrize("undecided", ["approach_undecided", "lift_undecided"])
def test_an_undecided_straight_motion_stays_out_of_the_infeasible_counts(undecided, tmp_path):
    """approach_undecided / lift_undecided are treated exactly like planner_timeout: the type and
    the action are undecided (never infeasible) for labels, statistics and training masks."""
    from grnfactory.dataset.labels_io import read_label_shard, write_label_shard
    from grnfactory.toolkit.stats import LabelStats

    ts = types({undecided: 1, "approach": 1}, {"no_ik": 2}, {"lift": 1}, {"eef_obstructed": 1}, {"no_ik": 1})
    assert ts[0].undecided and not ts[0].feasible
    assert not ts[2].undecided  # a proven lift stays decided
    assert failing_stage_of(ts) == "undecided"
    r = row(ts)
    r.validate()
    assert r.action_undecided and not r.action_feasible
    with pytest.raises(DatasetError, match="inconsistent with action_undecided"):
        row(ts, "lift").validate()
    write_label_shard(tmp_path / "l.parquet", [r])
    back = read_label_shard(tmp_path / "l.parquet")[0]
    assert back.action_undecided and back.types == r.types
    st = LabelStats()
    st.add(back, None)
    assert st.action["undecided"] == 1 and st.action["infeasible"] == 0
    assert st.types["Top"]["undecided"] == 1 and st.types["Top"]["infeasible"] == 0
    # not_planned may follow an undecided candidate (the type is undecided, not infeasible)
    row(types({undecided: 1, "not_planned": 2}, {"no_ik": 1}, {"no_ik": 1}, {"no_ik": 1}, {"no_ik": 1})).validate()
