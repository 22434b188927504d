"""Scene + labels → scene graph (pure numpy, vectorised; no torch here).

Graph (paper §4.1, formats.md §3), for a scene of N objects in scene order (base first, movable last):

- **Nodes**: every object. Features ``x = [l, w, h, x, y, z, θ]`` (m, m, m, m, m, m, rad) in the robot
  (planning) frame, θ = yaw mod 2π. No normalisation, as in the published code.
- **Edges** (source → target), only into **movable** targets, grouped by target in node order and,
  per target, self-loop, support, then proximity sources in node order:

  ====================  =========  ==========  ===============================================
  kind                  code       one-hot     meaning
  ====================  =========  ==========  ===============================================
  self-loop u→u         0 (SELF)   [0, 1]      carries the IK feature 1 − κ
  support  s→u          1          [1, 0]      ``frame_id`` of u, whatever the distance (base too)
  proximity n→u         2          [1, 0]      the neighbour rule below
  ====================  =========  ==========  ===============================================

  Support and proximity edges are the *blocking* edges: they carry the GO feature ρ and are the GO
  pairs. The one-hot has two entries, as in the paper and the published code.

**The neighbour rule** (one rule for the graph AND the GO pairs; formats.md §2.3): n is a proximity
neighbour of u iff ``‖c_u[:2] − c_n[:2]‖ ≤ (max(l_u, w_u) + max(l_n, w_n) + K) / 2`` with K = 0.6 m —
the published code's test on the xy centre distance (the paper's App. A writes cylinder radii + K). n
is never u itself, u's support (linked by the support edge anyway) or ``base``. Candidates are fixed
and movable. The rule is invariant under the l↔w switch and rotations, so augmentation keeps edges.
Unlike the published code, GO pairs are exactly the blocking edges (support included, xy distance),
so the GO module is trained on the pairs it later predicts.

**Labels and masks** (masks say which entries enter losses and metrics):

- ``f [N,6]`` = [F_a, Top, Front, Rear, Right, Left]; ``f_mask`` False for fixed nodes, for objects
  without a label row or with an error row, for F_a of an ``action_undecided`` object, and for a
  grasp type that is ``undecided`` (only planner timeouts: neither feasible nor infeasible).
- ``ik [N,5]``; ``ik_mask`` False for fixed, missing and error rows (IK is computed for every
  candidate, so undecided types keep their IK label).
- ``go [E,5]`` = ρ_g(target, source) = obstructor count / grasps_tried
  (:meth:`GraspTypeLabels.obstruction_ratio`) on blocking edges; ``go_mask`` False on self-loops and
  for missing/error targets. No IK mask: a stage-1 (gripper-alone) obstruction is recorded whether
  or not the grasp has an IK solution, so ρ is defined for every type.
"""

from __future__ import annotations

import importlib.util
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from grnfactory.errors import DatasetError, ModelError
from grnfactory.labels import GRASP_TYPES, AnnotationStatus, ObjectAnnotation
from grnfactory.scene import BASE_ID, WORLD_FRAME, Scene

NEIGHBOUR_K = 0.6  #: metres; the published constant (twice the last-link length, paper App. A)
EDGE_SELF, EDGE_SUPPORT, EDGE_PROXIMITY = 0, 1, 2
#: support-hierarchy edges of the F-GCN / F-GAT baselines (formats.md §4)
SUP_SELF, SUP_UP, SUP_DOWN = 0, 1, 2
N_TYPES = len(GRASP_TYPES)
TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class SceneGraph:
    """One scene as arrays. Shapes: N nodes, E GRN edges, B baseline (support-hierarchy) edges.

    Attributes:
        scene_id, object_ids: identity; object_ids[i] is node i.
        x: [N,7] float64 node features [l, w, h, x, y, z, θ] (m, rad; θ in [0, 2π)).
        movable: [N] bool. is_base: [N] bool.
        frame_index: [N] int64 node index of the support, −1 for the world root.
        edge_index: [2,E] int64 (row 0 = source, row 1 = target). edge_kind: [E] int8 (EDGE_*).
        sup_edge_index: [2,B] int64 and sup_edge_kind: [B] int8 (SUP_*), the baselines' graph.
        f, f_mask: [N,6] float32 / bool. ik, ik_mask: [N,5]. go, go_mask: [E,5].
        go_mass, go_covered: total obstruction ratio mass of the labels, and the part that lies on
            a blocking edge (obstructors outside the neighbourhood get no edge; diagnostics).
    """

    scene_id: str
    object_ids: tuple[str, ...]
    x: np.ndarray
    movable: np.ndarray
    is_base: np.ndarray
    frame_index: np.ndarray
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
    go_mass: float = 0.0
    go_covered: float = 0.0

    @property
    def n_nodes(self) -> int:
        return int(self.x.shape[0])

    @property
    def n_edges(self) -> int:
        return int(self.edge_index.shape[1])


