"""Training, as in the paper §4.5 (formats.md §5), with CPU-sized defaults.

GRN stages, in order (each selectable):

====== ======================================== =================================== ==============
stage  trains                                   loss                                monitor (val)
====== ======================================== =================================== ==============
ik     IK module on movable-object rows         BCE-with-logits on IK (masked)      IK F1 mean ↑
go     GO module on the GO pairs (blocking       MSE on ρ (masked)                   GO MAE mean ↓
       edges: support + proximity)
agf    AGF module, IK/GO edge features from      BCE on F (masked)                   F1 (6 flat) ↑
       the labels (``mode="gt"``)
joint  everything, predicted features            L_F + L_IK + η·L_GO, η = 10         F1 (6 flat) ↑
====== ======================================== =================================== ==============

Baselines (mlp, fgcn, fgat) have the one stage ``f`` (BCE on F). Adam, no weight decay, no
scheduler. Augmentation (every epoch, every batch, train split only): each non-base node gets a
random number of quarter turns (:mod:`~grnfactory.learn.augment`), labels permuted to match. The
best epoch on the validation split is kept per stage (the last one when there is no validation set).
Everything random derives from ``seed``: the same seed, data and thread count give the same weights.
"""

from __future__ import annotations

import copy
import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor, nn

from grnfactory.errors import ModelError
from grnfactory.learn.augment import random_turns, turn_grasp_labels, turn_nodes
from grnfactory.learn.checkpoint import load_weights, read_checkpoint, save_checkpoint
from grnfactory.learn.evaluate import evaluate
from grnfactory.learn.metrics import json_safe
from grnfactory.learn.models import GRN, ModelConfig, build_model
from grnfactory.learn.store import GraphBatch, GraphStore
from grnfactory.progress import tqdm

GRN_STAGES: tuple[str, ...] = ("ik", "go", "agf", "joint")
BASELINE_STAGES: tuple[str, ...] = ("f",)


def model_stages(cfg: ModelConfig) -> tuple[str, ...]:
    """The training stages of a model, in order: a GRN ablation without IK (GO) has no ik (go) stage."""
    if cfg.model != "grn":
        return BASELINE_STAGES
    return tuple(s for s in GRN_STAGES if (s != "ik" or cfg.use_ik) and (s != "go" or cfg.use_go))


@dataclass(frozen=True)
class StageSpec:
    """epochs; batch_size (rows for ik/go, scenes for agf/joint/f); lr (Adam)."""

    epochs: int
    batch_size: int
    lr: float


#: Defaults sized for ~5 000 scenes on 2 CPU cores in about 25 minutes (README). The paper used
#: 100 epochs per stage, batch 8192 rows (ik/go, lr 1e-3) and 512 graphs (agf/joint, lr 1e-4) on a
#: GPU; fewer epochs want more, smaller steps, hence the smaller batches and the larger lr.
DEFAULT_SPECS: dict[str, StageSpec] = {
    "ik": StageSpec(epochs=50, batch_size=512, lr=1e-3),
    "go": StageSpec(epochs=25, batch_size=1024, lr=1e-3),
    "agf": StageSpec(epochs=25, batch_size=32, lr=3e-4),
    "joint": StageSpec(epochs=15, batch_size=32, lr=1e-4),
    "f": StageSpec(epochs=20, batch_size=32, lr=3e-4),
}
#: the joint stage of a GRN trained from scratch (``TrainConfig.from_scratch``): every module starts
#: from random weights, so it gets the AGF stage's learning rate and the AGF + joint epochs
SCRATCH_SPEC = StageSpec(epochs=40, batch_size=32, lr=3e-4)


