"""``generate_scene``: one scene from a recipe, a pure function of (recipe, split, index, seed).

Procedure (paper App. B): the base; structures sampled one by one (type, dimensions, pose facing the
robot, collision-checked as a whole); movable boxes placed with the recipe's mix of samplers (random,
proximity, underneath), each collision-checked; finally fixed obstacles. Every box is checked with
the exact fcl test of :mod:`grnfactory.generate.boxes` against everything placed before it and the
robot's keep-out volume, and against the workspace limits. A structure or object that cannot be
placed within ``recipe.max_tries`` restarts the scene (same random stream); after
``recipe.max_scene_tries`` restarts generation raises GenerationError naming recipe and scene.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from grnfactory.errors import GenerationError
from grnfactory.generate.boxes import BoxWorld, footprint_corners, inside_rect
from grnfactory.generate.structures import (
    Cover,
    StructureShape,
    make_bar,
    make_basket,
    make_counter,
    make_rack,
)
from grnfactory.recipes import Recipe
from grnfactory.scene import BASE_ID, WORLD_FRAME, ObjectKind, Placement, Pose, Scene, SceneObject

SPLIT_CODES = {"train": 0, "val": 1, "test": 2}


def scene_seed(recipe: Recipe, split: str, index: int, seed: int | None = None) -> int:
    """The 63-bit seed of scene ``index`` of ``split``: SeedSequence over (split seed, split, index)."""
    if split not in SPLIT_CODES:
        raise GenerationError(f"unknown split {split!r}; known: train, val, test")
    if seed is None:
        if split not in recipe.splits:
            raise GenerationError(f"recipe {recipe.name!r} has no split {split!r}")
        seed = recipe.splits[split].seed
    ss = np.random.SeedSequence(entropy=int(seed), spawn_key=(SPLIT_CODES[split], int(index)))
    a, b = (int(v) for v in ss.generate_state(2, np.uint32))
    return ((a << 32) | b) & ((1 << 63) - 1)


@dataclass
class _Rec:
    """A box being assembled: absolute pose and bookkeeping, turned into a SceneObject at the end."""

    id: str
    kind: ObjectKind
    dims: tuple[float, float, float]
    pose: Pose  # absolute
    frame: str
    support: bool
    structure: str | None = None
    placement: Placement | None = None


@dataclass(frozen=True)
class _Surface:
    id: str
    x: float
    y: float
    yaw: float
    hx: float
    hy: float
    top: float
    is_base: bool = False


class _Retry(Exception):
    """This attempt of the scene failed; start it again from the same random stream."""

    def __init__(self, what: str) -> None:
        self.what = what


class _SceneBuilder:
    def __init__(self, recipe: Recipe, rng: np.random.Generator) -> None:
        self.r = recipe
        self.rng = rng
        self.world = BoxWorld()
        self.fixed: list[_Rec] = []
        self.movable: list[_Rec] = []
        self.obstacles: list[_Rec] = []
        self.surfaces: list[_Surface] = []
        self.covers: list[tuple[_Surface, _Surface, float]] = []  # (above, floor, clear)
        bl, bw, bh = recipe.base.dimensions
        base = _Rec(BASE_ID, ObjectKind.BASE, (bl, bw, bh), Pose(0.0, 0.0, -bh / 2, 0.0), WORLD_FRAME, True)
        self.fixed.append(base)
        self.world.add((0.0, 0.0, -bh / 2), (bl / 2, bw / 2, bh / 2), 0.0)
        self.base_surface = _Surface(BASE_ID, 0.0, 0.0, 0.0, bl / 2, bw / 2, 0.0, is_base=True)
        self.surfaces.append(self.base_surface)
        lo, hi = np.array(recipe.keepout.min), np.array(recipe.keepout.max)
        self.world.add(tuple((lo + hi) / 2), tuple(np.maximum((hi - lo) / 2, 1e-6)), 0.0)

    # --- checks -------------------------------------------------------------------------------
    def _in_workspace(self, x: float, y: float, z: float, yaw: float, dims: tuple[float, float, float]) -> bool:
        ws = self.r.workspace
        if z + dims[2] / 2 > ws.z_max:
            return False
        corners = footprint_corners(x, y, yaw, dims[0] / 2, dims[1] / 2)
        return bool(np.all(np.abs(corners) <= ws.half_extent_xy))

    def _free(self, x: float, y: float, z: float, yaw: float, dims: tuple[float, float, float]) -> bool:
        return not self.world.collides((x, y, z), (dims[0] / 2, dims[1] / 2, dims[2] / 2), yaw)

    # --- structures ---------------------------------------------------------------------------
    def add_structures(self) -> None:
        spec = self.r.structures
        n = int(self.rng.integers(spec.min, spec.max + 1))
        counts: dict[str, int] = {}
        min_clear = self.r.movable.height.lo + self.r.placement.underneath_headroom
        for _ in range(n):
            kind = spec.types[int(self.rng.integers(len(spec.types)))]
            if kind == "rack":
                shape = make_rack(spec.rack, self.rng, min_clear)  # type: ignore[arg-type]
            elif kind == "bar":
                shape = make_bar(spec.bar, self.rng, min_clear)  # type: ignore[arg-type]
            elif kind == "basket":
                shape = make_basket(spec.basket, self.rng)  # type: ignore[arg-type]
            else:
                shape = make_counter(spec.counter, self.rng)  # type: ignore[arg-type]
            sid = f"{kind}{counts.get(kind, 0)}"
            self._place_structure(sid, shape)
            counts[kind] = counts.get(kind, 0) + 1

    def _place_structure(self, sid: str, shape: StructureShape) -> None:
        ws = self.r.workspace
        lo2, hi2 = ws.structure_radius.lo**2, ws.structure_radius.hi**2
        for _ in range(self.r.max_tries):
            u = self.rng.random(3)
            rad = math.sqrt(lo2 + (hi2 - lo2) * u[0])  # uniform over the annulus area
            bearing = ws.angle.lo + (ws.angle.hi - ws.angle.lo) * u[1]
            yaw = bearing + self.r.structures.yaw_jitter * (2 * u[2] - 1)
            frame = Pose(rad * math.cos(bearing), rad * math.sin(bearing), 0.0, yaw)
            placed = [(p, frame.compose(Pose(*p.centre, 0.0))) for p in shape.parts]
            if all(
                self._in_workspace(a.x, a.y, a.z, a.yaw, p.dims) and self._free(a.x, a.y, a.z, a.yaw, p.dims)
                for p, a in placed
            ):
                break
        else:
            raise _Retry(f"structure {sid} ({shape.kind})")
        by_name: dict[str, _Surface] = {}
        for p, a in placed:
            pid = f"{sid}_{p.name}"
            self.fixed.append(_Rec(pid, ObjectKind.STRUCTURE, p.dims, a, BASE_ID, p.support, structure=sid))
            self.world.add((a.x, a.y, a.z), (p.dims[0] / 2, p.dims[1] / 2, p.dims[2] / 2), a.yaw)
            if p.support:
                s = _Surface(pid, a.x, a.y, a.yaw, p.dims[0] / 2, p.dims[1] / 2, a.z + p.dims[2] / 2)
                self.surfaces.append(s)
                by_name[p.name] = s
        for c in shape.covers:
            self._add_cover(c, by_name)

    def _add_cover(self, c: Cover, by_name: dict[str, _Surface]) -> None:
        floor = self.base_surface if c.floor is None else by_name[c.floor]
        self.covers.append((by_name[c.above], floor, c.clear))

    # --- movable boxes and obstacles ----------------------------------------------------------
    def _sample_dims(self, spec) -> tuple[float, float, float]:  # noqa: ANN001 - MovableSpec | ObstacleSpec
        u = self.rng.random(3)
        return tuple(float(r.lo + (r.hi - r.lo) * v) for r, v in zip((spec.length, spec.width, spec.height), u))  # type: ignore[return-value]

    def _point_on(self, s: _Surface) -> tuple[float, float]:
        if s.is_base:  # the base is large: sample the movable annulus directly
            lo, hi = self.r.workspace.movable_radius
            u = self.rng.random(2)
            rad = math.sqrt(lo * lo + (hi * hi - lo * lo) * u[0])
            th = -math.pi + 2 * math.pi * u[1]
            return rad * math.cos(th), rad * math.sin(th)
        u = self.rng.random(2)
        lx, ly = s.hx * (2 * u[0] - 1), s.hy * (2 * u[1] - 1)
        c, sn = math.cos(s.yaw), math.sin(s.yaw)
        return s.x + c * lx - sn * ly, s.y + sn * lx + c * ly

    def _accept(self, s: _Surface, x: float, y: float, yaw: float, dims: tuple[float, float, float]) -> bool:
        if not inside_rect(footprint_corners(x, y, yaw, dims[0] / 2, dims[1] / 2), s.x, s.y, s.yaw, s.hx, s.hy):
            return False
        # obstacles obey the same reach annulus as movable boxes, so that they matter to the robot
        lo, hi = self.r.workspace.movable_radius
        if not lo <= math.hypot(x, y) <= hi:
            return False
        z = s.top + dims[2] / 2
        return self._in_workspace(x, y, z, yaw, dims) and self._free(x, y, z, yaw, dims)

    def _random_surface(self) -> _Surface:
        """A support surface: the base weighs ``placement.base_weight``, every other surface 1."""
        wb = self.r.placement.base_weight
        n_other = len(self.surfaces) - 1
        if n_other == 0:
            return self.base_surface
        u = self.rng.random() * (wb + n_other)
        if u < wb:
            return self.base_surface
        return self.surfaces[1 + min(int(u - wb), n_other - 1)]

    def _choose_mode(self, k: int) -> Placement:
        """Draw the placement mode of box ``k`` by the recipe's weights (``placement.fallback`` decides
        what a mode that cannot apply here does: drop out of the draw, or restart the scene)."""
        p = self.r.placement
        modes = (Placement.RANDOM, Placement.PROXIMITY, Placement.UNDERNEATH)
        weights = np.array([p.random, p.proximity, p.underneath])
        ok = np.array([True, bool(self._neighbours()), bool(self._usable_covers())])
        k_mode = int(np.searchsorted(np.cumsum(weights) / weights.sum(), self.rng.random(), side="right"))
        k_mode = min(k_mode, 2)
        if ok[k_mode]:
            return modes[k_mode]
        if p.fallback == "restart":
            raise _Retry(f"object{k} ({modes[k_mode].value}: no {'neighbour' if k_mode == 1 else 'usable cover'} yet)")
        w = weights * ok
        if w.sum() <= 0:
            raise _Retry(f"object{k} (no applicable placement mode)")
        k_mode = int(np.searchsorted(np.cumsum(w) / w.sum(), self.rng.random(), side="right"))
        return modes[min(k_mode, 2)]

    def _neighbours(self) -> list[_Rec]:
        return self.fixed[1:] + self.movable

    def _usable_covers(self) -> list[tuple[_Surface, _Surface, float]]:
        need = self.r.movable.height.lo + self.r.placement.underneath_headroom
        return [c for c in self.covers if c[2] >= need]

    def _surface_near(self, rec: _Rec) -> _Surface:
        """Where a box placed next to ``rec`` stands: a movable neighbour's own support; for a structure
        part, the base (weight ``placement.base_weight``) or one of that structure's surfaces (weight 1)."""
        if rec.structure is None:
            for s in self.surfaces:
                if s.id == rec.frame:
                    return s
            return self.base_surface
        own = [s for s in self.surfaces if s.id.startswith(rec.structure + "_")]
        wb = self.r.placement.base_weight
        u = self.rng.random() * (wb + len(own))
        return self.base_surface if u < wb or not own else own[min(int(u - wb), len(own) - 1)]

    def add_movable(self, k: int) -> None:
        dims = self._sample_dims(self.r.movable)
        mode = self._choose_mode(k)
        gap = self.r.placement.proximity_gap
        for _ in range(self.r.max_tries):
            yaw = float(-math.pi + 2 * math.pi * self.rng.random())
            if mode is Placement.RANDOM:
                s = self._random_surface()
                x, y = self._point_on(s)
            elif mode is Placement.PROXIMITY:
                nbrs = self._neighbours()
                nb = nbrs[int(self.rng.integers(len(nbrs)))]
                s = self._surface_near(nb)
                x, y = self._beside(nb, yaw, dims, gap.lo + (gap.hi - gap.lo) * self.rng.random())
            else:
                covers = self._usable_covers()
                above, s, clear = covers[int(self.rng.integers(len(covers)))]
                h_hi = min(self.r.movable.height.hi, clear - self.r.placement.underneath_headroom)
                dims = (
                    dims[0],
                    dims[1],
                    float(self.r.movable.height.lo + (h_hi - self.r.movable.height.lo) * self.rng.random()),
                )
                x, y = self._point_on(above)
                if not inside_rect(
                    footprint_corners(x, y, yaw, dims[0] / 2, dims[1] / 2),
                    above.x,
                    above.y,
                    above.yaw,
                    above.hx,
                    above.hy,
                ):
                    continue
            if self._accept(s, x, y, yaw, dims):
                z = s.top + dims[2] / 2
                self.movable.append(
                    _Rec(f"object{k}", ObjectKind.MOVABLE, dims, Pose(x, y, z, yaw), s.id, False, placement=mode)
                )
                self.world.add((x, y, z), (dims[0] / 2, dims[1] / 2, dims[2] / 2), yaw)
                return
        raise _Retry(f"object{k} ({mode.value})")

    def _beside(self, nb: _Rec, yaw: float, dims: tuple[float, float, float], gap: float) -> tuple[float, float]:
        """A point such that the box (yaw, dims) is ``gap`` (m) from a random side of ``nb``'s footprint."""
        u = self.rng.random(2)
        side = int(u[0] * 4) % 4
        t = 2 * u[1] - 1
        nhx, nhy = nb.dims[0] / 2, nb.dims[1] / 2
        phi = yaw - nb.pose.yaw
        ex = abs(math.cos(phi)) * dims[0] / 2 + abs(math.sin(phi)) * dims[1] / 2  # extent along nb's x
        ey = abs(math.sin(phi)) * dims[0] / 2 + abs(math.cos(phi)) * dims[1] / 2  # extent along nb's y
        if side == 0:
            lx, ly = nhx + gap + ex, t * nhy
        elif side == 1:
            lx, ly = -(nhx + gap + ex), t * nhy
        elif side == 2:
            lx, ly = t * nhx, nhy + gap + ey
        else:
            lx, ly = t * nhx, -(nhy + gap + ey)
        c, s = math.cos(nb.pose.yaw), math.sin(nb.pose.yaw)
        return nb.pose.x + c * lx - s * ly, nb.pose.y + s * lx + c * ly

    def add_obstacle(self, k: int) -> None:
        dims = self._sample_dims(self.r.obstacles)
        for _ in range(self.r.max_tries):
            yaw = float(-math.pi + 2 * math.pi * self.rng.random())
            s = self._random_surface()
            x, y = self._point_on(s)
            if self._accept(s, x, y, yaw, dims):
                z = s.top + dims[2] / 2
                self.obstacles.append(_Rec(f"obstacle{k}", ObjectKind.OBSTACLE, dims, Pose(x, y, z, yaw), s.id, False))
                self.world.add((x, y, z), (dims[0] / 2, dims[1] / 2, dims[2] / 2), yaw)
                return
        raise _Retry(f"obstacle{k}")

    # --- assembly -----------------------------------------------------------------------------
    def objects(self) -> tuple[SceneObject, ...]:
        recs = self.fixed + self.obstacles + self.movable
        abs_of = {r.id: r.pose for r in recs}
        out = []
        for r in recs:
            rel = r.pose if r.frame == WORLD_FRAME else abs_of[r.frame].relative(r.pose)
            out.append(
                SceneObject(
                    r.id,
                    r.kind,
                    r.dims,
                    rel,
                    r.pose,
                    r.frame,
                    r.kind is not ObjectKind.MOVABLE,
                    r.support,
                    r.structure,
                    r.placement,
                )
            )
        return tuple(out)


