"""GRN (IK + GO + AGF, paper §4 / Fig. 2) and the MLP, F-GCN, F-GAT baselines (paper §5.2).

Every model maps a :class:`~grnfactory.learn.store.GraphBatch` to a :class:`ModelOutput` whose rows
are the batch's movable nodes in node order (``batch.movable_index``). Outputs are **logits** for F
and IK (apply a sigmoid for probabilities) and ratios in [0, 1] for GO. Sizes follow the paper's
App. A and the published code (formats.md §4); dropout 0 and no normalisation, as published.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from typing import Any, NamedTuple

import torch
import torch.nn.functional as F
from torch import Tensor, nn
from torch_geometric.nn import GATv2Conv, GCNConv

from grnfactory.errors import ModelError
from grnfactory.learn.graph import EDGE_SELF, SUP_DOWN, SUP_UP
from grnfactory.learn.layers import GO_FEATURES, GO_OUTPUTS, EdgeGATv2Conv, GOEdgeRegressor, mlp

MODEL_NAMES: tuple[str, ...] = ("grn", "mlp", "fgcn", "fgat")
#: AGF convolutions: ``egat`` (EdgeGATv2Conv, messages carry node and edge embeddings; the paper's)
#: or ``gat`` (PyG GATv2Conv: edge embeddings enter the attention only; paper Table 3 "GAT")
CONVS: tuple[str, ...] = ("egat", "gat")


@dataclass(frozen=True)
class ModelConfig:
    """Architecture hyper-parameters (stored in every checkpoint).

    Attributes:
        model: one of MODEL_NAMES.
        ik_hidden, go_hidden: hidden width of the IK and GO MLPs (paper: 512; 256 for GO on PR2).
        agf_hidden, heads: AGF width per head and head count (paper: 256, 4).
        attention: ``"sum"`` (target-aware, eq. 5) or ``"concat"`` (the published form).
        baseline_hidden: width of the MLP / F-GCN / F-GAT baselines (published: 512).
        go_output: GO activation and loss (layers.GOEdgeRegressor): ``"hardtanh_st"`` (HardTanh,
            straight-through gradient, MSE; the default of checkpoints that predate the field),
            ``"hardtanh"`` (plain, MSE) or ``"sigmoid"`` (BCE on the ratio).
        go_features: GO input, ``"raw"`` ([x_u ‖ x_v], paper; older checkpoints) or ``"relative"``
            (the pair in the target's frame, layers.relative_pair_features).
        use_ik, use_go, conv: GRN ablations (paper Table 3). ``use_ik=False``: no IK module, the
            self-loop feature is 0 and blocking edges are not gated by κ; ``use_go=False``: no GO
            module, the blocking-edge feature is 0 (the edges and their one-hot stay); ``conv``: one
            of CONVS. Defaults are the full GRN (and what checkpoints without these fields mean).
    """

    model: str = "grn"
    ik_hidden: int = 512
    go_hidden: int = 512
    agf_hidden: int = 256
    heads: int = 4
    attention: str = "sum"
    baseline_hidden: int = 512
    go_output: str = "hardtanh_st"
    go_features: str = "raw"
    use_ik: bool = True
    use_go: bool = True
    conv: str = "egat"

    def __post_init__(self) -> None:
        if self.model not in MODEL_NAMES:
            raise ModelError(f"unknown model {self.model!r}; known: {', '.join(MODEL_NAMES)}")
        if self.conv not in CONVS:
            raise ModelError(f"unknown AGF convolution {self.conv!r}; known: {', '.join(CONVS)}")
        if self.model != "grn" and not (self.use_ik and self.use_go and self.conv == "egat"):
            raise ModelError(f"the ablations (use_ik, use_go, conv) are GRN options, not {self.model!r} ones")
        if self.go_output not in GO_OUTPUTS:
            raise ModelError(f"unknown GO output {self.go_output!r}; known: {', '.join(GO_OUTPUTS)}")
        if self.go_features not in GO_FEATURES:
            raise ModelError(f"unknown GO features {self.go_features!r}; known: {', '.join(GO_FEATURES)}")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @staticmethod
    def from_dict(d: dict[str, Any]) -> ModelConfig:
        known = {f.name for f in fields(ModelConfig)}
        unknown = set(d) - known
        if unknown:
            raise ModelError(f"unknown model config keys {sorted(unknown)}")
        return ModelConfig(**d)

    @property
    def ablated(self) -> bool:
        """True when this is not the full GRN architecture (an ablation of paper Table 3)."""
        return not (self.use_ik and self.use_go and self.conv == "egat")


class ModelOutput(NamedTuple):
    """f: [T,6] logits (F_a, Top, Front, Rear, Right, Left); ik: [T,5] logits or None;
    go: [E,5] ratios on the batch's GRN edges (0 on self-loops) or None."""

    f: Tensor
    ik: Tensor | None = None
    go: Tensor | None = None


def _target_positions(n: int, movable_index: Tensor) -> Tensor:
    """[n] long: row of each node among the movable nodes, −1 for fixed nodes."""
    pos = torch.full((n,), -1, dtype=torch.long, device=movable_index.device)
    pos[movable_index] = torch.arange(movable_index.numel(), device=movable_index.device)
    return pos


class IKModule(nn.Module):
    """IK feasibility (paper eq. 3): a 4-layer MLP (4 Linear, ReLU), hidden 512, on node features.

    Node-wise, so a plain module rather than a message-passing layer. Shapes: [M,7] → [M,5] logits.
    """

    def __init__(self, hidden: int = 512) -> None:
        super().__init__()
        self.mlp = mlp([7, hidden, hidden, hidden, 5])

    def forward(self, x: Tensor) -> Tensor:
        return self.mlp(x)


class AGFModule(nn.Module):
    """Action and grasp feasibility: node and edge encoders (Linear + ReLU), one EdgeGATv2Conv
    (heads concatenated), then a 2-layer head → 6 logits.

    Shapes: x [N,7]; edge_index [2,E] with row 1 already mapped to movable rows (0..T−1);
    edge_attr [E,7]; movable_index [T] → [T,6].
    """

    def __init__(self, hidden: int = 256, heads: int = 4, attention: str = "sum", conv: str = "egat") -> None:
        super().__init__()
        self.node_enc = nn.Linear(7, hidden)
        self.edge_enc = nn.Linear(7, hidden)
        self.conv: nn.Module
        if conv == "egat":
            self.conv = EdgeGATv2Conv(hidden, hidden, heads=heads, edge_dim=hidden, attention=attention)
        else:  # GATv2 (its attention is target-aware, as the sum form); edges only steer the attention
            self.conv = GATv2Conv(hidden, hidden, heads=heads, edge_dim=hidden, add_self_loops=False)
        self.head = mlp([heads * hidden, hidden, 6])

    def forward(self, x: Tensor, edge_index: Tensor, edge_attr: Tensor, movable_index: Tensor) -> Tensor:
        h = F.relu(self.node_enc(x))
        e = F.relu(self.edge_enc(edge_attr))
        return self.head(self.conv((h, h[movable_index]), edge_index, e))


class GRN(nn.Module):
    """Geometric Reasoning Network: IK → self-loop features, GO → blocking-edge features, AGF.

    Edge features (7) = one-hot ([0,1] self-loop, [1,0] support/proximity) ‖ v, with
    v = 1 − κ on self-loops (the IK *infeasibility*, as the published code; the paper's figure shows κ)
    and v = ρ · κ(target) on blocking edges (an obstruction only matters for a reachable side).
    ``mode="predict"`` uses the modules' own κ = σ(IK logits) and ρ = GO output (fine-tuning,
    inference); ``mode="gt"`` uses the labels (AGF pre-training) and skips the IK and GO modules.

    Ablations (ModelConfig.use_ik / use_go / conv): without IK there is no ``ik`` module (``None``),
    κ ≡ 1 in the edge features (self-loop feature 0, blocking edges carry ρ ungated) and the output's
    ``ik`` is None; without GO there is no ``go`` module, ρ ≡ 0 and the output's ``go`` is None.
    """

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.ik = IKModule(cfg.ik_hidden) if cfg.use_ik else None
        self.go = GOEdgeRegressor(7, cfg.go_hidden, 5, cfg.go_output, cfg.go_features) if cfg.use_go else None
        self.agf = AGFModule(cfg.agf_hidden, cfg.heads, cfg.attention, cfg.conv)

    def forward_tensors(
        self,
        x: Tensor,
        edge_index: Tensor,
        edge_kind: Tensor,
        movable_index: Tensor,
        mode: str = "predict",
        ik_gt: Tensor | None = None,
        go_gt: Tensor | None = None,
    ) -> ModelOutput:
        """Shapes: x [N,7]; edge_index [2,E] (targets movable); edge_kind [E]; movable_index [T];
        ik_gt [T,5], go_gt [E,5] for ``mode="gt"``."""
        src, dst = edge_index
        tpos = _target_positions(x.shape[0], movable_index)[dst]
        self_loop = edge_kind == EDGE_SELF
        ik_logit: Tensor | None = None
        go: Tensor | None = None
        if mode == "gt":
            if (self.ik is not None and ik_gt is None) or (self.go is not None and go_gt is None):
                raise ModelError("mode 'gt' needs ik_gt and go_gt")
            kappa, rho = ik_gt, go_gt
        elif mode == "predict":
            kappa = rho = None
            if self.ik is not None:
                ik_logit = self.ik(x[movable_index])
                kappa = torch.sigmoid(ik_logit)
            if self.go is not None:
                go = self.go(x, edge_index) * (~self_loop).unsqueeze(1)
                rho = go
        else:
            raise ModelError(f"unknown mode {mode!r}")
        if self.ik is None or kappa is None:  # w/o IK: every side counts as reachable
            kappa = x.new_ones((movable_index.numel(), 5))
        if self.go is None or rho is None:  # w/o GO: no obstruction ratio on blocking edges
            rho = x.new_zeros((src.numel(), 5))
        k_edge = kappa[tpos]
        v = torch.where(self_loop.unsqueeze(1), 1.0 - k_edge, rho * k_edge)
        onehot = torch.stack([~self_loop, self_loop], dim=1).to(x.dtype)
        edge_attr = torch.cat([onehot, v], dim=1)
        f = self.agf(x, torch.stack([src, tpos]), edge_attr, movable_index)
        return ModelOutput(f, ik_logit, go)

    def forward(self, batch: Any, mode: str = "predict") -> ModelOutput:
        ik_gt = go_gt = None
        if mode == "gt":
            ik_gt, go_gt = batch.ik[batch.movable_index], batch.go
        return self.forward_tensors(batch.x, batch.edge_index, batch.edge_kind, batch.movable_index, mode, ik_gt, go_gt)


class MLPBaseline(nn.Module):
    """Per-object MLP (paper §5.2; published 7 → 512 → 512 → 6, 269,830 parameters); no scene context."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        self.mlp = mlp([7, cfg.baseline_hidden, cfg.baseline_hidden, 6])

    def forward(self, batch: Any, mode: str = "predict") -> ModelOutput:
        return ModelOutput(self.mlp(batch.x[batch.movable_index]))


class FGCN(nn.Module):
    """F-GCN on the support hierarchy (formats.md §4; published layout, fixed): Linear(7,512) + ReLU,
    GCNConv(512,512) (symmetric normalisation; self-loops only on movable nodes, as the graph has),
    ReLU, Linear(512,512), ReLU, Linear(512,6)."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        h = cfg.baseline_hidden
        self.enc = nn.Linear(7, h)
        self.conv = GCNConv(h, h, add_self_loops=False)
        self.head = mlp([h, h, 6])

    def forward(self, batch: Any, mode: str = "predict") -> ModelOutput:
        h = F.relu(self.enc(batch.x))
        h = F.relu(self.conv(h, batch.sup_edge_index))
        return ModelOutput(self.head(h[batch.movable_index]))


class FGAT(nn.Module):
    """F-GAT on the support hierarchy: Linear(7,512) + ReLU node encoder, Linear(2,512) + ReLU encoder
    of the edge one-hot ([1,0] child→parent, [0,1] parent→child, [0,0] self-loop), PyG GATv2Conv
    (4 heads, edge_dim 512, no added self-loops), ReLU, Linear(2048,512), ReLU, Linear(512,6)."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        h = cfg.baseline_hidden
        self.enc = nn.Linear(7, h)
        self.edge_enc = nn.Linear(2, h)
        self.conv = GATv2Conv(h, h, heads=cfg.heads, edge_dim=h, add_self_loops=False)
        self.head = mlp([cfg.heads * h, h, 6])

    def forward(self, batch: Any, mode: str = "predict") -> ModelOutput:
        src, dst = batch.sup_edge_index
        tpos = _target_positions(batch.x.shape[0], batch.movable_index)[dst]
        keep = tpos >= 0  # only the movable nodes' outputs are used: skip edges into fixed nodes
        kind = batch.sup_edge_kind[keep]
        onehot = torch.stack([kind == SUP_UP, kind == SUP_DOWN], dim=1).to(batch.x.dtype)
        h = F.relu(self.enc(batch.x))
        e = F.relu(self.edge_enc(onehot))
        out = self.conv((h, h[batch.movable_index]), torch.stack([src[keep], tpos[keep]]), e)
        return ModelOutput(self.head(F.relu(out)))


def build_model(cfg: ModelConfig) -> nn.Module:
    """A freshly initialised model of ``cfg`` (seed torch first for reproducible weights)."""
    return {"grn": GRN, "mlp": MLPBaseline, "fgcn": FGCN, "fgat": FGAT}[cfg.model](cfg)


def count_parameters(module: nn.Module) -> int:
    return sum(p.numel() for p in module.parameters())
