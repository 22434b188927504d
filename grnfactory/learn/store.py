"""Many scene graphs concatenated into flat arrays, for fast batching without per-graph collation.

Each scene's nodes and edges are contiguous; ``node_ptr`` / ``edge_ptr`` / ``sup_ptr`` ([S+1]) give
their ranges, and edge indices are global node indices. A batch of scenes is gathered with vectorised
range arithmetic (no Python loop over scenes or edges) into a :class:`GraphBatch` of torch tensors,
which is what every model consumes (a PyG-style disjoint union: ``batch.node_scene`` is the
``batch`` vector of PyG).
"""

from __future__ import annotations

import hashlib
from collections import defaultdict
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from grnfactory.errors import DatasetError
from grnfactory.labels import ObjectAnnotation
from grnfactory.learn.graph import EDGE_SELF, Noise, SceneGraph, build_graph, planning_frame
from grnfactory.progress import tqdm


@dataclass
class GraphBatch:
    """A disjoint union of scene graphs as tensors. N nodes, E GRN edges, B support edges, T movable.

    Attributes: x [N,7] float32; movable [N] bool; is_base [N] bool; node_scene [N] long (0..S−1);
    movable_index [T] long; edge_index [2,E] long; edge_kind [E] int8; sup_edge_index [2,B];
    sup_edge_kind [B]; f, f_mask [N,6]; ik, ik_mask [N,5]; go, go_mask [E,5]; scenes [S] (store rows).
    """

    x: torch.Tensor
    movable: torch.Tensor
    is_base: torch.Tensor
    node_scene: torch.Tensor
    movable_index: torch.Tensor
    edge_index: torch.Tensor
    edge_kind: torch.Tensor
    sup_edge_index: torch.Tensor
    sup_edge_kind: torch.Tensor
    f: torch.Tensor
    f_mask: torch.Tensor
    ik: torch.Tensor
    ik_mask: torch.Tensor
    go: torch.Tensor
    go_mask: torch.Tensor
    scenes: np.ndarray

    def to(self, device: str | torch.device) -> GraphBatch:
        moved: dict[str, Any] = {
            k: (v.to(device) if isinstance(v, torch.Tensor) else v) for k, v in self.__dict__.items()
        }
        return GraphBatch(**moved)


