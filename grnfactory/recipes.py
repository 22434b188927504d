"""Recipes: scene distributions written by people as TOML files, loaded into frozen dataclasses.

A recipe states every generation parameter explicitly (paper §5.1, App. B): the robot, the number of
movable boxes, how many structures of which types, how many obstacles, dimension ranges per object
class and per structure type, the placement-mode mix, the workspace and the robot's keep-out volume,
the split sizes with one seed each, and the bounded number of tries. Units: metres and radians.

Validation happens at construction: an unknown key, a missing key, a wrong type or an impossible range
raises :class:`~grnfactory.errors.RecipeError` naming the file and the dotted key, e.g.
``recipes/x.toml: structures.rack.gap: impossible range [0.3, 0.2] (min > max)``.
"""

from __future__ import annotations

import dataclasses
import math
import reprlib
import tomllib
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from grnfactory.errors import RecipeError
from grnfactory.resources import recipes_dir
from grnfactory.robot_names import ROBOT_NAMES

#: the robots a recipe may name: the registry's list (grnfactory.robot_names, importable without the
#: robot backends: pybullet, fcl, URDF parsing)
KNOWN_ROBOTS: tuple[str, ...] = ROBOT_NAMES
#: what ``placement.fallback`` may say (see PlacementSpec)
FALLBACKS: tuple[str, ...] = ("renormalise", "restart")
STRUCTURE_TYPES: tuple[str, ...] = ("rack", "bar", "basket", "counter")
RACK_HOLDERS: tuple[str, ...] = ("sides", "corners")
SPLIT_NAMES: tuple[str, ...] = ("train", "val", "test")

_SHORT = reprlib.Repr()  # short reprs in error messages (a hostile recipe nests or repeats values)
_SHORT.maxlevel, _SHORT.maxlist, _SHORT.maxstring, _SHORT.maxother, _SHORT.maxlong = 3, 6, 60, 60, 40


class Range(tuple):
    """A closed float interval ``(lo, hi)``; written ``[lo, hi]`` in TOML."""

    @property
    def lo(self) -> float:
        return self[0]

    @property
    def hi(self) -> float:
        return self[1]


class IntRange(Range):
    """A closed integer interval ``(lo, hi)``."""


Vec3 = tuple[float, float, float]


#: upper bounds, stated once per kind of field (the loader and the JSON schema both read them): every
#: length in metres, every count, every weight; far above any real scene, low enough that a typo
#: (``shelves = [2, 1000000]``, ``half_extent_xy = 1e300``) is refused instead of running for ever
MAX_LENGTH = 100.0  # m: dimensions, radii, extents, gaps, headroom
MAX_WEIGHT = 1e6  # relative placement weights
MAX_SCENES = 100_000_000  # scenes per split
MAX_SEED = 2**63 - 1  # seeds are stored as int64
MAX_SHARD = 1_000_000  # scenes per shard
MAX_TRIES = 100_000  # max_tries, max_scene_tries
MAX_MOVABLE = 100  # movable boxes per scene
MAX_STRUCTURES = 20  # structures per scene
MAX_OBSTACLES = 100  # obstacles per scene
MAX_SHELVES = 20  # shelves per rack


def _pos(max: float = MAX_LENGTH, **kw: Any) -> Any:
    """Field metadata: values must be > 0 and <= ``max`` (dimensions, counts of tries)."""
    return field(metadata={"min": 0.0, "strict": True, "max": max, **kw})


def _nonneg(max: float = MAX_LENGTH, **kw: Any) -> Any:
    """Field metadata: values must be >= 0 and <= ``max``."""
    return field(metadata={"min": 0.0, "strict": False, "max": max, **kw})


def _any(**kw: Any) -> Any:
    """Field metadata: only what ``kw`` states (``choices``, ``min``/``strict``/``max``, ``min_items``)."""
    return field(metadata=kw)


# --------------------------------------------------------------------------------------------------
# the recipe model
# --------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SplitSpec:
    """One split: how many scenes and the seed they derive from; unpacks as ``(scenes, seed)``."""

    scenes: int = _nonneg(max=MAX_SCENES)
    seed: int = _nonneg(max=MAX_SEED)

    def __iter__(self):  # noqa: ANN204 - so that ``n, seed = recipe.splits["train"]`` works
        return iter((self.scenes, self.seed))