def planning_frame(robot: str) -> np.ndarray | None:
    """The robot's ``scene_to_planning_frame`` (4x4), or None when it is the identity.

    Hook for PR2 arms, whose scenes are stored in ``base_footprint`` but learned in the arm's frame.
    Uses :mod:`grnfactory.robots` when that package exists (None otherwise: scenes are then taken to be
    in the robot frame already, which holds for panda).
    """
    if importlib.util.find_spec("grnfactory.robots") is None:
        return None
    from grnfactory.robots import get_robot

    t = np.asarray(get_robot(robot).scene_to_planning_frame, dtype=np.float64)
    return None if np.allclose(t, np.eye(4)) else t


def node_features(scene: Scene, transform: np.ndarray | None = None) -> np.ndarray:
    """[N,7] node features of ``scene``; ``transform`` (4x4, a rotation about z plus a translation)
    re-expresses the poses in another frame first: p' = T·p, θ' = θ + atan2(T[1,0], T[0,0])."""
    dims = np.array([o.dimensions for o in scene.objects], dtype=np.float64).reshape(-1, 3)
    pose = np.array([o.abs_pose.as_tuple() for o in scene.objects], dtype=np.float64).reshape(-1, 4)
    if transform is not None:
        t = np.asarray(transform, dtype=np.float64)
        if t.shape != (4, 4) or not np.allclose(t[2, :3], [0, 0, 1]) or not np.allclose(t[:2, 2], 0):
            raise ModelError("planning-frame transform must be a 4x4 rotation about z plus a translation")
        pose = np.concatenate(
            [pose[:, :3] @ t[:3, :3].T + t[:3, 3], pose[:, 3:] + math.atan2(t[1, 0], t[0, 0])], axis=1
        )
    x = np.concatenate([dims, pose], axis=1)
    x[:, 6] = np.mod(x[:, 6], TWO_PI)
    return x


@dataclass(frozen=True)
class Noise:
    """Test-time perception noise (paper Table 7): zero-mean Gaussians with std ``dim_std`` (m) on
    the dimensions l, w, h and the positions x, y, z, and ``angle_std`` (degrees) on the yaw, of
    every object except ``base`` (the robot's own reference). Dimensions are kept ≥ 1 mm. Each scene
    draws from its own generator seeded by (``seed``, crc32 of its id), so results do not depend on
    the scene order or on batching. Applied to the node features before the edges are built: the
    graph is the one a noisy perception would give; labels stay those of the true scene."""

    dim_std: float
    angle_std: float
    seed: int = 0

    def __post_init__(self) -> None:
        for name, v in (("dimension/position std", self.dim_std), ("angle std", self.angle_std)):
            if not (math.isfinite(v) and v >= 0):
                raise ModelError(f"noise {name} must be a finite number >= 0, not {v!r}")
        if self.seed < 0:
            raise ModelError(f"noise seed must be >= 0, not {self.seed}")

    @staticmethod
    def parse(text: str, seed: int = 0) -> Noise:
        """``"DIM_STD,ANGLE_STD"`` (metres, degrees), e.g. ``"0.01,1"``."""
        parts = text.split(",")
        try:
            if len(parts) != 2:
                raise ValueError
            dim, ang = (float(p) for p in parts)
        except ValueError:
            raise ModelError(f"--noise wants DIM_STD,ANGLE_STD (metres, degrees), e.g. 0.01,1; not {text!r}") from None
        return Noise(dim, ang, seed)

    def apply(self, scene_id: str, x: np.ndarray, is_base: np.ndarray) -> np.ndarray:
        """Noisy copy of node features ``x`` [N,7] (see the class docstring)."""
        import zlib

        rng = np.random.default_rng([self.seed, zlib.crc32(scene_id.encode())])
        z = rng.standard_normal((x.shape[0], 7))
        y = x.copy()
        k = ~is_base
        y[k, :6] += self.dim_std * z[k, :6]
        y[k, :3] = np.maximum(y[k, :3], 1e-3)
        y[k, 6] = np.mod(y[k, 6] + math.radians(self.angle_std) * z[k, 6], TWO_PI)
        return y


def neighbour_matrix(x: np.ndarray, frame_index: np.ndarray, movable: np.ndarray, is_base: np.ndarray) -> np.ndarray:
    """[N,N] bool, ``m[s, t]`` = s is a proximity neighbour of movable target t (the rule above)."""
    n = x.shape[0]
    radius = np.maximum(x[:, 0], x[:, 1])
    threshold = (radius[:, None] + radius[None, :] + NEIGHBOUR_K) / 2.0
    d = np.hypot(x[:, None, 3] - x[None, :, 3], x[:, None, 4] - x[None, :, 4])
    m = d <= threshold
    m[np.arange(n), np.arange(n)] = False
    m[is_base, :] = False
    m[:, ~movable] = False
    targets = np.flatnonzero(movable & (frame_index >= 0))
    m[frame_index[targets], targets] = False
    return m


