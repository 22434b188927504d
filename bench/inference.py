"""GRN inference speed on CPU: one scene with 4 movable + 15 fixed objects (paper Table 2 / Table 6).

Prints, per scene (batch of one, graph construction included, median over scenes):
  total ms and its split: graph construction, IK, GO, AGF — against the MLP baseline measured in
  the same run (the paper's GPU figures: GRN 5.5 ms = graph 3 + IK 0.5 + GO 0.5 + AGF 1.5; MLP 0.6);
and batched throughput (scenes/s, graph construction included), as a ratio to one-at-a-time.
Weights are random unless --checkpoint is given (speed does not depend on them).

    python bench/inference.py [--scenes 200] [--batch 256] [--threads 1] [--checkpoint CKPT]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from grnfactory.learn.checkpoint import load_checkpoint  # noqa: E402
from grnfactory.learn.graph import build_graph  # noqa: E402
from grnfactory.learn.models import GRN, ModelConfig, build_model  # noqa: E402
from grnfactory.learn.store import GraphStore  # noqa: E402
from tests.learn_fixtures import make_scene  # noqa: E402


def scenes(n: int, seed: int = 0) -> list:
    rng = np.random.default_rng(seed)
    return [make_scene(rng, i, n_fixed=15, n_movable=4) for i in range(n)]


@torch.no_grad()
def per_scene(model: torch.nn.Module, items: list) -> dict[str, float]:
    """Median ms per stage for one scene at a time."""
    parts: dict[str, list[float]] = {"graph": [], "ik": [], "go": [], "agf": [], "total": []}
    for s in items:
        t0 = time.perf_counter()
        b = GraphStore.from_graphs([build_graph(s)], "panda").batch([0])
        t1 = time.perf_counter()
        model(b)  # the full forward: what a caller runs
        t2 = time.perf_counter()
        parts["total"].append(t2 - t0)
        if isinstance(model, GRN):  # the modules again, alone, for the split; AGF = the rest
            model.ik(b.x[b.movable_index])
            t3 = time.perf_counter()
            model.go(b.x, b.edge_index)
            t4 = time.perf_counter()
            parts["ik"].append(t3 - t2)
            parts["go"].append(t4 - t3)
            parts["agf"].append(max(0.0, (t2 - t1) - (t4 - t2)))
        parts["graph"].append(t1 - t0)
    return {k: 1000 * statistics.median(v) for k, v in parts.items() if v}


@torch.no_grad()
def batched(model: torch.nn.Module, items: list, batch: int) -> float:
    """Scenes per second, graph construction included."""
    t0 = time.perf_counter()
    for i in range(0, len(items), batch):
        chunk = items[i : i + batch]
        store = GraphStore.from_graphs([build_graph(s) for s in chunk], "panda")
        model(store.batch(np.arange(len(chunk))))
    return len(items) / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=200)
    ap.add_argument("--batch", type=int, default=256)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--checkpoint", type=Path, default=None)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    grn = load_checkpoint(args.checkpoint)[0] if args.checkpoint else build_model(ModelConfig()).eval()
    mlp = build_model(ModelConfig(model="mlp")).eval()
    items = scenes(args.scenes)
    big = scenes(max(args.batch * 4, 1024), seed=1)
    per_scene(grn, items[:10])  # warm-up
    per_scene(mlp, items[:10])
    g = per_scene(grn, items)
    m = per_scene(mlp, items)
    n_edges = statistics.mean(build_graph(s).n_edges for s in items[:50])
    print(
        f"CPU, {args.threads} thread(s), load average {os.getloadavg()[0]:.1f}, torch {torch.__version__}; {args.scenes} scenes of 4 movable + 15 fixed objects "
        f"(+ base), {n_edges:.1f} GRN edges per scene on average"
    )
    print(
        f"GRN per scene: {g['total']:.2f} ms  (graph {g['graph']:.2f}, IK {g['ik']:.2f}, GO {g['go']:.2f}, AGF {g['agf']:.2f})"
        "   [paper, GPU: 5.5 ms = 3 + 0.5 + 0.5 + 1.5]"
    )
    print(f"MLP per scene: {m['total']:.2f} ms (graph construction included)   [paper: 0.6 ms]")
    print(f"GRN / MLP per-scene time ratio: {g['total'] / m['total']:.1f}x")
    sps = batched(grn, big, args.batch)
    print(
        f"GRN batched ({args.batch} scenes/batch, graph construction included): {sps:.0f} scenes/s = "
        f"{1000 / sps:.3f} ms/scene, {g['total'] * sps / 1000:.1f}x the one-at-a-time throughput"
    )


if __name__ == "__main__":
    main()