def generate_scene(recipe: Recipe, split: str, index: int, seed: int | None = None) -> Scene:
    """Scene ``index`` of ``split`` (pure and deterministic; ``seed`` overrides the split's seed)."""
    return generate_scene_from_seed(recipe, split, index, scene_seed(recipe, split, index, seed))


def generate_scene_from_seed(recipe: Recipe, split: str, index: int, seed: int) -> Scene:
    """The scene whose random stream is ``np.random.default_rng(seed)`` (``Scene.seed``)."""
    rng = np.random.default_rng(seed)
    last = ""
    for _ in range(recipe.max_scene_tries):
        b = _SceneBuilder(recipe, rng)
        try:
            b.add_structures()
            for k in range(recipe.movable.count):
                b.add_movable(k)
            for k in range(int(rng.integers(recipe.obstacles.min, recipe.obstacles.max + 1))):
                b.add_obstacle(k)
        except _Retry as retry:
            last = retry.what
            continue
        return Scene(f"scene_{index}", recipe.name, recipe.robot, split, int(index), int(seed), b.objects())
    raise GenerationError(
        f"recipe {recipe.name!r}, {split} scene_{index}: could not place {last} within {recipe.max_tries} tries "
        f"({recipe.max_scene_tries} scene attempts); widen the workspace or lower the counts"
    )
