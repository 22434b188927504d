"""Fast inference: batched numpy graph construction and a PyG-free GRN forward (same outputs).

The training path (:func:`~grnfactory.learn.graph.build_graph` per scene, :class:`GraphStore`, the PyG
layers of :mod:`~grnfactory.learn.layers`) stays the reference. This module computes the same graph
and the same forward for inference, without per-scene Python loops in the graph construction and
without PyG's message-passing machinery on tiny graphs:

- :func:`scene_graphs` builds the unlabelled GRN graph of many scenes at once: the neighbour rule
  of :mod:`~grnfactory.learn.graph` is evaluated on every same-scene node pair in one vectorised
  pass, edges come out in the reference order (by target, then kind, then source);
- :class:`FastGRN` runs IK, GO and AGF with plain tensor ops on the trained weights. GO runs only on
  blocking edges (self-loops are 0 in the reference too) and its first layer is split per node
  (``W·[x_t ‖ x_s] = W_t·x_t + W_s·x_s``); the attention softmax is a segment softmax over edges
  grouped by target. Outputs match the reference to float32 rounding (max abs difference ≤ 1e-5,
  tests/test_learn_fast.py on real and fixture scenes).

Use :class:`Predictor` (also via :func:`predictor`) for many scenes; ``predict_scene`` uses it too.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor, nn

from grnfactory.errors import DatasetError, ModelError
from grnfactory.learn.graph import EDGE_PROXIMITY, EDGE_SELF, EDGE_SUPPORT, NEIGHBOUR_K, TWO_PI
from grnfactory.learn.layers import EdgeGATv2Conv, relative_pair_features
from grnfactory.scene import BASE_ID, WORLD_FRAME, Scene


@dataclass(frozen=True)
class FastGraphs:
    """The GRN graphs of S scenes as one disjoint union (N nodes, E edges, T movable nodes).

    Attributes:
        x: [N,7] float32 node features (as :func:`~grnfactory.learn.graph.node_features`).
        node_ptr: [S+1] int64; scene s owns nodes node_ptr[s]:node_ptr[s+1].
        movable_index: [T] int64 global node index of each movable node, in node order.
        move_ptr: [S+1] int64; scene s owns movable rows move_ptr[s]:move_ptr[s+1].
        src, dst: [E] int64 global node indices; kind: [E] int8 (EDGE_*); tpos: [E] int64 the
            movable row of dst. edge_ptr: [S+1] int64. object_ids: per scene, node order.
        src_nodes: [U] int64 the distinct sources (sorted); src_pos: [E] int64 row of src in it.
    """

    x: np.ndarray
    node_ptr: np.ndarray
    movable_index: np.ndarray
    move_ptr: np.ndarray
    src: np.ndarray
    dst: np.ndarray
    kind: np.ndarray
    tpos: np.ndarray
    edge_ptr: np.ndarray
    object_ids: tuple[tuple[str, ...], ...]
    src_nodes: np.ndarray
    src_pos: np.ndarray

    @property
    def n_scenes(self) -> int:
        return len(self.node_ptr) - 1


def _yaw_of(transform: np.ndarray | None) -> float:
    return 0.0 if transform is None else math.atan2(transform[1, 0], transform[0, 0])


def scene_graphs(scenes: Sequence[Scene], transform: np.ndarray | None = None) -> FastGraphs:
    """The unlabelled GRN graphs of ``scenes`` (same nodes, features and edges, in the same order, as
    ``build_graph(scene, None, transform)`` for each scene; ``transform`` as there)."""
    if not scenes:
        raise DatasetError("no scenes to predict")
    dims: list[tuple[float, float, float]] = []
    pose: list[tuple[float, float, float, float]] = []
    fixed: list[bool] = []
    frame: list[int] = []
    ids: list[tuple[str, ...]] = []
    sizes = np.empty(len(scenes), np.int64)
    start = 0
    for k, s in enumerate(scenes):
        objs = s.objects
        oid = tuple(o.id for o in objs)
        index = {o: start + i for i, o in enumerate(oid)}
        try:
            frame.extend(-1 if o.frame_id == WORLD_FRAME else index[o.frame_id] for o in objs)
        except KeyError as exc:
            raise DatasetError(f"{s.scene_id}: unknown support frame {exc.args[0]!r}") from None
        for o in objs:
            dims.append(o.dimensions)
            ap = o.abs_pose
            pose.append((ap.x, ap.y, ap.z, ap.yaw))
            fixed.append(o.fixed)
        ids.append(oid)
        sizes[k] = len(objs)
        start += len(objs)
    node_ptr = np.concatenate([[0], np.cumsum(sizes)])
    n = int(node_ptr[-1])
    x64 = np.empty((n, 7), np.float64)
    x64[:, :3] = dims
    p = np.asarray(pose, np.float64)
    if transform is not None:
        t = np.asarray(transform, np.float64)
        p[:, :3] = p[:, :3] @ t[:3, :3].T + t[:3, 3]
        p[:, 3] += _yaw_of(t)
    x64[:, 3:] = p
    x64[:, 6] = np.mod(x64[:, 6], TWO_PI)
    movable = ~np.asarray(fixed, bool)
    frame_index = np.asarray(frame, np.int64)
    is_base = np.fromiter((o == BASE_ID for oid in ids for o in oid), bool, count=n)

    # every ordered same-scene pair (a, b), b the target: candidates for proximity edges
    scene_of = np.repeat(np.arange(len(scenes)), sizes)
    tgt_nodes = np.flatnonzero(movable)
    lens = sizes[scene_of[tgt_nodes]]
    b = np.repeat(tgt_nodes, lens)
    starts = node_ptr[scene_of[tgt_nodes]]
    a = np.repeat(starts - (np.cumsum(lens) - lens), lens) + np.arange(int(lens.sum()))
    radius = np.maximum(x64[:, 0], x64[:, 1])
    d = np.hypot(x64[a, 3] - x64[b, 3], x64[a, 4] - x64[b, 4])
    near = (d <= (radius[a] + radius[b] + NEIGHBOUR_K) / 2.0) & (a != b) & ~is_base[a] & (a != frame_index[b])
    src_p, tgt_p = a[near], b[near]
    tgt_sup = tgt_nodes[frame_index[tgt_nodes] >= 0]
    src = np.concatenate([tgt_nodes, frame_index[tgt_sup], src_p])
    dst = np.concatenate([tgt_nodes, tgt_sup, tgt_p])
    kind = np.concatenate(
        [
            np.full(len(tgt_nodes), EDGE_SELF, np.int8),
            np.full(len(tgt_sup), EDGE_SUPPORT, np.int8),
            np.full(len(tgt_p), EDGE_PROXIMITY, np.int8),
        ]
    )
    order = np.lexsort((src, kind, dst))
    src, dst, kind = src[order], dst[order], kind[order]
    row = np.full(n, -1, np.int64)
    row[tgt_nodes] = np.arange(len(tgt_nodes))
    move_counts = np.bincount(scene_of[tgt_nodes], minlength=len(scenes))
    edge_counts = np.bincount(scene_of[dst], minlength=len(scenes))
    src_nodes, src_pos = np.unique(src, return_inverse=True)
    return FastGraphs(
        x=x64.astype(np.float32),
        node_ptr=node_ptr.astype(np.int64),
        movable_index=tgt_nodes.astype(np.int64),
        move_ptr=np.concatenate([[0], np.cumsum(move_counts)]).astype(np.int64),
        src=src.astype(np.int64),
        dst=dst.astype(np.int64),
        kind=kind,
        tpos=row[dst],
        edge_ptr=np.concatenate([[0], np.cumsum(edge_counts)]).astype(np.int64),
        object_ids=tuple(ids),
        src_nodes=src_nodes.astype(np.int64),
        src_pos=src_pos.reshape(-1).astype(np.int64),
    )


def _weight(mod: Any) -> Tensor:
    """The weight of an nn.Linear or a PyG Linear, transposed to [in, out] and detached."""
    return mod.weight.detach().t().contiguous()


def _linear(mod: Any) -> tuple[Tensor, Tensor]:
    """(weight [in,out], bias [out]) of a linear layer with a bias."""
    return _weight(mod), mod.bias.detach().contiguous()


def _mlp_weights(seq: nn.Sequential) -> list[tuple[Tensor, Tensor]]:
    return [_linear(m) for m in seq if isinstance(m, nn.Linear)]


def _run_mlp(h: Tensor, layers: list[tuple[Tensor, Tensor]]) -> Tensor:
    last = len(layers) - 1
    for i, (w, b) in enumerate(layers):
        h = torch.addmm(b, h, w)
        if i < last:
            h = h.relu_()
    return h


def fast_supported(model: nn.Module) -> bool:
    """Whether :class:`FastGRN` can run ``model``: a full GRN (not an ablation) with the sum attention."""
    from grnfactory.learn.models import GRN

    return isinstance(model, GRN) and not model.cfg.ablated and getattr(model.agf.conv, "attention", None) == "sum"


class FastGRN:
    """The forward of a trained :class:`~grnfactory.learn.models.GRN` on :class:`FastGraphs`, with the
    GRN's own weights (a snapshot: build a new FastGRN after changing the model). CPU or CUDA,
    following the weights' device.

    ``__call__(graphs)`` → (f [T,6] logits, ik [T,5] logits, go [E,5] ratios, 0 on self-loops), rows
    as ``graphs.movable_index`` and edges as ``graphs.src``, like ``GRN.forward(..., mode="predict")``.
    """

    def __init__(self, model: nn.Module) -> None:
        from grnfactory.learn.models import GRN

        if not fast_supported(model):
            raise ModelError("FastGRN needs a full GRN (no ablation) with the target-aware (sum) attention")
        assert isinstance(model, GRN) and model.ik is not None and model.go is not None
        agf, conv = model.agf, model.agf.conv
        assert isinstance(conv, EdgeGATv2Conv)
        self.device = next(model.parameters()).device
        self.ik = _mlp_weights(model.ik.mlp)
        go = _mlp_weights(model.go.mlp)
        w1, b1 = go[0]
        self.go_w1, self.go_b1 = w1, b1
        self.go_w_t, self.go_w_s = w1[:7].contiguous(), w1[7:].contiguous()  # raw features only
        self.go_relative = model.go.features == "relative"
        self.go_rest = go[1:]
        self.go_sigmoid = model.go.output == "sigmoid"
        self.node_enc, self.edge_enc = _linear(agf.node_enc), _linear(agf.edge_enc)
        self.lin_l, self.lin_r = _linear(conv.lin_l), _linear(conv.lin_r)
        self.lin_e = _weight(conv.lin_e)
        wo, self.bo = _linear(conv.lin_o)
        c = conv.out_channels
        self.wo_x, self.wo_e = wo[:c].contiguous(), wo[c:].contiguous()
        self.att = conv.att.detach().reshape(conv.heads, c).contiguous()
        self.bias = conv.bias.detach()
        self.heads, self.channels, self.slope = conv.heads, c, conv.negative_slope
        self.head = _mlp_weights(agf.head)

    @torch.inference_mode()
    def __call__(self, g: FastGraphs) -> tuple[Tensor, Tensor, Tensor]:
        dev = self.device
        x = torch.from_numpy(g.x).to(dev)
        mi = torch.from_numpy(g.movable_index).to(dev)
        src = torch.from_numpy(g.src).to(dev)
        src_nodes = torch.from_numpy(g.src_nodes).to(dev)
        src_pos = torch.from_numpy(g.src_pos).to(dev)
        tpos = torch.from_numpy(g.tpos).to(dev)
        self_loop = torch.from_numpy(g.kind == EDGE_SELF).to(dev)
        t, e_n = mi.numel(), src.numel()
        h_, c = self.heads, self.channels

        ik = _run_mlp(x[mi], self.ik)
        kappa = torch.sigmoid(ik)
        # GO on blocking edges only; first layer split per node (target part + source part)
        blk = torch.nonzero(~self_loop).squeeze(1)
        if self.go_relative:
            feats = relative_pair_features(x[mi][tpos[blk]], x[src_nodes][src_pos[blk]])
            z = torch.addmm(self.go_b1, feats, self.go_w1).relu_()
        else:
            xt = torch.addmm(self.go_b1, x[mi], self.go_w_t)  # [T,512], target role
            xs = x[src_nodes] @ self.go_w_s  # [U,512], source role
            z = (xt[tpos[blk]] + xs[src_pos[blk]]).relu_()
        zo = _run_mlp(z, self.go_rest)
        rho = torch.sigmoid(zo) if self.go_sigmoid else F.hardtanh(zo, 0.0, 1.0)
        go = torch.zeros(e_n, rho.shape[1], dtype=x.dtype, device=dev)
        go[blk] = rho
        # edge features: [one-hot, v], v = 1 − κ on self-loops, ρ·κ(target) on blocking edges
        k_edge = kappa[tpos]
        v = torch.where(self_loop.unsqueeze(1), 1.0 - k_edge, go * k_edge)
        onehot = torch.stack([~self_loop, self_loop], dim=1).to(x.dtype)
        edge_attr = torch.cat([onehot, v], dim=1)
        # AGF: encoders, then one edge-featured GATv2 step into the movable nodes
        hn = torch.addmm(self.node_enc[1], x, self.node_enc[0]).relu_()  # [N,C]; cheap (7 inputs)
        he = torch.addmm(self.edge_enc[1], edge_attr, self.edge_enc[0]).relu_()
        xl = torch.addmm(self.lin_l[1], hn[src_nodes], self.lin_l[0]).view(-1, h_, c)  # sources only
        xr = torch.addmm(self.lin_r[1], hn[mi], self.lin_r[0]).view(-1, h_, c)
        ee = (he @ self.lin_e).view(-1, h_, c)
        xj = xl[src_pos]
        zz = F.leaky_relu(xr[tpos] + xj + ee, self.slope)
        score = (zz * self.att).sum(dim=-1)  # [E,H]
        # segment softmax over the edges of each target (PyG's softmax, same constants)
        smax = torch.full((t, h_), float("-inf"), dtype=x.dtype, device=dev)
        smax = smax.scatter_reduce(0, tpos.unsqueeze(1).expand(-1, h_), score, "amax", include_self=True)
        ex = (score - smax[tpos]).exp()
        den = torch.zeros((t, h_), dtype=x.dtype, device=dev).index_add_(0, tpos, ex)
        alpha = (ex / (den[tpos] + 1e-16)).unsqueeze(-1)
        agg_x = torch.zeros((t, h_, c), dtype=x.dtype, device=dev).index_add_(0, tpos, alpha * xj)
        agg_e = torch.zeros((t, h_, c), dtype=x.dtype, device=dev).index_add_(0, tpos, alpha * ee)
        out = agg_x.view(-1, c) @ self.wo_x
        out = torch.addmm(out, agg_e.view(-1, c), self.wo_e).add_(self.bo)
        out = F.leaky_relu(out, self.slope).view(t, h_ * c) + self.bias
        f = _run_mlp(out, self.head)
        return f, ik, go


class Predictor:
    """Probabilities of a trained model for many scenes at once (the inference API).

    ``model``: a GRN (fast path) or a baseline (reference path). ``robot`` picks the planning frame
    (PR2 arms). :meth:`run` → (graphs, f_prob [T,6], ik_prob [T,5] or None, go [E,5] or None).
    """

    def __init__(self, model: nn.Module, robot: str | None = None) -> None:
        from grnfactory.learn.graph import planning_frame

        model.eval()
        self.model, self.robot = model, robot
        self.transform = planning_frame(robot) if robot else None
        self.fast = FastGRN(model) if fast_supported(model) else None

    @torch.inference_mode()
    def run(self, scenes: Sequence[Scene]) -> tuple[FastGraphs, np.ndarray, np.ndarray | None, np.ndarray | None]:
        g = scene_graphs(scenes, self.transform)
        if self.fast is not None:
            f, ik, go = self.fast(g)
            return g, torch.sigmoid(f).cpu().numpy(), torch.sigmoid(ik).cpu().numpy(), go.cpu().numpy()
        from grnfactory.learn.graph import build_graph
        from grnfactory.learn.models import GRN
        from grnfactory.learn.store import GraphStore

        dev = next(self.model.parameters()).device
        store = GraphStore.from_graphs([build_graph(s, None, self.transform) for s in scenes], self.robot or "unknown")
        b = store.batch(np.arange(len(scenes))).to(dev)
        out = self.model(b, mode="predict") if isinstance(self.model, GRN) else self.model(b)
        ikp = torch.sigmoid(out.ik).cpu().numpy() if out.ik is not None else None
        gop = out.go.cpu().numpy() if out.go is not None else None
        return g, torch.sigmoid(out.f).cpu().numpy(), ikp, gop
