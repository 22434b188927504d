"""Label records: derived labels, validation, and the Parquet round trip."""

import numpy as np
import pyarrow.parquet as pq
import pytest

from grnfactory.dataset.labels_io import LABELS_SCHEMA, read_label_shard, write_label_shard
from grnfactory.errors import DatasetError
from grnfactory.labels import (
    GRASP_TYPES,
    AnnotationStatus,
    GraspTypeLabels,
    ObjectAnnotation,
    failing_stage_of,
)


def _types(feasible_top: bool) -> tuple[GraspTypeLabels, ...]:
    out = []
    for g in GRASP_TYPES:
        if g == "Top" and feasible_top:
            out.append(
                GraspTypeLabels(
                    g, 4, {"feasible": 1, "not_planned": 1, "eef_obstructed": 2}, 0, (("shelf0_board1", 2),)
                )
            )
        elif g == "Rear":
            out.append(GraspTypeLabels(g, 3, {"no_ik": 3}, 3))
        else:
            out.append(GraspTypeLabels(g, 2, {"arm_collision": 1, "motion_planning": 1}, 0, (("object2", 1),)))
    return tuple(out)


def _annotation(feasible: bool) -> ObjectAnnotation:
    types = _types(feasible)
    return ObjectAnnotation(
        scene_id="scene_3",
        object_id="object1",
        split="train",
        robot="panda",
        status=AnnotationStatus.OK,
        types=types,
        failing_stage=failing_stage_of(types),
        planning_time_s=0.12,
        planner="bitrrt",
        planner_budget_s=1.0,
        trajectory=np.zeros((5, 7)) if feasible else None,
        trajectory_grasp_type="Top" if feasible else None,
        trajectory_grasp_index=0 if feasible else None,
        stage_times_s={"ik": 0.01},
    )


def test_derived_labels():
    a = _annotation(True)
    assert a.action_feasible and a.failing_stage == "none"
    assert a.feasible_vector().tolist() == [1, 1, 0, 0, 0, 0]
    assert a.ik_vector().tolist() == [1, 1, 0, 1, 1]
    assert a.type_labels("Top").obstruction_ratio("shelf0_board1") == 0.5
    b = _annotation(False)
    assert not b.action_feasible and b.failing_stage == "motion_planning"


def test_timeout_only_is_undecided():
    types = tuple(GraspTypeLabels(g, 2, {"planner_timeout": 1, "no_ik": 1}, 1) for g in GRASP_TYPES)
    assert failing_stage_of(types) == "undecided"
    assert all(t.undecided and not t.feasible for t in types)


def test_round_trip(tmp_path):
    rows = [
        _annotation(True),
        _annotation(False),
        ObjectAnnotation("scene_4", "object0", "train", "panda", AnnotationStatus.ERROR, error="boom"),
    ]
    entry = write_label_shard(tmp_path / "l.parquet", rows)
    assert entry["rows"] == 3
    back = read_label_shard(tmp_path / "l.parquet")
    assert [r.object_id for r in back] == ["object1", "object1", "object0"]
    assert back[0].types == rows[0].types
    np.testing.assert_array_equal(back[0].trajectory, rows[0].trajectory)
    assert back[2].status is AnnotationStatus.ERROR and back[2].error == "boom"
    assert pq.read_schema(tmp_path / "l.parquet").metadata[b"grnfactory.schema_version"] == b"2"


def test_counts_must_sum():
    bad = GraspTypeLabels("Top", 3, {"no_ik": 1}, 1)
    with pytest.raises(DatasetError, match="do not sum"):
        bad.validate()


def test_corrupt_shard_named(tmp_path):
    p = tmp_path / "l.parquet"
    write_label_shard(p, [_annotation(True)])
    p.write_bytes(p.read_bytes()[:100])
    with pytest.raises(DatasetError, match="l.parquet: corrupt or truncated"):
        read_label_shard(p)


def test_inconsistent_derived_column_rejected(tmp_path):
    import pyarrow as pa

    p = tmp_path / "l.parquet"
    write_label_shard(p, [_annotation(True)])
    t = pq.read_table(p)
    t = t.set_column(t.schema.get_field_index("Top_feasible"), "Top_feasible", pa.array([False]))
    pq.write_table(t.replace_schema_metadata(LABELS_SCHEMA.metadata), p)
    with pytest.raises(DatasetError, match="Top_feasible disagrees"):
        read_label_shard(p)