@dataclass(frozen=True)
class TrainConfig:
    model: ModelConfig = field(default_factory=ModelConfig)
    stages: tuple[str, ...] = GRN_STAGES
    specs: dict[str, StageSpec] = field(default_factory=lambda: dict(DEFAULT_SPECS))
    seed: int = 0
    augment: bool = True
    eta: float | None = None  #: GO loss weight in the joint stage; None: 10 for MSE (paper), 1 for BCE
    device: str = "cpu"
    eval_batch: int = 256

    from_scratch: bool = False  #: GRN: the joint stage alone from random weights (no staged pre-training)

    def __post_init__(self) -> None:
        allowed = model_stages(self.model)
        if self.from_scratch and (self.model.model != "grn" or tuple(self.stages) != ("joint",)):
            raise ModelError("from_scratch trains a GRN's joint stage alone: stages must be ['joint']")
        bad = [s for s in self.stages if s not in allowed]
        if bad or not self.stages:
            raise ModelError(
                f"stages {list(self.stages)} invalid for model {self.model.model!r}; choose from {', '.join(allowed)}"
            )
        if list(self.stages) != [s for s in allowed if s in self.stages]:
            raise ModelError(f"stages must be in the order {', '.join(allowed)}")

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["model"] = self.model.to_dict()
        d["stages"] = list(self.stages)
        return d

    def with_overrides(
        self, epochs: int | None = None, batch_size: int | None = None, lr: float | None = None
    ) -> TrainConfig:
        specs = {
            k: StageSpec(
                epochs=v.epochs if epochs is None else epochs,
                batch_size=v.batch_size if batch_size is None else batch_size,
                lr=v.lr if lr is None else lr,
            )
            for k, v in self.specs.items()
        }
        return replace(self, specs=specs)


def _masked_bce(logit: Tensor, label: Tensor, mask: Tensor) -> Tensor:
    loss = F.binary_cross_entropy_with_logits(logit, label, reduction="none")
    return (loss * mask).sum() / mask.sum().clamp(min=1)


def _masked_mse(pred: Tensor, label: Tensor, mask: Tensor) -> Tensor:
    return (((pred - label) ** 2) * mask).sum() / mask.sum().clamp(min=1)


def _masked_soft_bce(prob: Tensor, label: Tensor, mask: Tensor) -> Tensor:
    """BCE of a probability against a soft target in [0, 1] (clamped away from 0 and 1 for the log)."""
    loss = F.binary_cross_entropy(prob.clamp(1e-7, 1 - 1e-7), label, reduction="none")
    return (loss * mask).sum() / mask.sum().clamp(min=1)


def go_loss(output: str) -> Callable[[Tensor, Tensor, Tensor], Tensor]:
    """The GO loss of a GO activation: BCE on the ratio for ``sigmoid``, MSE otherwise (paper)."""
    return _masked_soft_bce if output == "sigmoid" else _masked_mse


def augment_batch(b: GraphBatch, gen: torch.Generator) -> GraphBatch:
    """``b`` with every non-base node turned a random number of quarter turns, labels permuted."""
    k = random_turns(b.x.shape[0], b.is_base, gen)
    ke = k[b.edge_index[1]]
    return replace(
        b,
        x=turn_nodes(b.x, k),
        f=turn_grasp_labels(b.f, k),
        f_mask=turn_grasp_labels(b.f_mask, k),
        ik=turn_grasp_labels(b.ik, k),
        ik_mask=turn_grasp_labels(b.ik_mask, k),
        go=turn_grasp_labels(b.go, ke),
        go_mask=turn_grasp_labels(b.go_mask, ke),
    )