@dataclass(frozen=True)
class BaseSpec:
    """The fixed ground/platform box the robot stands on; its top face is z = 0."""

    dimensions: Vec3 = _pos()


@dataclass(frozen=True)
class WorkspaceSpec:
    """Where objects may be (robot base frame, m / rad).

    Every corner of every object lies within ``|x|, |y| <= half_extent_xy`` and ``z <= z_max``.
    Structure centres are sampled at a horizontal distance ``structure_radius`` from the origin and a
    bearing within ``angle``; movable box centres must lie at a horizontal distance ``movable_radius``
    from the origin (the recipe's statement of the robot's reach, with some boxes deliberately beyond).
    """

    half_extent_xy: float = _pos()
    z_max: float = _pos()
    structure_radius: Range = _nonneg()
    movable_radius: Range = _nonneg()
    angle: Range = _any(min=-2 * math.pi, strict=False, max=2 * math.pi)


@dataclass(frozen=True)
class KeepOutSpec:
    """The axis-aligned volume the robot base/column occupies: no object may intrude on it."""

    min: Vec3 = _any(min=-MAX_LENGTH, strict=False, max=MAX_LENGTH)
    max: Vec3 = _any(min=-MAX_LENGTH, strict=False, max=MAX_LENGTH)


@dataclass(frozen=True)
class MovableSpec:
    """The movable boxes: exactly ``count`` per scene, full extents sampled per axis."""

    count: int = _pos(max=MAX_MOVABLE)
    length: Range = _pos()
    width: Range = _pos()
    height: Range = _pos()


@dataclass(frozen=True)
class ObstacleSpec:
    """Free-standing fixed boxes ``obstacle<k>`` resting on a support surface."""

    min: int = _nonneg(max=MAX_OBSTACLES)
    max: int = _nonneg(max=MAX_OBSTACLES)
    length: Range = _pos()
    width: Range = _pos()
    height: Range = _pos()


@dataclass(frozen=True)
class RackSpec:
    """Shelves separated by ``gap`` (clear height between boards), held at the sides or corners.

    ``depth`` is along the structure's local x (towards the robot), ``width`` along local y;
    ``bottom`` is the clear height under the lowest shelf.
    """

    depth: Range = _pos()
    width: Range = _pos()
    shelves: IntRange = _pos(max=MAX_SHELVES)
    gap: Range = _pos()
    thickness: Range = _pos()
    bottom: Range = _nonneg()
    holder_thickness: Range = _pos()
    holders: tuple[str, ...] = _any(choices=RACK_HOLDERS, min_items=1)


@dataclass(frozen=True)
class BarSpec:
    """L-shape: a top board at ``height`` (its top face) carried by one holder at one end."""

    depth: Range = _pos()
    width: Range = _pos()
    height: Range = _pos()
    thickness: Range = _pos()
    holder_thickness: Range = _pos()


@dataclass(frozen=True)
class BasketSpec:
    """A floor board standing on the base with four walls around it."""

    depth: Range = _pos()
    width: Range = _pos()
    floor_thickness: Range = _pos()
    wall_height: Range = _pos()
    wall_thickness: Range = _pos()


@dataclass(frozen=True)
class CounterSpec:
    """A large block standing on the base; its top is a support surface."""

    depth: Range = _pos()
    width: Range = _pos()
    height: Range = _pos()


@dataclass(frozen=True)
class StructuresSpec:
    """How many structures (``min``..``max``) of which ``types``; one section per listed type.

    ``yaw_jitter`` (rad): a structure faces the robot (its local -x towards the origin) up to a yaw
    error drawn uniformly from [-yaw_jitter, +yaw_jitter].
    """

    min: int = _nonneg(max=MAX_STRUCTURES)
    max: int = _nonneg(max=MAX_STRUCTURES)
    types: tuple[str, ...] = _any(choices=STRUCTURE_TYPES)
    yaw_jitter: float = _nonneg(max=math.pi)
    rack: RackSpec | None = None
    bar: BarSpec | None = None
    basket: BasketSpec | None = None
    counter: CounterSpec | None = None