def grn_edges(
    x: np.ndarray, frame_index: np.ndarray, movable: np.ndarray, is_base: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """GRN edges: ([2,E] source/target, [E] kind), ordered by (target, kind, source)."""
    tgt_self = np.flatnonzero(movable)
    tgt_sup = tgt_self[frame_index[tgt_self] >= 0]
    src_prox, tgt_prox = np.nonzero(neighbour_matrix(x, frame_index, movable, is_base))
    src = np.concatenate([tgt_self, frame_index[tgt_sup], src_prox])
    tgt = np.concatenate([tgt_self, tgt_sup, tgt_prox])
    kind = np.concatenate(
        [np.full(len(tgt_self), EDGE_SELF), np.full(len(tgt_sup), EDGE_SUPPORT), np.full(len(tgt_prox), EDGE_PROXIMITY)]
    ).astype(np.int8)
    order = np.lexsort((src, kind, tgt))
    return np.stack([src[order], tgt[order]]).astype(np.int64), kind[order]


def support_edges(frame_index: np.ndarray, movable: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The F-GCN / F-GAT graph (formats.md §4): child↔parent along ``frame_id`` (one-hot [1,0] child→parent,
    [0,1] parent→child), self-loops ([0,0]) on movable objects, no proximity edges. Holders whose
    frame is the base thereby connect to the base."""
    child = np.flatnonzero(frame_index >= 0)
    parent = frame_index[child]
    selfs = np.flatnonzero(movable)
    src = np.concatenate([selfs, child, parent])
    tgt = np.concatenate([selfs, parent, child])
    kind = np.concatenate(
        [np.full(len(selfs), SUP_SELF), np.full(len(child), SUP_UP), np.full(len(child), SUP_DOWN)]
    ).astype(np.int8)
    order = np.lexsort((src, kind, tgt))
    return np.stack([src[order], tgt[order]]).astype(np.int64), kind[order]


def build_graph(
    scene: Scene,
    annotations: Mapping[str, ObjectAnnotation] | None = None,
    transform: np.ndarray | None = None,
    noise: Noise | None = None,
) -> SceneGraph:
    """The scene graph of ``scene`` with labels from ``annotations`` (object id → record; may be
    empty or None for an unlabeled scene, then every mask is False); ``noise`` perturbs the node
    features (and thereby the edges) but not the labels.

    Raises DatasetError if an annotation names an object that is not a movable object of the scene.
    """
    ids = tuple(o.id for o in scene.objects)
    index = {oid: i for i, oid in enumerate(ids)}
    n = len(ids)
    x = node_features(scene, transform)
    movable = np.array([not o.fixed for o in scene.objects], dtype=bool)
    is_base = np.array([oid == BASE_ID for oid in ids], dtype=bool)
    try:
        frame_index = np.array(
            [-1 if o.frame_id == WORLD_FRAME else index[o.frame_id] for o in scene.objects], dtype=np.int64
        )
    except KeyError as exc:
        raise DatasetError(f"{scene.scene_id}: unknown support frame {exc.args[0]!r}") from None
    if noise is not None:
        x = noise.apply(scene.scene_id, x, is_base)
    edge_index, edge_kind = grn_edges(x, frame_index, movable, is_base)
    sup_index, sup_kind = support_edges(frame_index, movable)

    f = np.zeros((n, 1 + N_TYPES), np.float32)
    f_mask = np.zeros((n, 1 + N_TYPES), bool)
    ik = np.zeros((n, N_TYPES), np.float32)
    ik_mask = np.zeros((n, N_TYPES), bool)
    # ratio[t, s, g]: rho_g(t, s) for labelled movable targets t; gathered onto edges below.
    ratio = np.zeros((n, n, N_TYPES), np.float32)
    labelled = np.zeros(n, bool)
    mass = 0.0
    for oid, a in (annotations or {}).items():
        i = index.get(oid)
        if i is None or not movable[i]:
            raise DatasetError(f"{scene.scene_id}: label row for {oid!r}, which is not a movable object of the scene")
        if a.status is not AnnotationStatus.OK:
            continue  # error rows: every mask stays False
        labelled[i] = True
        f[i] = a.feasible_vector()
        f_mask[i] = [not a.action_undecided] + [not t.undecided for t in a.types]
        ik[i] = a.ik_vector()
        ik_mask[i] = True
        for g, t in enumerate(a.types):
            for obstructor, count in t.obstructors:
                mass += count / t.grasps_tried
                j = index.get(obstructor)
                if j is not None:
                    ratio[i, j, g] = count / t.grasps_tried
    src, tgt = edge_index
    blocking = edge_kind != EDGE_SELF
    go = np.where(blocking[:, None], ratio[tgt, src], 0.0).astype(np.float32)
    go_mask = np.repeat((blocking & labelled[tgt])[:, None], N_TYPES, axis=1)
    return SceneGraph(
        scene_id=scene.scene_id,
        object_ids=ids,
        x=x,
        movable=movable,
        is_base=is_base,
        frame_index=frame_index,
        edge_index=edge_index,
        edge_kind=edge_kind,
        sup_edge_index=sup_index,
        sup_edge_kind=sup_kind,
        f=f,
        f_mask=f_mask,
        ik=ik,
        ik_mask=ik_mask,
        go=go,
        go_mask=go_mask,
        go_mass=float(mass),
        go_covered=float(go[go_mask].sum()),
    )
