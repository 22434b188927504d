"""Box-symmetry augmentation (paper §4.5, formats.md §3): quarter turns with the dimension switch.

One *quarter turn* of a box node is the dimension switch: ``l ↔ w`` and ``θ += π/2`` (mod 2π) — the
same physical box, its local frame turned by +90° about z. The π rotation is two quarter turns
(``l, w`` back in place, ``θ += π``). A turn count ``k ∈ {0,1,2,3}`` per node covers both.

Grasp-type labels are attached to the object's local axes (Front +x, Left +y, Rear −x, Right −y,
Top +z), so one quarter turn of a movable object relabels its sides (new local +x = old +y, …):

    Front ← Left, Rear ← Right, Right ← Front, Left ← Rear, Top unchanged.

The permutation applies to F (grasp part), IK, GO labels (by the edge's *target*) and their masks.
Edges do not change: the neighbour rule uses max(l, w) and centre distances only.

Unlike the published code, which turns all movable objects together and all fixed ones together,
every non-base node draws its own k here (each box is symmetric on its own, so this is equally
valid and gives more variety). ``base`` is never turned, as in the published code.
"""

from __future__ import annotations

import math

import torch

from grnfactory.labels import GRASP_TYPES

#: new[i] = old[QUARTER_TURN[i]] in GRASP_TYPES order (Top, Front, Rear, Right, Left)
QUARTER_TURN: tuple[int, ...] = tuple(GRASP_TYPES.index(g) for g in ("Top", "Left", "Right", "Front", "Rear"))


def _turn_tables() -> torch.Tensor:
    tables = [list(range(len(GRASP_TYPES)))]
    for _ in range(3):
        tables.append([tables[-1][i] for i in QUARTER_TURN])
    return torch.tensor(tables, dtype=torch.long)


TURN_PERMS: torch.Tensor = _turn_tables()  #: [4, 5]; row k = the permutation after k quarter turns


def inverse_turns(k: torch.Tensor) -> torch.Tensor:
    """The turn counts that undo ``k``."""
    return (-k) % 4


def turn_nodes(x: torch.Tensor, k: torch.Tensor) -> torch.Tensor:
    """Node features after ``k`` quarter turns. Shapes: x [N,7] (l, w, h, x, y, z, θ), k [N] long → [N,7]."""
    out = x.clone()
    odd = (k % 2) == 1
    out[odd, 0], out[odd, 1] = x[odd, 1], x[odd, 0]
    out[:, 6] = torch.remainder(x[:, 6] + k.to(x.dtype) * (math.pi / 2), 2 * math.pi)
    return out


def turn_grasp_labels(labels: torch.Tensor, k: torch.Tensor) -> torch.Tensor:
    """Per-type labels after ``k`` quarter turns of their object.

    Shapes: labels [M,5] (GRASP_TYPES order) or [M,6] (action first, then the 5 types); k [M] long.
    Works for any dtype (labels, masks, predictions).
    """
    perm = TURN_PERMS.to(labels.device)[k]  # [M,5]
    if labels.shape[1] == len(GRASP_TYPES):
        return labels.gather(1, perm)
    if labels.shape[1] == len(GRASP_TYPES) + 1:
        return torch.cat([labels[:, :1], labels[:, 1:].gather(1, perm)], dim=1)
    raise ValueError(f"expected 5 or 6 label columns, got {labels.shape[1]}")


def random_turns(n: int, frozen: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
    """[n] turn counts uniform in 0..3, 0 where ``frozen`` ([n] bool, e.g. the base) is True."""
    k = torch.randint(0, 4, (n,), generator=generator)
    return torch.where(frozen, torch.zeros_like(k), k)