@dataclass(frozen=True)
class PlacementSpec:
    """The placement-mode mix (relative weights), the proximity neighbourhood (m, edge to edge), and
    ``base_weight``: the weight of the base among the support surfaces a random placement (or an
    obstacle) picks from, each structure surface weighing 1 (low for robots that reach the floor badly).

    ``underneath_headroom`` (m): the free height left between the top of a box placed underneath and
    the surface above it; a cover counts as usable when its clear height is at least the smallest
    movable height plus this headroom.

    ``fallback``: what happens when a mode cannot apply to the box being placed (proximity with no
    object in the scene yet, underneath with no usable cover): ``"renormalise"`` drops that mode's
    weight for this box and draws among the remaining ones; ``"restart"`` restarts the scene (counting
    towards ``max_scene_tries``, then GenerationError). Either way each box records the mode actually
    used (``SceneObject.placement``).
    """

    random: float = _nonneg(max=MAX_WEIGHT)
    proximity: float = _nonneg(max=MAX_WEIGHT)
    underneath: float = _nonneg(max=MAX_WEIGHT)
    proximity_gap: Range = _nonneg()
    base_weight: float = _nonneg(max=MAX_WEIGHT)
    underneath_headroom: float = _nonneg()
    fallback: str = _any(choices=FALLBACKS)


@dataclass(frozen=True)
class Recipe:
    """A scene distribution. ``source`` is the file it came from (not part of equality)."""

    name: str
    description: str
    robot: str = _any(choices=KNOWN_ROBOTS)
    shard_size: int = _pos(max=MAX_SHARD)
    max_tries: int = _pos(max=MAX_TRIES)
    max_scene_tries: int = _pos(max=MAX_TRIES)
    splits: dict[str, SplitSpec] = _any()
    base: BaseSpec = _any()
    workspace: WorkspaceSpec = _any()
    keepout: KeepOutSpec = _any()
    movable: MovableSpec = _any()
    structures: StructuresSpec = _any()
    obstacles: ObstacleSpec = _any()
    placement: PlacementSpec = _any()
    source: str = field(default="<dict>", compare=False)

    def __post_init__(self) -> None:
        _check_recipe(self)

    def to_dict(self) -> dict[str, Any]:
        """A plain dict in the TOML layout (``from_dict`` inverts it); None sections are dropped."""
        return _to_plain(self, top=True)

    @staticmethod
    def from_dict(d: dict[str, Any], source: str = "<dict>") -> Recipe:
        return _build(Recipe, d, source, "", extra={"source": source})

    def split_sizes(self) -> dict[str, int]:
        return {s: spec.scenes for s, spec in self.splits.items()}


# --------------------------------------------------------------------------------------------------
# construction with validation
# --------------------------------------------------------------------------------------------------
def _err(source: str, key: str, msg: str) -> RecipeError:
    return RecipeError(f"{source}: {key}: {msg}")


def _type_name(v: Any) -> str:
    return {
        bool: "a boolean",
        int: "an integer",
        float: "a number",
        str: "a string",
        list: "a list",
        dict: "a table",
    }.get(type(v), type(v).__name__)