class Trainer:
    """Runs the stages of a TrainConfig, writing ``<out>/<model>-<stage>.pt`` after each stage and
    ``<out>/<model>.pt`` (the final model), ``<model>-train_log.json`` and ``<model>-train_curves.png`` (per model, so several models can share one directory)."""

    def __init__(
        self,
        cfg: TrainConfig,
        train: GraphStore,
        val: GraphStore | None,
        out: Path,
        progress: bool = True,
        init: Path | None = None,
        log: Callable[[str], None] = print,
    ) -> None:
        self.cfg, self.train_store, self.val_store, self.out = cfg, train, val, Path(out)
        self.progress, self.log = progress, log
        torch.manual_seed(cfg.seed)
        self.model = build_model(cfg.model).to(cfg.device)
        self.stages_done: list[str] = []
        self.history: list[dict[str, Any]] = []
        if init is not None:
            blob = read_checkpoint(init)
            if ModelConfig.from_dict(dict(blob["model_config"])) != cfg.model:
                raise ModelError(f"{init}: its model config differs from this run's")
            load_weights(self.model, blob["state_dict"], str(init))
            self.stages_done = list(blob.get("stages_done", []))
        self.dataset = {
            "fingerprint": train.fingerprint(),
            "robot": train.robot,
            "summary": train.summary(),
            "val_fingerprint": val.fingerprint() if val is not None else None,
            "val_root": val.info.get("root") if val is not None else None,
        }

    # --- stage loops --------------------------------------------------------------------------
    def _gen(self, stage: str) -> torch.Generator:
        return torch.Generator().manual_seed(self.cfg.seed * 100_003 + hash_stage(stage))

    def _row_stage(
        self,
        stage: str,
        params: list[nn.Parameter],
        inputs: list[Tensor],
        label: Tensor,
        mask: Tensor,
        frozen_src: Tensor | None,
        step: Callable[[list[Tensor]], Tensor],
        loss_fn: Callable[..., Tensor],
        validate: Callable[[], tuple[float, dict]],
        higher_is_better: bool,
    ) -> None:
        spec = self.cfg.specs[stage]
        opt = torch.optim.Adam(params, lr=spec.lr)
        gen = self._gen(stage)
        dev = self.cfg.device
        n = label.shape[0]
        best, best_state = None, None
        for epoch in range(spec.epochs):
            self.model.train()
            perm = torch.randperm(n, generator=gen)
            total, steps = 0.0, 0
            bar = tqdm(
                range(0, n, spec.batch_size),
                desc=f"{stage} {epoch + 1}/{spec.epochs}",
                unit="batch",
                disable=not self.progress,
                leave=False,
            )
            for s in bar:
                idx = perm[s : s + spec.batch_size]
                xs = [t[idx] for t in inputs]
                y, m = label[idx], mask[idx]
                if self.cfg.augment:
                    k = random_turns(len(idx), torch.zeros(len(idx), dtype=torch.bool), gen)
                    xs[0] = turn_nodes(xs[0], k)
                    y, m = turn_grasp_labels(y, k), turn_grasp_labels(m, k)
                    if len(xs) > 1 and frozen_src is not None:  # GO: the source box turns independently
                        k2 = random_turns(len(idx), frozen_src[idx], gen)
                        xs[1] = turn_nodes(xs[1], k2)
                loss = loss_fn(step([t.to(dev) for t in xs]), y.to(dev), m.to(dev).float())
                opt.zero_grad()
                loss.backward()
                opt.step()
                total += loss.item()
                steps += 1
                bar.set_postfix(loss=f"{total / steps:.4f}")
            best, best_state = self._end_epoch(
                stage, epoch, total / max(steps, 1), validate, higher_is_better, best, best_state
            )
        self._finish_stage(stage, best_state)

    def _scene_stage(
        self,
        stage: str,
        params: list[nn.Parameter],
        loss_of: Callable[[GraphBatch], Tensor],
        validate: Callable[[], tuple[float, dict]],
    ) -> None:
        spec = self.cfg.specs[stage]
        opt = torch.optim.Adam(params, lr=spec.lr)
        gen = self._gen(stage)
        n = self.train_store.n_scenes
        best, best_state = None, None
        for epoch in range(spec.epochs):
            self.model.train()
            perm = torch.randperm(n, generator=gen).numpy()
            total, steps = 0.0, 0
            bar = tqdm(
                range(0, n, spec.batch_size),
                desc=f"{stage} {epoch + 1}/{spec.epochs}",
                unit="batch",
                disable=not self.progress,
                leave=False,
            )
            for s in bar:
                b = self.train_store.batch(perm[s : s + spec.batch_size])
                if self.cfg.augment:
                    b = augment_batch(b, gen)
                loss = loss_of(b.to(self.cfg.device))
                opt.zero_grad()
                loss.backward()
                opt.step()
                total += loss.item()
                steps += 1
                bar.set_postfix(loss=f"{total / steps:.4f}")
            best, best_state = self._end_epoch(stage, epoch, total / max(steps, 1), validate, True, best, best_state)
        self._finish_stage(stage, best_state)

    def _end_epoch(
        self,
        stage: str,
        epoch: int,
        loss: float,
        validate: Callable[[], tuple[float, dict]],
        higher: bool,
        best: float | None,
        best_state: dict | None,
    ) -> tuple[float | None, dict | None]:
        rec: dict[str, Any] = {"stage": stage, "epoch": epoch + 1, "train_loss": loss, "time": time.time()}
        if self.val_store is not None:
            score, metrics = validate()
            rec["val_score"] = score
            rec["val"] = {k: v for k, v in metrics.items() if not isinstance(v, dict)}
            if best is None or (score > best if higher else score < best):
                best, best_state = score, copy.deepcopy(self.model.state_dict())
                rec["best"] = True
        self.history.append(rec)
        msg = f"{stage} epoch {epoch + 1}/{self.cfg.specs[stage].epochs}: loss {loss:.4f}"
        if "val_score" in rec:
            msg += f", val {rec['val_score']:.4f}" + (" *" if rec.get("best") else "")
        self.log(msg)
        return best, best_state

    def _finish_stage(self, stage: str, best_state: dict | None) -> None:
        if best_state is not None:
            self.model.load_state_dict(best_state)
        self.stages_done.append(stage)
        self.save(self.out / f"{self.cfg.model.model}-{stage}.pt", stage)

    # --- public -------------------------------------------------------------------------------
    def save(self, path: Path, stage: str) -> Path:
        metrics = (
            evaluate(self.model, self.val_store, self.cfg.eval_batch, device=self.cfg.device) if self.val_store else {}
        )
        return save_checkpoint(
            path,
            self.model,
            self.cfg.model,
            stage=stage,
            stages_done=self.stages_done,
            dataset=self.dataset,
            train_config=self.cfg.to_dict(),
            metrics=metrics,
            history=self.history,
        )

    def run(self) -> Path:
        """Run every configured stage; return the path of the final checkpoint."""
        self.out.mkdir(parents=True, exist_ok=True)
        for stage in self.cfg.stages:
            getattr(self, f"_stage_{stage}")()
        final = self.out / f"{self.cfg.model.model}.pt"
        self.save(final, self.cfg.stages[-1])
        (self.out / f"{self.cfg.model.model}-train_log.json").write_text(
            json.dumps(
                json_safe({"config": self.cfg.to_dict(), "dataset": self.dataset, "history": self.history}),
                indent=2,
                default=str,
                allow_nan=False,
            )
            + "\n"
        )
        plot_history(self.history, self.out / f"{self.cfg.model.model}-train_curves.png")
        return final

    def _val(self, mode: str, key: str) -> Callable[[], tuple[float, dict]]:
        def run() -> tuple[float, dict]:
            assert self.val_store is not None
            m = evaluate(self.model, self.val_store, self.cfg.eval_batch, mode=mode, device=self.cfg.device)
            return float(m[key]), m

        return run

    def _stage_ik(self) -> None:
        s = self.train_store
        rows = np.flatnonzero(s.ik_mask.any(axis=1))
        model: GRN = self.model  # type: ignore[assignment]
        ik = model.ik
        assert ik is not None  # model_stages: no ik stage without the IK module
        self._row_stage(
            "ik",
            list(ik.parameters()),
            [torch.from_numpy(s.x[rows])],
            torch.from_numpy(s.ik[rows]),
            torch.from_numpy(s.ik_mask[rows]),
            None,
            lambda xs: ik(xs[0]),
            _masked_bce,
            self._val("predict", "ik_f1_mean"),
            True,
        )

    def _stage_go(self) -> None:
        s = self.train_store
        keep = s.blocking_pairs()
        src, tgt = s.edge_index[:, keep]
        model: GRN = self.model  # type: ignore[assignment]
        go = model.go
        assert go is not None  # model_stages: no go stage without the GO module
        self._row_stage(
            "go",
            list(go.parameters()),
            [torch.from_numpy(s.x[tgt]), torch.from_numpy(s.x[src])],
            torch.from_numpy(s.go[keep]),
            torch.from_numpy(s.go_mask[keep]),
            torch.from_numpy(s.is_base[src]),
            lambda xs: go.pairs(xs[0], xs[1]),
            go_loss(self.cfg.model.go_output),
            self._val("predict", "go_mae_mean"),
            False,
        )

    def _stage_agf(self) -> None:
        model: GRN = self.model  # type: ignore[assignment]

        def loss_of(b: GraphBatch) -> Tensor:
            out = model(b, mode="gt")
            mi = b.movable_index
            return _masked_bce(out.f, b.f[mi], b.f_mask[mi].float())

        self._scene_stage("agf", list(model.agf.parameters()), loss_of, self._val("gt", "feasibility_f1"))

    def _stage_joint(self) -> None:
        model: GRN = self.model  # type: ignore[assignment]
        eta = self.cfg.eta if self.cfg.eta is not None else (1.0 if self.cfg.model.go_output == "sigmoid" else 10.0)
        l_go = go_loss(self.cfg.model.go_output)

        def loss_of(b: GraphBatch) -> Tensor:
            out = model(b, mode="predict")
            mi = b.movable_index
            loss = _masked_bce(out.f, b.f[mi], b.f_mask[mi].float())
            if out.ik is not None:  # absent in a w/o-IK ablation
                loss = loss + _masked_bce(out.ik, b.ik[mi], b.ik_mask[mi].float())
            if out.go is not None:  # absent in a w/o-GO ablation
                loss = loss + eta * l_go(out.go, b.go, b.go_mask.float())
            return loss

        self._scene_stage("joint", list(model.parameters()), loss_of, self._val("predict", "feasibility_f1"))

    def _stage_f(self) -> None:
        model = self.model

        def loss_of(b: GraphBatch) -> Tensor:
            out = model(b)
            mi = b.movable_index
            return _masked_bce(out.f, b.f[mi], b.f_mask[mi].float())

        self._scene_stage("f", list(model.parameters()), loss_of, self._val("predict", "feasibility_f1"))


def hash_stage(stage: str) -> int:
    """A stable small integer per stage name (Python's hash() is salted per process)."""
    return sum((i + 1) * ord(c) for i, c in enumerate(stage))


def plot_history(history: list[dict[str, Any]], path: Path) -> None:
    """Train loss and validation score per epoch, one panel per stage (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    stages = list(dict.fromkeys(r["stage"] for r in history))
    if not stages:
        return
    fig, axes = plt.subplots(1, len(stages), figsize=(3.2 * len(stages), 2.8), squeeze=False)
    for ax, st in zip(axes[0], stages):
        recs = [r for r in history if r["stage"] == st]
        ep = [r["epoch"] for r in recs]
        ax.plot(ep, [r["train_loss"] for r in recs], "o-", label="train loss")
        if any("val_score" in r for r in recs):
            ax2 = ax.twinx()
            ax2.plot(ep, [r.get("val_score", np.nan) for r in recs], "s--", color="tab:orange", label="val")
            ax2.set_ylabel("val " + ("MAE" if st == "go" else "F1"))
        ax.set_title(st)
        ax.set_xlabel("epoch")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
