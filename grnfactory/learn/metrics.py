"""Test metrics as in the paper's Tables 1 and 3 (formats.md §5), computed on predictions
concatenated over the whole evaluated set, masked entries excluded, threshold 0.5 on probabilities.

- Action F1; Grasp F1 = mean ± **unbiased** std over the 5 grasp-type F1 scores (torch.std style);
- IK F1 per type, mean ± std; GO MAE per type over labelled blocking edges, mean ± std;
- ``feasibility_f1``: F1 of all 6 F outputs flattened (the published checkpoint monitor).
- ``go_mae_published``: the published code's GO MAE, on GO × σ(IK of the target) against the ratio
  zeroed where the target's IK label is infeasible (ours, ``go_mae``, is the raw GO output against
  every ratio). Both are reported, as they measure different things: theirs scores 0 on every pair
  whose IK the model gets right as infeasible.

F1 = 2·TP / (2·TP + FP + FN); 0 when there is no positive label and no positive prediction
(torchmetrics' ``zero_division=0``, so numbers compare with the published code).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from grnfactory.labels import GRASP_TYPES

THRESHOLD = 0.5


def f1_score(prob: np.ndarray, label: np.ndarray, mask: np.ndarray | None = None) -> float:
    """Binary F1 of ``prob >= 0.5`` against ``label`` over the entries where ``mask`` is True."""
    p = np.asarray(prob) >= THRESHOLD
    y = np.asarray(label) >= 0.5
    if mask is not None:
        m = np.asarray(mask, dtype=bool)
        p, y = p[m], y[m]
    tp = int(np.sum(p & y))
    fp = int(np.sum(p & ~y))
    fn = int(np.sum(~p & y))
    denom = 2 * tp + fp + fn
    return 0.0 if denom == 0 else 2.0 * tp / denom


def mean_std(values: list[float]) -> tuple[float, float]:
    """Mean and unbiased (n−1) standard deviation."""
    a = np.asarray(values, dtype=np.float64)
    return float(a.mean()), float(a.std(ddof=1)) if a.size > 1 else 0.0


def compute_metrics(pred: dict[str, np.ndarray]) -> dict[str, Any]:
    """Metrics of concatenated predictions.

    ``pred`` keys: ``f_prob, f, f_mask`` [T,6]; optionally ``ik_prob, ik, ik_mask`` [T,5] and
    ``go_pred, go, go_mask`` [E,5] (blocking edges). Returns a JSON-able dict.
    """
    fp, fy, fm = pred["f_prob"], pred["f"], pred["f_mask"]
    types = {g: f1_score(fp[:, 1 + i], fy[:, 1 + i], fm[:, 1 + i]) for i, g in enumerate(GRASP_TYPES)}
    g_mean, g_std = mean_std(list(types.values()))
    out: dict[str, Any] = {
        "objects": int(fp.shape[0]),
        "action_f1": f1_score(fp[:, 0], fy[:, 0], fm[:, 0]),
        "grasp_f1_mean": g_mean,
        "grasp_f1_std": g_std,
        "grasp_f1": types,
        "feasibility_f1": f1_score(fp, fy, fm),
        "action_positive_rate": float(fy[:, 0][fm[:, 0]].mean()) if fm[:, 0].any() else None,
    }
    if pred.get("ik_prob") is not None:
        ik = {
            g: f1_score(pred["ik_prob"][:, i], pred["ik"][:, i], pred["ik_mask"][:, i])
            for i, g in enumerate(GRASP_TYPES)
        }
        out["ik_f1"] = ik
        out["ik_f1_mean"], out["ik_f1_std"] = mean_std(list(ik.values()))
    if pred.get("go_pred") is not None:
        err = np.abs(pred["go_pred"] - pred["go"])
        m = pred["go_mask"]
        go = {g: float(err[m[:, i], i].mean()) if m[:, i].any() else float("nan") for i, g in enumerate(GRASP_TYPES)}
        out["go_mae"] = go
        out["go_mae_mean"], out["go_mae_std"] = mean_std(list(go.values()))
        if pred.get("go_kappa") is not None:
            err_p = np.abs(pred["go_pred"] * pred["go_kappa"] - pred["go"] * (pred["go_ik"] >= 0.5))
            pub = {
                g: float(err_p[m[:, i], i].mean()) if m[:, i].any() else float("nan") for i, g in enumerate(GRASP_TYPES)
            }
            out["go_mae_published"] = pub
            out["go_mae_published_mean"], out["go_mae_published_std"] = mean_std(list(pub.values()))
    return out


def json_safe(obj: Any) -> Any:
    """``obj`` with every non-finite float replaced by None (recursively through dicts, lists, tuples)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    return obj


def _pm(mean: float | None, std: float | None) -> str:
    if mean is None:
        return "-"
    return f"{mean:.3f} (± {std:.3f})"


def table_rows(results: dict[str, dict[str, Any]]) -> tuple[list[str], list[list[str]]]:
    """Header and rows of the paper-style table, one row per named result."""
    header = ["Model", "Action (F1) ↑", "Grasp (F1) ↑", "IK (F1) ↑", "GO (MAE) ↓", "GO (MAE, pub.) ↓", "objects"]
    rows = []
    for name, m in results.items():
        rows.append(
            [
                name,
                f"{m['action_f1']:.3f}",
                _pm(m["grasp_f1_mean"], m["grasp_f1_std"]),
                _pm(m.get("ik_f1_mean"), m.get("ik_f1_std")),
                _pm(m.get("go_mae_mean"), m.get("go_mae_std")),
                _pm(m.get("go_mae_published_mean"), m.get("go_mae_published_std")),
                str(m["objects"]),
            ]
        )
    return header, rows


def format_table(results: dict[str, dict[str, Any]], markdown: bool = False) -> str:
    header, rows = table_rows(results)
    if markdown:
        lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
        lines += ["| " + " | ".join(r) + " |" for r in rows]
        return "\n".join(lines) + "\n"
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(header)]
    fmt = "  ".join(f"{{:<{w}}}" for w in widths)
    return (
        "\n".join([fmt.format(*header), fmt.format(*("-" * w for w in widths))] + [fmt.format(*r) for r in rows]) + "\n"
    )
