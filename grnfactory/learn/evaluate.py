"""Run a model over a GraphStore and score it (metrics.compute_metrics)."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from torch import nn

from grnfactory.learn.graph import EDGE_SELF
from grnfactory.learn.metrics import compute_metrics
from grnfactory.learn.models import GRN
from grnfactory.learn.store import GraphStore
from grnfactory.progress import tqdm


@torch.no_grad()
def predict_store(
    model: nn.Module,
    store: GraphStore,
    batch_size: int = 256,
    mode: str = "predict",
    device: str = "cpu",
    progress: bool = False,
) -> dict[str, np.ndarray]:
    """Concatenated probabilities and labels over every scene of ``store``, in store order.

    Keys: f_prob, f, f_mask [T,6]; for GRN in predict mode also ik_prob, ik, ik_mask [T,5] and
    go_pred, go, go_mask, go_kappa (predicted κ of the edge's target), go_ik (its IK label) [E_blocking,5].
    """
    model.eval()
    parts: dict[str, list[np.ndarray]] = {}

    def add(k: str, v: torch.Tensor) -> None:
        parts.setdefault(k, []).append(v.detach().cpu().numpy())

    starts = range(0, store.n_scenes, batch_size)
    for s in tqdm(starts, desc="evaluate", unit="batch", disable=not progress, leave=False):
        b = store.batch(np.arange(s, min(s + batch_size, store.n_scenes))).to(device)
        out = model(b, mode=mode) if isinstance(model, GRN) else model(b)
        mi = b.movable_index
        add("f_prob", torch.sigmoid(out.f))
        add("f", b.f[mi])
        add("f_mask", b.f_mask[mi])
        if out.ik is not None:
            add("ik_prob", torch.sigmoid(out.ik))
            add("ik", b.ik[mi])
            add("ik_mask", b.ik_mask[mi])
        if out.go is not None:
            blocking = b.edge_kind != EDGE_SELF
            add("go_pred", out.go[blocking])
            add("go", b.go[blocking])
            add("go_mask", b.go_mask[blocking])
            if out.ik is not None:  # the target's predicted κ and IK label, for the published GO MAE
                row = torch.full((b.x.shape[0],), -1, dtype=torch.long, device=b.x.device)
                row[mi] = torch.arange(mi.numel(), device=b.x.device)
                tgt = b.edge_index[1][blocking]
                add("go_kappa", torch.sigmoid(out.ik)[row[tgt]])
                add("go_ik", b.ik[tgt])
    return {k: np.concatenate(v) for k, v in parts.items()}


def evaluate(
    model: nn.Module,
    store: GraphStore,
    batch_size: int = 256,
    mode: str = "predict",
    device: str = "cpu",
    progress: bool = False,
) -> dict[str, Any]:
    """Paper-style metrics of ``model`` on ``store``."""
    return compute_metrics(predict_store(model, store, batch_size, mode, device, progress))
