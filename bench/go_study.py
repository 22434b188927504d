"""GO-stage-only study: the GO module trained alone with several activations / inputs / learning
rates on the same data and seed, scored on held-out scenes (docs/results-panda-3d-4.md, GO section).

    python bench/go_study.py DATASET [--val 272] [--out out/go_study] VARIANT...

VARIANT = ``output:lr:epochs[:features]``, e.g. ``hardtanh_st:1e-3:25:raw sigmoid:1e-3:25:relative``.
The last ``--val`` labelled scenes of the train split are held out. Prints one JSON line per variant:
validation GO MAE (mean, std, per type), train GO MAE, the validation curve, and for the held-out
pairs the share of outputs with z ≤ 0 among positive targets (where a plain HardTanh has no gradient).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from grnfactory.learn.evaluate import evaluate  # noqa: E402
from grnfactory.learn.models import GRN, ModelConfig  # noqa: E402
from grnfactory.learn.store import GraphStore, load_store  # noqa: E402
from grnfactory.learn.train import TrainConfig, Trainer  # noqa: E402


def dead_share(model: GRN, val: GraphStore) -> float:
    keep = val.blocking_pairs()
    src, tgt = val.edge_index[:, keep]
    y, m = val.go[keep], val.go_mask[keep]
    with torch.no_grad():
        z = model.go.logits(torch.from_numpy(val.x[tgt]), torch.from_numpy(val.x[src])).numpy()
    pos = m & (y > 0)
    return float((z <= 0)[pos].mean())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset", type=Path)
    ap.add_argument("variants", nargs="+")
    ap.add_argument("--val", type=int, default=272)
    ap.add_argument("--out", type=Path, default=Path("out/go_study"))
    args = ap.parse_args()
    torch.set_num_threads(1)
    s = load_store(args.dataset, "panda", "train", progress=False)
    n = s.n_scenes
    train, val = s.subset(np.arange(0, n - args.val)), s.subset(np.arange(n - args.val, n))
    for v in args.variants:
        output, lr, ep, *rest = v.split(":")
        feats = rest[0] if rest else "raw"
        cfg = TrainConfig(model=ModelConfig(go_output=output, go_features=feats), stages=("go",), seed=0)
        cfg = cfg.with_overrides(int(ep), None, float(lr))
        t0 = time.time()
        tr = Trainer(cfg, train, val, args.out / v.replace(":", "-"), progress=False, log=lambda m: None)
        tr.run()
        mv = evaluate(tr.model, val)
        mt = evaluate(tr.model, train.subset(np.arange(min(args.val, train.n_scenes))))
        rec = {
            "variant": v,
            "val_go_mae": mv["go_mae_mean"],
            "val_go_mae_std": mv["go_mae_std"],
            "per_type": mv["go_mae"],
            "train_go_mae": mt["go_mae_mean"],
            "dead_share_positive": dead_share(tr.model, val),  # type: ignore[arg-type]
            "val_curve": [round(h["val_score"], 4) for h in tr.history],
            "seconds": round(time.time() - t0),
        }
        print(json.dumps(rec), flush=True)


if __name__ == "__main__":
    main()
