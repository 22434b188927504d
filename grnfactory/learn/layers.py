"""PyG message-passing layers of GRN: the edge-featured GATv2 attention and the GO edge regressor."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn
from torch_geometric.nn import MessagePassing
from torch_geometric.nn.dense.linear import Linear
from torch_geometric.nn.inits import glorot, zeros
from torch_geometric.utils import softmax


def mlp(sizes: list[int]) -> nn.Sequential:
    """Linear layers of ``sizes`` with ReLU between them (none after the last)."""
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


class EdgeGATv2Conv(MessagePassing):
    r"""Edge-featured GATv2 attention (paper eq. 5–6), one message-passing step.

    For an edge :math:`j \to i` (``i`` the target) and head ``h``, with :math:`x^h_j = W_l h_j`,
    :math:`x^h_i = W_r h_i`, :math:`e^h_{ij} = W_e e_{ij}`:

    .. math::
        s^h_{ij} = a_h^\top \mathrm{LeakyReLU}_{0.2}(x^h_i + x^h_j + e^h_{ij}), \qquad
        \alpha^h_{ij} = \mathrm{softmax}_{j \in \mathcal{N}(i)} s^h_{ij},

        h'^h_i = \mathrm{LeakyReLU}_{0.2}\big(W_o \textstyle\sum_j \alpha^h_{ij} [x^h_j \,\|\, e^h_{ij}] + b_o\big),
        \qquad h'_i = \big\|_h h'^h_i + b.

    Why a sum: the published layer scores :math:`a^\top \mathrm{LeakyReLU}([x_i \| x_j \| e])`. An
    elementwise non-linearity over a concatenation splits into :math:`f(x_i) + g(x_j) + k(e)`, and the
    target term :math:`f(x_i)` is a constant over the softmax of node ``i`` — it cancels, so the
    attention cannot depend on the target (the static-attention problem GATv2 was made to fix).
    Summing before the non-linearity, as GATv2 (Brody et al. 2022) does, lets the target shape the
    attention, which is what eq. 5 intends. ``attention="concat"`` keeps the published form for
    ablations. Messages carry node AND edge embeddings (EGAT), sum-aggregated; :math:`W_o` (2C → C)
    is shared across heads, as in the published code. No self-loops are added: GRN graphs carry them.

    Shapes:
        - input ``x``: [N, F_in], or a pair ([N_src, F_in], [N_dst, F_in]) for a bipartite call;
          ``edge_index`` [2, E] (row 0 source, row 1 target, indices into src / dst);
          ``edge_attr`` [E, edge_dim].
        - output: [N_dst, heads·C].
    """

    def __init__(
        self,
        in_channels: int,
        out_channels: int,
        heads: int = 4,
        edge_dim: int | None = None,
        negative_slope: float = 0.2,
        attention: str = "sum",
    ) -> None:
        super().__init__(aggr="add", node_dim=0)
        if attention not in ("sum", "concat"):
            raise ValueError(f"attention must be 'sum' or 'concat', not {attention!r}")
        self.in_channels, self.out_channels, self.heads = in_channels, out_channels, heads
        self.negative_slope, self.attention = negative_slope, attention
        hc = heads * out_channels
        self.lin_l = Linear(in_channels, hc, bias=True, weight_initializer="glorot")
        self.lin_r = Linear(in_channels, hc, bias=True, weight_initializer="glorot")
        self.lin_e = Linear(
            edge_dim if edge_dim is not None else in_channels, hc, bias=False, weight_initializer="glorot"
        )
        width = out_channels if attention == "sum" else 3 * out_channels
        self.att = nn.Parameter(torch.empty(1, heads, width))
        self.lin_o = Linear(2 * out_channels, out_channels, bias=True, weight_initializer="glorot")
        self.bias = nn.Parameter(torch.empty(hc))
        self.reset_parameters()

    def reset_parameters(self) -> None:
        super().reset_parameters()
        for lin in (self.lin_l, self.lin_r, self.lin_e, self.lin_o):
            lin.reset_parameters()
        glorot(self.att)
        zeros(self.bias)

    def forward(self, x: Tensor | tuple[Tensor, Tensor], edge_index: Tensor, edge_attr: Tensor) -> Tensor:
        x_src, x_dst = x if isinstance(x, tuple) else (x, x)
        h, c = self.heads, self.out_channels
        xl = self.lin_l(x_src).view(-1, h, c)
        xr = self.lin_r(x_dst).view(-1, h, c)
        e = self.lin_e(edge_attr).view(-1, h, c)
        agg = self.propagate(edge_index, x=(xl, xr), e=e, size=(xl.shape[0], xr.shape[0]))  # [N_dst, H, 2C]
        out = F.leaky_relu(self.lin_o(agg), self.negative_slope)  # [N_dst, H, C]
        return out.reshape(-1, h * c) + self.bias

    def message(
        self, x_j: Tensor, x_i: Tensor, e: Tensor, index: Tensor, ptr: Tensor | None, size_i: int | None
    ) -> Tensor:
        if self.attention == "sum":
            z = F.leaky_relu(x_i + x_j + e, self.negative_slope)
        else:
            z = F.leaky_relu(torch.cat([x_i, x_j, e], dim=-1), self.negative_slope)
        score = (z * self.att).sum(dim=-1)  # [E, H]
        alpha = softmax(score, index, ptr, size_i)
        return alpha.unsqueeze(-1) * torch.cat([x_j, e], dim=-1)

    def __repr__(self) -> str:
        return f"{self.__class__.__name__}({self.in_channels}, {self.out_channels}, heads={self.heads}, attention={self.attention})"


GO_OUTPUTS: tuple[str, ...] = ("hardtanh_st", "hardtanh", "sigmoid")
GO_FEATURES: tuple[str, ...] = ("raw", "relative")
RELATIVE_DIM = 16


def relative_pair_features(x_target: Tensor, x_source: Tensor) -> Tensor:
    """[M,7], [M,7] node features → [M,16] pair features in the target's frame:
    target ``l, w, h, x, y, z, cos θ, sin θ``; source ``l, w, h``; the source centre relative to the
    target, rotated into the target's frame (``Δx', Δy', Δz``); the relative yaw ``cos Δθ, sin Δθ``.
    An obstruction is a relative-geometry fact; raw features make the MLP learn the rotation by itself."""
    c, s = torch.cos(x_target[:, 6:7]), torch.sin(x_target[:, 6:7])
    d = x_source[:, 3:6] - x_target[:, 3:6]
    dx = c * d[:, 0:1] + s * d[:, 1:2]
    dy = -s * d[:, 0:1] + c * d[:, 1:2]
    dth = x_source[:, 6:7] - x_target[:, 6:7]
    return torch.cat([x_target[:, :6], c, s, x_source[:, :3], dx, dy, d[:, 2:3], torch.cos(dth), torch.sin(dth)], dim=1)


class GOEdgeRegressor(MessagePassing):
    r"""Grasp obstruction per edge (paper eq. 4): :math:`\rho(u, v) = a(\mathrm{MLP}([x_u \| x_v]))`
    for every edge :math:`v \to u`, the **target first** (as the published code).

    A 4-layer MLP (4 Linear layers, ReLU between), hidden ``hidden``. The output activation ``a``:

    - ``"hardtanh"``: HardTanh to [0, 1], the paper's. Its gradient is 0 outside (0, 1): an output
      that starts (or is pushed by the many zero targets) below 0 never receives a gradient again,
      so positive ratios of such pairs cannot be learned ("dead" outputs; docs/results-panda-3d-4.md).
    - ``"hardtanh_st"``: the same value, but in training mode the clamp passes gradients straight
      through (gradient of the identity). Trains, but the gradient is that of an unclamped output.
    - ``"sigmoid"``: σ(z), whose gradient never vanishes at 0; trained with BCE on the ratio as a soft
      target (train.py), the proper loss for a ratio in [0, 1]. :meth:`logits` gives z.

    ``features``: ``"raw"`` feeds ``[x_u ‖ x_v]`` (paper, 14 inputs); ``"relative"`` feeds
    :func:`relative_pair_features` (16 inputs).

    Shapes: ``x`` [N, 7], ``edge_index`` [2, E] → [E, 5] in [0, 1]; :meth:`pairs` takes [M,7], [M,7] → [M,5].
    """

    def __init__(
        self,
        in_channels: int = 7,
        hidden: int = 512,
        out_channels: int = 5,
        output: str = "hardtanh_st",
        features: str = "raw",
    ) -> None:
        super().__init__()
        if output not in GO_OUTPUTS:
            raise ValueError(f"GO output must be one of {', '.join(GO_OUTPUTS)}, not {output!r}")
        if features not in GO_FEATURES:
            raise ValueError(f"GO features must be one of {', '.join(GO_FEATURES)}, not {features!r}")
        self.output, self.features = output, features
        width = 2 * in_channels if features == "raw" else RELATIVE_DIM
        self.mlp = mlp([width, hidden, hidden, hidden, out_channels])

    def forward(self, x: Tensor, edge_index: Tensor) -> Tensor:
        return self.edge_updater(edge_index, x=x)

    def edge_update(self, x_i: Tensor, x_j: Tensor) -> Tensor:
        return self.pairs(x_i, x_j)

    def logits(self, x_target: Tensor, x_source: Tensor) -> Tensor:
        """The MLP's raw output z [M,5] (before the activation)."""
        if self.features == "relative":
            return self.mlp(relative_pair_features(x_target, x_source))
        return self.mlp(torch.cat([x_target, x_source], dim=-1))

    def pairs(self, x_target: Tensor, x_source: Tensor) -> Tensor:
        z = self.logits(x_target, x_source)
        if self.output == "sigmoid":
            return torch.sigmoid(z)
        clamped = F.hardtanh(z, 0.0, 1.0)
        if self.training and self.output == "hardtanh_st":
            return z + (clamped - z).detach()
        return clamped
