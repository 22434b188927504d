"""Metrics against a hand-computed case, and the table formats."""

import json

import numpy as np
import pytest

from grnfactory.learn.metrics import compute_metrics, f1_score, format_table, mean_std


def test_f1_by_hand():
    prob = np.array([0.9, 0.6, 0.4, 0.2, 0.7, 0.5])
    label = np.array([1, 0, 1, 0, 1, 1])
    # predicted positive: 0.9, 0.6, 0.7, 0.5 (threshold 0.5 inclusive) -> TP 3 (idx 0, 4, 5), FP 1 (idx 1), FN 1 (idx 2)
    assert f1_score(prob, label) == pytest.approx(2 * 3 / (2 * 3 + 1 + 1))
    mask = np.array([1, 0, 1, 1, 1, 1], bool)  # drop the false positive
    assert f1_score(prob, label, mask) == pytest.approx(6 / 7)
    assert f1_score(np.zeros(3), np.zeros(3)) == 0.0  # zero_division = 0, as torchmetrics


def test_metrics_by_hand():
    f_prob = np.array([[0.9, 0.9, 0.1, 0.8, 0.2, 0.6], [0.2, 0.3, 0.7, 0.1, 0.9, 0.4], [0.8, 0.6, 0.6, 0.6, 0.6, 0.6]])
    f = np.array([[1, 1, 0, 1, 0, 1], [0, 0, 1, 1, 1, 0], [1, 1, 1, 0, 1, 1]], np.float32)
    f_mask = np.ones_like(f, bool)
    f_mask[2, 3] = False  # an undecided Rear: excluded
    go_pred = np.array([[0.1, 0.0, 0.5, 0.2, 0.0], [0.3, 0.0, 0.5, 0.0, 0.0]])
    go = np.array([[0.0, 0.0, 1.0, 0.2, 0.0], [0.1, 0.5, 0.5, 0.0, 0.0]])
    go_mask = np.ones_like(go, bool)
    go_mask[1, 1] = False
    m = compute_metrics(
        {
            "f_prob": f_prob,
            "f": f,
            "f_mask": f_mask,
            "ik_prob": f_prob[:, 1:],
            "ik": f[:, 1:],
            "ik_mask": f_mask[:, 1:],
            "go_pred": go_pred,
            "go": go,
            "go_mask": go_mask,
        }
    )
    assert m["action_f1"] == pytest.approx(1.0)
    # Top: TP 2 FN 0 FP 0 -> 1; Front: TP 2 (rows 1, 2), FN 0, FP 0 -> 1; Rear: row 0 TP, row 1 FN -> 2/3;
    # Right: row 1 TP, row 2 TP -> 1; Left: row 0 TP, row 2 TP -> 1
    per = m["grasp_f1"]
    assert per == pytest.approx({"Top": 1.0, "Front": 1.0, "Rear": 2 / 3, "Right": 1.0, "Left": 1.0})
    vals = np.array([1, 1, 2 / 3, 1, 1])
    assert m["grasp_f1_mean"] == pytest.approx(vals.mean())
    assert m["grasp_f1_std"] == pytest.approx(vals.std(ddof=1))
    assert m["go_mae"] == pytest.approx({"Top": 0.15, "Front": 0.0, "Rear": 0.25, "Right": 0.0, "Left": 0.0})
    assert m["ik_f1_mean"] == pytest.approx(m["grasp_f1_mean"])
    json.dumps(m)


def test_mean_std_is_unbiased():
    assert mean_std([1.0, 2.0, 3.0]) == pytest.approx((2.0, 1.0))


def test_table_formats():
    m = {
        "action_f1": 0.9391,
        "grasp_f1_mean": 0.939,
        "grasp_f1_std": 0.009,
        "objects": 10,
        "ik_f1_mean": 0.995,
        "ik_f1_std": 0.001,
        "go_mae_mean": 0.028,
        "go_mae_std": 0.003,
    }
    base = {"action_f1": 0.8, "grasp_f1_mean": 0.7, "grasp_f1_std": 0.05, "objects": 10}
    text = format_table({"GRN": m, "MLP": base})
    assert "0.939 (± 0.009)" in text and "0.028 (± 0.003)" in text
    md = format_table({"GRN": m, "MLP": base}, markdown=True).splitlines()
    assert md[0].startswith("| Model | Action (F1)")
    assert md[3] == "| MLP | 0.800 | 0.700 (± 0.050) | - | - | - | 10 |"


def test_go_mae_published_form_multiplies_by_kappa_and_zeroes_infeasible_ik():
    f = np.zeros((1, 6), np.float32)
    base = {"f_prob": f, "f": f, "f_mask": np.ones((1, 6), bool)}
    go_pred = np.full((2, 5), 0.4, np.float32)
    go = np.array([[0.5] * 5, [0.2] * 5], np.float32)
    kappa = np.array([[0.5] * 5, [1.0] * 5], np.float32)
    ik = np.array([[0.0] * 5, [1.0] * 5], np.float32)  # edge 0's target has no IK: its ratio counts as 0
    m = compute_metrics(
        {**base, "go_pred": go_pred, "go": go, "go_mask": np.ones((2, 5), bool), "go_kappa": kappa, "go_ik": ik}
    )
    assert m["go_mae_mean"] == pytest.approx((0.1 + 0.2) / 2)
    # published: |0.4·0.5 − 0| = 0.2 and |0.4·1 − 0.2| = 0.2
    assert m["go_mae_published_mean"] == pytest.approx(0.2)
    assert m["go_mae_published_std"] == pytest.approx(0.0)
