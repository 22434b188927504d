"""GRN inference speed on CPU: scenes of 4 movable + 15 fixed objects (paper Table 2 / Table 6).

Measures, in one run and interleaved (so machine load hits every variant alike):

- **reference**: ``build_graph`` per scene + ``GraphStore`` + the PyG GRN (the training path);
- **fast**: :func:`grnfactory.learn.fast.scene_graphs` + :class:`~grnfactory.learn.fast.FastGRN`
  (what ``predict`` and :class:`~grnfactory.learn.fast.Predictor` run);
- **MLP** baseline (fast graph construction + the MLP), the paper's 0.6 ms reference point;

one scene at a time (median ms, graph construction included) and batched (scenes/s, graph
construction included), plus the max abs difference fast vs reference on every output, the
model's multiply-add count per scene and a raw single-thread sgemm probe (GFLOP/s), which bounds
what any exact float32 implementation can reach on this machine.

    python bench/inference.py [--scenes 200] [--batch 256] [--threads 1] [--checkpoint NAME_OR_PATH]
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
from grnfactory.learn.fast import FastGRN, scene_graphs  # noqa: E402
from grnfactory.learn.graph import build_graph  # noqa: E402
from grnfactory.learn.models import ModelConfig, build_model  # noqa: E402
from grnfactory.learn.store import GraphStore  # noqa: E402
from tests.learn_fixtures import make_scene  # noqa: E402


def scenes(n: int, seed: int = 0) -> list:
    rng = np.random.default_rng(seed)
    return [make_scene(rng, i, n_fixed=15, n_movable=4) for i in range(n)]


def reference(model: torch.nn.Module, chunk: list) -> tuple:
    b = GraphStore.from_graphs([build_graph(s) for s in chunk], "panda").batch(np.arange(len(chunk)))
    return model(b)


def mlp_fast(mlp: torch.nn.Module, chunk: list) -> torch.Tensor:
    g = scene_graphs(chunk)
    return mlp.mlp(torch.from_numpy(g.x[g.movable_index]))


def flops_per_scene(items: list) -> float:
    """Multiply-adds ×2 of one GRN forward (default sizes), averaged over ``items``."""
    gs = [build_graph(s) for s in items]
    n = np.mean([g.n_nodes for g in gs])
    e = np.mean([g.n_edges for g in gs])
    blk = np.mean([(g.edge_kind != 0).sum() for g in gs])
    t = np.mean([g.movable.sum() for g in gs])
    u = np.mean([len(set(g.edge_index[0])) for g in gs])
    ik = t * (7 * 512 + 2 * 512 * 512 + 512 * 5)
    go = blk * (2 * 512 * 512 + 512 * 5) + (t + u) * 7 * 512
    agf = n * 7 * 256 + e * 7 * 256 + u * 256 * 1024 + t * 256 * 1024 + e * 256 * 1024
    agf += t * 4 * 512 * 256 + t * (1024 * 256 + 256 * 6)
    return float(2 * (ik + go + agf))


def sgemm_gflops() -> float:
    a, b = torch.randn(1024, 512), torch.randn(512, 1024)
    for _ in range(3):
        a @ b
    t0, n = time.perf_counter(), 0
    while time.perf_counter() - t0 < 1.0:
        a @ b
        n += 1
    return 2 * 1024 * 512 * 1024 * n / (time.perf_counter() - t0) / 1e9


@torch.inference_mode()
def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=200)
    ap.add_argument("--batch", type=int, default=256)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--checkpoint", default=None, help="file or shipped model name (default: random weights)")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    grn = load_checkpoint(args.checkpoint)[0] if args.checkpoint else build_model(ModelConfig()).eval()
    mlp = build_model(ModelConfig(model="mlp")).eval()
    fast = FastGRN(grn)
    items = scenes(args.scenes)
    big = scenes(max(args.batch * 4, 1024), seed=1)

    # equivalence on every bench scene (batched) — the test does it on real scenes too
    ref = reference(grn, big[: args.batch])
    f, ik, go = fast(scene_graphs(big[: args.batch]))
    diff = max(float((a - r).abs().max()) for a, r in ((f, ref.f), (ik, ref.ik), (go, ref.go)))

    one: dict[str, list[float]] = {"reference": [], "fast": [], "mlp": []}
    runs = {
        "reference": lambda c: reference(grn, c),
        "fast": lambda c: fast(scene_graphs(c)),
        "mlp": lambda c: mlp_fast(mlp, c),
    }
    for s in items[:10]:  # warm-up
        for fn in runs.values():
            fn([s])
    for s in items:
        for k, fn in runs.items():
            t0 = time.perf_counter()
            fn([s])
            one[k].append(time.perf_counter() - t0)
    ms = {k: 1000 * statistics.median(v) for k, v in one.items()}
    sps: dict[str, float] = {}
    for k, fn in runs.items():
        t0 = time.perf_counter()
        for i in range(0, len(big), args.batch):
            fn(big[i : i + args.batch])
        sps[k] = len(big) / (time.perf_counter() - t0)
    gflop = flops_per_scene(items[:50]) / 1e9
    peak = sgemm_gflops()
    print(
        f"CPU, {args.threads} thread(s), load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores, "
        f"torch {torch.__version__}; {args.scenes} scenes of 4 movable + 15 fixed objects (+ base)"
    )
    print(f"max abs difference fast vs reference (F, IK logits, GO ratios; {args.batch} scenes): {diff:.2e}")
    print(f"GRN work per scene: {1000 * gflop:.1f} MFLOP; single-thread sgemm probe now: {peak:.0f} GFLOP/s")
    print("one scene at a time, graph construction included (median):")
    for k in runs:
        print(f"  {k:<10} {ms[k]:6.3f} ms")
    print(
        f"  fast vs reference: {ms['reference'] / ms['fast']:.2f}x faster; GRN fast / MLP: {ms['fast'] / ms['mlp']:.1f}x"
    )
    print(f"batched ({args.batch} scenes per call, graph construction included):")
    for k in runs:
        print(f"  {k:<10} {sps[k]:8.0f} scenes/s  ({1000 / sps[k]:.3f} ms/scene)")
    print(
        f"  fast vs reference: {sps['fast'] / sps['reference']:.2f}x; fast reaches "
        f"{gflop * sps['fast']:.0f} GFLOP/s = {100 * gflop * sps['fast'] / peak:.0f}% of the sgemm probe; "
        f"3000 scenes/s would need {3000 * gflop:.0f} GFLOP/s"
    )


if __name__ == "__main__":
    main()