def _ranges(ptr: np.ndarray, sel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Concatenated index ranges ptr[s]:ptr[s+1] for s in sel, and their lengths."""
    starts = ptr[sel]
    lens = ptr[sel + 1] - starts
    offsets = np.repeat(starts - (np.cumsum(lens) - lens), lens)
    return offsets + np.arange(int(lens.sum())), lens


@dataclass
class GraphStore:
    """Flat arrays of S scene graphs (see module docstring). Build with :meth:`from_graphs`."""

    robot: str
    scene_ids: list[str]
    object_ids: list[tuple[str, ...]]
    node_ptr: np.ndarray
    edge_ptr: np.ndarray
    sup_ptr: np.ndarray
    x: np.ndarray
    movable: np.ndarray
    is_base: np.ndarray
    edge_index: np.ndarray
    edge_kind: np.ndarray
    sup_edge_index: np.ndarray
    sup_edge_kind: np.ndarray
    f: np.ndarray
    f_mask: np.ndarray
    ik: np.ndarray
    ik_mask: np.ndarray
    go: np.ndarray
    go_mask: np.ndarray
    info: dict = field(default_factory=dict)

    @property
    def n_scenes(self) -> int:
        return len(self.scene_ids)

    @staticmethod
    def from_graphs(graphs: list[SceneGraph], robot: str, info: dict | None = None) -> GraphStore:
        if not graphs:
            raise DatasetError("no labelled scenes to build a dataset from")
        n = np.array([g.n_nodes for g in graphs])
        e = np.array([g.n_edges for g in graphs])
        b = np.array([g.sup_edge_index.shape[1] for g in graphs])
        node_ptr = np.concatenate([[0], np.cumsum(n)]).astype(np.int64)
        shift_e = np.repeat(node_ptr[:-1], e)
        shift_b = np.repeat(node_ptr[:-1], b)
        info = dict(info or {})
        info.setdefault("go_mass", float(sum(g.go_mass for g in graphs)))
        info.setdefault("go_covered", float(sum(g.go_covered for g in graphs)))
        return GraphStore(
            robot=robot,
            scene_ids=[g.scene_id for g in graphs],
            object_ids=[g.object_ids for g in graphs],
            node_ptr=node_ptr,
            edge_ptr=np.concatenate([[0], np.cumsum(e)]).astype(np.int64),
            sup_ptr=np.concatenate([[0], np.cumsum(b)]).astype(np.int64),
            x=np.concatenate([g.x for g in graphs]).astype(np.float32),
            movable=np.concatenate([g.movable for g in graphs]),
            is_base=np.concatenate([g.is_base for g in graphs]),
            edge_index=np.concatenate([g.edge_index for g in graphs], axis=1) + shift_e,
            edge_kind=np.concatenate([g.edge_kind for g in graphs]),
            sup_edge_index=np.concatenate([g.sup_edge_index for g in graphs], axis=1) + shift_b,
            sup_edge_kind=np.concatenate([g.sup_edge_kind for g in graphs]),
            f=np.concatenate([g.f for g in graphs]),
            f_mask=np.concatenate([g.f_mask for g in graphs]),
            ik=np.concatenate([g.ik for g in graphs]),
            ik_mask=np.concatenate([g.ik_mask for g in graphs]),
            go=np.concatenate([g.go for g in graphs]),
            go_mask=np.concatenate([g.go_mask for g in graphs]),
            info=info,
        )

    def batch(self, scenes: np.ndarray | Iterable[int]) -> GraphBatch:
        """The disjoint union of the given store rows (in that order) as tensors."""
        sel = np.asarray(scenes, dtype=np.int64)
        nodes, nlens = _ranges(self.node_ptr, sel)
        new_start = np.cumsum(nlens) - nlens
        edges, elens = _ranges(self.edge_ptr, sel)
        sups, blens = _ranges(self.sup_ptr, sel)
        edge_index = self.edge_index[:, edges] + np.repeat(new_start - self.node_ptr[sel], elens)
        sup_index = self.sup_edge_index[:, sups] + np.repeat(new_start - self.node_ptr[sel], blens)
        movable = self.movable[nodes]
        t = torch.from_numpy
        return GraphBatch(
            x=t(self.x[nodes]),
            movable=t(movable),
            is_base=t(self.is_base[nodes]),
            node_scene=t(np.repeat(np.arange(len(sel)), nlens)),
            movable_index=t(np.flatnonzero(movable)),
            edge_index=t(edge_index),
            edge_kind=t(self.edge_kind[edges]),
            sup_edge_index=t(sup_index),
            sup_edge_kind=t(self.sup_edge_kind[sups]),
            f=t(self.f[nodes]),
            f_mask=t(self.f_mask[nodes]),
            ik=t(self.ik[nodes]),
            ik_mask=t(self.ik_mask[nodes]),
            go=t(self.go[edges]),
            go_mask=t(self.go_mask[edges]),
            scenes=sel,
        )

    def subset(self, rows: np.ndarray | Iterable[int]) -> GraphStore:
        """A store of the given scene rows (in that order); ``info`` is copied, GO mass not recomputed."""
        sel = np.asarray(rows, dtype=np.int64)
        nodes, nlens = _ranges(self.node_ptr, sel)
        edges, elens = _ranges(self.edge_ptr, sel)
        sups, blens = _ranges(self.sup_ptr, sel)
        new_start = np.cumsum(nlens) - nlens
        shift = new_start - self.node_ptr[sel]
        ptr = lambda lens: np.concatenate([[0], np.cumsum(lens)]).astype(np.int64)  # noqa: E731
        return GraphStore(
            robot=self.robot,
            scene_ids=[self.scene_ids[i] for i in sel],
            object_ids=[self.object_ids[i] for i in sel],
            node_ptr=ptr(nlens),
            edge_ptr=ptr(elens),
            sup_ptr=ptr(blens),
            x=self.x[nodes],
            movable=self.movable[nodes],
            is_base=self.is_base[nodes],
            edge_index=self.edge_index[:, edges] + np.repeat(shift, elens),
            edge_kind=self.edge_kind[edges],
            sup_edge_index=self.sup_edge_index[:, sups] + np.repeat(shift, blens),
            sup_edge_kind=self.sup_edge_kind[sups],
            f=self.f[nodes],
            f_mask=self.f_mask[nodes],
            ik=self.ik[nodes],
            ik_mask=self.ik_mask[nodes],
            go=self.go[edges],
            go_mask=self.go_mask[edges],
            info=dict(self.info),
        )

    def blocking_pairs(self) -> np.ndarray:
        """[E] bool: the labelled blocking edges, i.e. the GO training pairs."""
        return (self.edge_kind != EDGE_SELF) & self.go_mask.any(axis=1)

    def fingerprint(self) -> str:
        """sha256 over scene ids, node features, edges and every label and mask (content, not paths)."""
        h = hashlib.sha256()
        h.update(self.robot.encode())
        h.update("\n".join(self.scene_ids).encode())
        for a in (
            self.node_ptr,
            self.edge_ptr,
            self.x,
            self.edge_index,
            self.edge_kind,
            self.f,
            self.f_mask,
            self.ik,
            self.ik_mask,
            self.go,
            self.go_mask,
        ):
            h.update(np.ascontiguousarray(a).tobytes())
        return h.hexdigest()

    def summary(self) -> dict:
        """Counts for logs and checkpoints."""
        return {
            "scenes": self.n_scenes,
            "nodes": int(self.x.shape[0]),
            "movable": int(self.movable.sum()),
            "labelled_objects": int(self.ik_mask.any(axis=1).sum()),
            "edges": int(self.edge_index.shape[1]),
            "blocking_edges": int((self.edge_kind != EDGE_SELF).sum()),
            "go_coverage": (self.info["go_covered"] / self.info["go_mass"]) if self.info.get("go_mass") else None,
            **{k: v for k, v in self.info.items() if k not in ("go_mass", "go_covered")},
        }


def load_store(
    root: Path, robot: str, split: str, progress: bool = True, limit: int | None = None, noise: Noise | None = None
) -> GraphStore:
    """Read ``split`` of a grnfactory dataset directory and its ``robot`` labels into a GraphStore.

    Scenes without any label row are skipped (counted in ``info['unlabelled_scenes']``); movable
    objects without a row are kept as nodes with every mask False. For robots whose planning frame
    differs from the scene frame (PR2 arms) the poses are re-expressed in it (graph.planning_frame).
    ``noise`` (test-time perception noise, :class:`~grnfactory.learn.graph.Noise`) perturbs the node
    features before the graphs are built. Raises DatasetError for a label row of another robot, or of an object or scene the split lacks.
    """
    from grnfactory.dataset.reader import Dataset

    root = Path(root)
    ds = Dataset(root)  # checked reads: listed shards, checksums, stale labels, ids, numbers
    by_scene: dict[str, dict[str, ObjectAnnotation]] = defaultdict(dict)
    n_rows = n_error = 0
    for a in ds.iter_annotations(robot, split):
        if a.robot != robot:
            raise DatasetError(f"{root}: label row {a.scene_id}/{a.object_id} is for robot {a.robot!r}, not {robot!r}")
        by_scene[a.scene_id][a.object_id] = a
        n_rows += 1
        n_error += a.status.value != "ok"
    transform = planning_frame(robot)
    graphs: list[SceneGraph] = []
    seen: set[str] = set()
    unlabelled = 0
    for scene in tqdm(ds.iter_scenes(split), desc=f"graphs {split}", unit="scene", disable=not progress, leave=False):
        seen.add(scene.scene_id)
        labels = by_scene.get(scene.scene_id)
        if not labels:
            unlabelled += 1
            continue
        graphs.append(build_graph(scene, labels, transform, noise))
        if limit is not None and len(graphs) >= limit:
            break
    if limit is None:
        orphans = sorted(set(by_scene) - seen)
        if orphans:
            raise DatasetError(
                f"{root}: {len(orphans)} labelled scenes are missing from split {split!r} (e.g. {orphans[0]})"
            )
    if not graphs:
        raise DatasetError(f"{root}: split {split!r} has no labelled scenes for robot {robot!r}")
    info = {
        "root": str(root),
        "split": split,
        "label_rows": n_rows,
        "error_rows": n_error,
        "unlabelled_scenes": unlabelled,
        "planning_frame": None if transform is None else transform.tolist(),
    }
    if noise is not None:
        info["noise"] = {"dim_std_m": noise.dim_std, "angle_std_deg": noise.angle_std, "seed": noise.seed}
    return GraphStore.from_graphs(graphs, robot, info)