def _number(v: Any, source: str, key: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise _err(source, key, f"expected a number, got {_type_name(v)} ({_show(v)})")
    try:
        out = float(v)
    except OverflowError:  # an integer literal beyond float range
        raise _err(source, key, f"must be <= {MAX_LENGTH:g}, got {_show(v)}") from None
    if not math.isfinite(out):
        raise _err(source, key, f"expected a finite number, got {_show(v)}")
    return out


def _integer(v: Any, source: str, key: str) -> int:
    """An int; a float with no fractional part (``2.0``) counts as one, as JSON Schema's "integer" does."""
    if isinstance(v, float) and math.isfinite(v) and v.is_integer():
        return int(v)
    if isinstance(v, bool) or not isinstance(v, int):
        raise _err(source, key, f"expected an integer, got {_type_name(v)} ({_show(v)})")
    return int(v)


def _show(v: Any) -> str:
    """A short repr for error messages: deep or long values (a hostile recipe) are elided, never recursed."""
    return _SHORT.repr(v)


def _check_min(value: float, meta: Any, source: str, key: str) -> None:
    """The field's bounds (``min`` exclusive when ``strict``, ``max`` inclusive), when it states them."""
    if "min" in meta:
        lo, strict = meta["min"], meta["strict"]
        if (strict and value <= lo) or (not strict and value < lo):
            raise _err(source, key, f"must be {'>' if strict else '>='} {lo:g}, got {_num(value)}")
    if "max" in meta and value > meta["max"]:
        raise _err(source, key, f"must be <= {meta['max']:g}, got {_num(value)}")


def _num(value: float) -> str:
    """A number for a message: floats as ``%g``, integers (possibly huge) elided by :func:`_show`."""
    return f"{value:g}" if isinstance(value, float) else _show(value)


def _convert(tp: Any, v: Any, meta: Any, source: str, key: str) -> Any:
    origin = typing.get_origin(tp)
    if tp is float:
        out = _number(v, source, key)
        _check_min(out, meta, source, key)
        return out
    if tp is int:
        out = _integer(v, source, key)
        _check_min(out, meta, source, key)
        return out
    if tp is str:
        if not isinstance(v, str):
            raise _err(source, key, f"expected a string, got {_type_name(v)} ({_show(v)})")
        choices = meta.get("choices")
        if choices is not None and v not in choices:
            raise _err(source, key, f"unknown value {v!r}; known: {', '.join(choices)}")
        return v
    if tp in (Range, IntRange):
        conv = _integer if tp is IntRange else _number
        if not isinstance(v, list) or len(v) != 2:
            raise _err(source, key, f"expected a range [min, max], got {_show(v)}")
        lo, hi = conv(v[0], source, key), conv(v[1], source, key)
        if lo > hi:
            raise _err(source, key, f"impossible range [{v[0]}, {v[1]}] (min > max)")
        _check_min(lo, meta, source, key)
        _check_min(hi, meta, source, key)
        return tp((lo, hi))
    if tp == Vec3:
        if not isinstance(v, list) or len(v) != 3:
            raise _err(source, key, f"expected a list of 3 numbers, got {_show(v)}")
        out3 = tuple(_number(x, source, key) for x in v)
        for x in out3:
            _check_min(x, meta, source, key)
        return out3
    if origin is tuple:  # tuple[str, ...] of choices
        if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
            raise _err(source, key, f"expected a list of strings, got {_show(v)}")
        if len(v) < meta.get("min_items", 0):
            raise _err(source, key, f"needs at least {meta['min_items']} value(s)")
        choices = meta.get("choices", ())
        for x in v:
            if x not in choices:
                raise _err(source, key, f"unknown value {x!r}; known: {', '.join(choices)}")
        if len(set(v)) != len(v):
            raise _err(source, key, "duplicate values")
        return tuple(v)
    if origin is dict:  # the splits table
        if not isinstance(v, dict):
            raise _err(source, key, f"expected a table, got {_type_name(v)}")
        splits: dict[str, SplitSpec] = {}
        for name, sub in v.items():
            if name not in SPLIT_NAMES:
                raise _err(source, f"{key}.{name}", f"unknown split; known: {', '.join(SPLIT_NAMES)}")
            splits[name] = _build(SplitSpec, sub, source, f"{key}.{name}")
        if not splits:
            raise _err(source, key, "at least one split is required")
        return {s: splits[s] for s in SPLIT_NAMES if s in splits}
    if dataclasses.is_dataclass(tp):
        return _build(tp, v, source, key)
    if origin in (typing.Union, __import__("types").UnionType):
        inner = [a for a in typing.get_args(tp) if a is not type(None)][0]
        return None if v is None else _convert(inner, v, meta, source, key)
    raise TypeError(f"unsupported recipe field type {tp!r}")  # programming error, not user input


def _build(cls: Any, table: Any, source: str, prefix: str, extra: dict[str, Any] | None = None) -> Any:
    """Build dataclass ``cls`` from a TOML table, naming ``source`` and the dotted key on any error."""
    where = prefix or "<top level>"
    if not isinstance(table, dict):
        raise _err(source, where, f"expected a table, got {_type_name(table)}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.name != "source"}
    for k in table:
        if k not in fields:
            raise _err(source, f"{prefix}.{k}" if prefix else k, "unknown key")
    kwargs: dict[str, Any] = dict(extra or {})
    for name, f in fields.items():
        key = f"{prefix}.{name}" if prefix else name
        if name not in table:
            if f.default is None:
                kwargs[name] = None
                continue
            raise _err(source, key, "missing key")
        kwargs[name] = _convert(hints[name], table[name], f.metadata, source, key)
    return cls(**kwargs)


def _check_recipe(r: Recipe) -> None:
    """Cross-field checks: counts within ranges, listed structure types have a section, etc."""
    src = r.source
    if not any(spec.scenes > 0 for spec in r.splits.values()):
        raise _err(src, "splits", "every split has scenes = 0: nothing to generate")
    if not r.name or any(c.isspace() for c in r.name):
        raise _err(src, "name", f"must be a non-empty word, got {r.name!r}")
    if r.structures.min > r.structures.max:
        raise _err(src, "structures", f"impossible range min={r.structures.min} > max={r.structures.max}")
    if r.obstacles.min > r.obstacles.max:
        raise _err(src, "obstacles", f"impossible range min={r.obstacles.min} > max={r.obstacles.max}")
    if r.structures.max > 0 and not r.structures.types:
        raise _err(src, "structures.types", "structures.max > 0 needs at least one type")
    for t in r.structures.types:
        if getattr(r.structures, t) is None:
            raise _err(src, f"structures.{t}", f"missing section ({t!r} is listed in structures.types)")
    for t in STRUCTURE_TYPES:
        if getattr(r.structures, t) is not None and t not in r.structures.types:
            raise _err(src, f"structures.{t}", f"section given but {t!r} is not in structures.types")
    p = r.placement
    if p.random + p.proximity + p.underneath <= 0:
        raise _err(src, "placement", "the placement weights sum to 0")
    covering = r.structures.max > 0 and any(t in r.structures.types for t in ("rack", "bar"))
    if p.underneath > 0 and not covering:
        raise _err(src, "placement.underneath", "needs structures of type 'rack' or 'bar' (nothing to be underneath)")
    ws = r.workspace
    if ws.angle.lo < -math.pi - 1e-9 or ws.angle.hi > math.pi + 1e-9:
        raise _err(src, "workspace.angle", f"must lie within [-pi, pi], got [{ws.angle.lo}, {ws.angle.hi}]")
    for i, axis in enumerate("xyz"):
        if r.keepout.min[i] > r.keepout.max[i]:
            raise _err(src, "keepout", f"impossible box: min {axis} {r.keepout.min[i]} > max {axis} {r.keepout.max[i]}")
    if ws.half_extent_xy * 2 > min(r.base.dimensions[:2]) + 1e-9:
        raise _err(src, "workspace.half_extent_xy", "the workspace is larger than the base")
    _check_geometry(r)


def _structure_min_inradius(r: Recipe, t: str) -> float:
    """The smallest half-extent (m) any structure of type ``t`` can have in the xy-plane."""
    s = getattr(r.structures, t)
    return min(s.depth.lo, s.width.lo) / 2


def _structure_min_height(r: Recipe, t: str) -> float:
    """The smallest total height (m) a structure of type ``t`` can have."""
    s = getattr(r.structures, t)
    if t == "rack":
        n = s.shelves.lo
        return s.bottom.lo + n * s.thickness.lo + (n - 1) * s.gap.lo
    if t == "bar":
        return s.height.lo
    if t == "basket":
        return s.floor_thickness.lo + s.wall_height.lo
    return s.height.lo


def _structure_max_clear(r: Recipe, t: str) -> float:
    """The largest free height (m) under a covering surface a structure of type ``t`` can offer."""
    s = getattr(r.structures, t)
    if t == "rack":
        return max(s.gap.hi if s.shelves.hi > 1 else 0.0, s.bottom.hi)
    if t == "bar":
        return s.height.hi - s.thickness.lo
    return 0.0


def _check_geometry(r: Recipe) -> None:
    """Reject what no random draw could ever satisfy (decidable from the numbers alone).

    A box whose footprint has in-radius m can only be centred where |x|, |y| <= h - m (h: the
    workspace half extent), i.e. at a horizontal distance <= sqrt(2) (h - m) from the origin.
    """
    src, ws = r.source, r.workspace
    h = ws.half_extent_xy
    mov = r.movable
    reach = math.sqrt(2) * (h - min(mov.length.lo, mov.width.lo) / 2)
    if mov.count > 0 and ws.movable_radius.lo > reach + 1e-9:
        raise _err(
            src,
            "workspace.movable_radius",
            f"no movable box fits: radius {ws.movable_radius.lo:g} m is beyond the workspace corner "
            f"({reach:.3f} m for the smallest box)",
        )
    if mov.count > 0 and mov.height.lo > ws.z_max:
        raise _err(src, "movable.height", f"the smallest box ({mov.height.lo:g} m) is taller than workspace.z_max")
    if r.obstacles.max > 0 and r.obstacles.height.lo > ws.z_max:
        raise _err(
            src,
            "obstacles.height",
            f"the smallest obstacle ({r.obstacles.height.lo:g} m) is taller than workspace.z_max",
        )
    if r.structures.max > 0:
        for t in r.structures.types:
            fit = math.sqrt(2) * (h - _structure_min_inradius(r, t))
            if ws.structure_radius.lo > fit + 1e-9:
                raise _err(
                    src,
                    "workspace.structure_radius",
                    f"no {t} fits: radius {ws.structure_radius.lo:g} m is beyond the workspace corner "
                    f"({fit:.3f} m for the smallest {t})",
                )
            if _structure_min_height(r, t) > ws.z_max + 1e-9:
                raise _err(
                    src,
                    f"structures.{t}",
                    f"the smallest {t} ({_structure_min_height(r, t):.3f} m) is taller than workspace.z_max",
                )
    if r.placement.underneath > 0:
        need = mov.height.lo + r.placement.underneath_headroom
        best = max((_structure_max_clear(r, t) for t in r.structures.types), default=0.0)
        if best < need:
            raise _err(
                src,
                "placement.underneath",
                f"no structure can cover a box: the largest clear height is {best:g} m, the smallest box "
                f"needs {need:g} m (movable.height min + placement.underneath_headroom)",
            )


def _to_plain(obj: Any, top: bool = False) -> Any:
    if dataclasses.is_dataclass(obj):
        out = {}
        for f in dataclasses.fields(obj):
            if f.name == "source":
                continue
            v = getattr(obj, f.name)
            if v is None:
                continue
            out[f.name] = _to_plain(v)
        return out
    if isinstance(obj, dict):
        return {k: _to_plain(v) for k, v in obj.items()}
    if isinstance(obj, tuple):
        return [_to_plain(v) for v in obj]
    return obj


# --------------------------------------------------------------------------------------------------
# loading
# --------------------------------------------------------------------------------------------------
def recipe_path(name_or_path: str | Path) -> Path:
    """A built-in recipe name (``panda-3d-4``) or a path to a ``.toml`` file."""
    s = str(name_or_path)
    p = Path(s)
    if p.suffix == ".toml" or "/" in s or p.is_file():
        if not p.is_file():
            raise RecipeError(f"{s}: no such recipe file")
        return p
    rdir = recipes_dir()
    builtin = rdir / f"{s}.toml"
    if not builtin.is_file():
        known = ", ".join(r.stem for r in sorted(rdir.glob("*.toml")))
        raise RecipeError(f"unknown recipe {s!r}; known: {known}")
    return builtin


def load_recipe(name_or_path: str | Path) -> Recipe:
    """Load and validate a recipe by built-in name or path. Raises RecipeError naming file and key."""
    path = recipe_path(name_or_path)
    source = _display(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise RecipeError(f"{source}: not valid TOML ({exc})") from None
    except UnicodeDecodeError as exc:
        raise RecipeError(f"{source}: not UTF-8 text (byte {exc.start}); save the recipe as UTF-8") from None
    except OSError as exc:
        raise RecipeError(f"{source}: cannot read ({exc.strerror or exc})") from None
    except RecursionError:
        raise RecipeError(f"{source}: not a usable recipe (arrays or tables nested too deeply)") from None
    except ValueError as exc:  # e.g. Python's limit on the digits of an integer literal (4300)
        raise RecipeError(f"{source}: not a usable recipe ({exc})") from None
    return Recipe.from_dict(data, source=source)


def _display(path: Path) -> str:
    """Built-in recipes are named relative to the repository root, user files as given."""
    try:
        return str(path.resolve().relative_to(recipes_dir().parent))
    except ValueError:
        return str(path)


def list_recipes() -> list[Recipe]:
    """Every built-in recipe, sorted by name (ResourceError if the installation has none)."""
    return [load_recipe(p) for p in sorted(recipes_dir().glob("*.toml"))]
