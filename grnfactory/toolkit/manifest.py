"""Dataset signatures (what must agree to merge) and the manifests the toolkit writes.

The signature of a dataset is read from its shards (Arrow schema metadata, the ``recipe`` / ``robot``
columns) and from its manifests when present:

- scene schema name and version; the scene robot;
- the recipe family: with a generate manifest, the recipe name together with the recipe's content
  except its ``splits`` and ``shard_size`` (the same scene distribution, any split sizes or seeds);
  without one (an imported set), the recipe name of the scenes;
- the labelled robots, with their label schema version and, when a labels manifest records them,
  the annotation parameters (labels made with another planner budget are another label set).

Manifests written by merge / split / import (all written last, atomically):

- ``DIR/manifest.json`` in the generate schema (``schemas/manifest.schema.json``), so ``grnfactory
  validate`` checks the result, when the inputs have one (an imported set has no recipe, so none);
- ``labels/<robot>/manifest.json`` in the annotate layout (``shards`` keyed ``<split>-<NNNNN>``, one
  entry per complete chunk of ``scenes_per_shard`` scenes, so ``annotate`` resumes on the result
  and redoes only the chunks that are missing labels);
- ``DIR/toolkit.json``: which command made the set from what (provenance).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pyarrow.parquet as pq

from grnfactory.dataset import layout
from grnfactory.dataset.labels_io import LABELS_SCHEMA_NAME, LABELS_SCHEMA_VERSION, label_shard_paths
from grnfactory.dataset.scenes_io import SCENES_SCHEMA_NAME, scene_shard_paths
from grnfactory.dataset.shards import SCHEMA_NAME_KEY, SCHEMA_VERSION_KEY, sha256_of, write_atomic_json
from grnfactory.errors import DatasetError

TOOLKIT_FILE = "toolkit.json"
DEFAULT_SCENES_PER_LABEL_SHARD = 32  # annotate's default chunk, used when an input records none
_NOT_FAMILY = ("splits", "shard_size")


def _read_json(path: Path) -> dict[str, Any] | None:
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise DatasetError(f"{path}: unreadable manifest ({exc})") from None
    if not isinstance(data, dict):
        raise DatasetError(f"{path}: manifest is not a JSON object")
    return data


def generate_manifest(root: Path) -> dict[str, Any] | None:
    """``DIR/manifest.json`` as written by generate (None if absent)."""
    m = _read_json(layout.manifest_path(Path(root)))
    if m is not None and m.get("schema") != "grnfactory.manifest":
        raise DatasetError(f"{layout.manifest_path(Path(root))}: not a 'grnfactory.manifest' file")
    return m


def labels_manifest(root: Path, robot: str) -> dict[str, Any] | None:
    return _read_json(layout.labels_manifest_path(Path(root), robot))


def _schema_of(path: Path) -> tuple[str, int]:
    try:
        meta = pq.read_schema(path).metadata or {}
    except Exception as exc:  # pyarrow raises several unrelated types for a broken footer
        raise DatasetError(f"{path}: corrupt or truncated shard ({str(exc).splitlines()[0]})") from None
    try:
        return meta.get(SCHEMA_NAME_KEY, b"").decode(), int(meta.get(SCHEMA_VERSION_KEY, b"0"))
    except ValueError:
        raise DatasetError(f"{path}: unreadable schema version") from None


@dataclass(frozen=True)
class Signature:
    """What must agree for two datasets to be merged (see :func:`incompatibility`)."""

    root: str
    scene_schema: tuple[str, int]
    recipe_name: str
    recipe_content: str | None  # canonical JSON of the recipe minus splits/shard_size, if known
    robot: str
    label_schemas: tuple[tuple[str, str, int], ...]  # (robot, schema name, version), sorted
    label_params: tuple[tuple[str, str | None], ...]  # (robot, canonical JSON of params or None)

    @property
    def label_robots(self) -> tuple[str, ...]:
        return tuple(r for r, _, _ in self.label_schemas)


def signature(root: Path) -> Signature:
    """Read the signature of a dataset directory (DatasetError if it is itself inconsistent)."""
    root = Path(root)
    paths = scene_shard_paths(root)
    if not paths:
        raise DatasetError(f"{root}: no scene shards")
    schemas = {_schema_of(p) for p in paths}
    if len(schemas) != 1 or next(iter(schemas))[0] != SCENES_SCHEMA_NAME:
        raise DatasetError(f"{root}: scene shards of mixed or unknown schemas {sorted(schemas)}")
    recipes: set[str] = set()
    robots: set[str] = set()
    for p in paths:
        try:
            t = pq.read_table(p, columns=["recipe", "robot"])
        except Exception as exc:
            raise DatasetError(f"{p}: cannot read columns recipe/robot ({str(exc).splitlines()[0]})") from None
        recipes.update(t.column("recipe").to_pylist())
        robots.update(t.column("robot").to_pylist())
    if len(recipes) != 1:
        raise DatasetError(f"{root}: scenes of several recipes {sorted(recipes)}")
    if len(robots) != 1:
        raise DatasetError(f"{root}: scenes for several robots {sorted(robots)}")
    gm = generate_manifest(root)
    content = None
    if gm is not None and isinstance(gm.get("recipe"), dict):
        content = json.dumps({k: v for k, v in gm["recipe"].items() if k not in _NOT_FAMILY}, sort_keys=True)
    labels: list[tuple[str, str, int]] = []
    params: list[tuple[str, str | None]] = []
    ldir = root / layout.LABELS_DIR
    if ldir.is_dir():
        for rd in sorted(p for p in ldir.iterdir() if p.is_dir()):
            lpaths = label_shard_paths(root, rd.name)
            if not lpaths:
                continue
            ls = {_schema_of(p) for p in lpaths}
            if len(ls) != 1 or next(iter(ls))[0] != LABELS_SCHEMA_NAME:
                raise DatasetError(f"{rd}: label shards of mixed or unknown schemas {sorted(ls)}")
            name, version = next(iter(ls))
            labels.append((rd.name, name, version))
            lm = labels_manifest(root, rd.name) or {}
            params.append((rd.name, json.dumps(lm["params"], sort_keys=True) if "params" in lm else None))
    return Signature(
        str(root), next(iter(schemas)), next(iter(recipes)), content, next(iter(robots)), tuple(labels), tuple(params)
    )


def _first_difference(a: str, b: str) -> str:
    da, db = json.loads(a), json.loads(b)
    keys = sorted(set(da) | set(db))
    return next((k for k in keys if da.get(k) != db.get(k)), "?")


def incompatibility(a: Signature, b: Signature) -> str | None:
    """Why datasets ``a`` and ``b`` cannot be combined, or None if they can."""
    if a.scene_schema != b.scene_schema:
        return f"scene schema {a.scene_schema[0]} v{a.scene_schema[1]} in {a.root} vs v{b.scene_schema[1]} in {b.root}"
    if a.robot != b.robot:
        return f"scene robot {a.robot!r} in {a.root} vs {b.robot!r} in {b.root}"
    if a.recipe_name != b.recipe_name:
        return f"recipe family {a.recipe_name!r} in {a.root} vs {b.recipe_name!r} in {b.root}"
    if (a.recipe_content is None) != (b.recipe_content is None):
        has, lacks = (a, b) if a.recipe_content is not None else (b, a)
        return f"{has.root} has a generate manifest (recipe {has.recipe_name!r}), {lacks.root} has none"
    if a.recipe_content != b.recipe_content:
        key = _first_difference(a.recipe_content, b.recipe_content)  # type: ignore[arg-type]
        return f"recipe {a.recipe_name!r} differs between {a.root} and {b.root} (section {key!r})"
    if a.label_robots != b.label_robots:
        return f"labelled robots [{', '.join(a.label_robots)}] in {a.root} vs [{', '.join(b.label_robots)}] in {b.root}"
    for (r, _, va), (_, _, vb) in zip(a.label_schemas, b.label_schemas):
        if va != vb:
            return f"label schema for {r!r} v{va} in {a.root} vs v{vb} in {b.root}"
    for (r, pa_), (_, pb) in zip(a.label_params, b.label_params):
        if pa_ != pb:
            what = "recorded" if pa_ is None or pb is None else _first_difference(pa_, pb)
            return f"annotation params for {r!r} differ between {a.root} and {b.root} ({what!r})"
    return None


# --- writing -----------------------------------------------------------------------------------
def _scene_entry(root: Path, p: Path) -> dict[str, Any]:
    t = pq.read_table(p, columns=["index", "objects"])
    idx = t.column("index").to_pylist()
    movable = sum(sum(1 for o in objs if not o["fixed"]) for objs in t.column("objects").to_pylist())
    return {
        "file": str(p.relative_to(root)),
        "rows": t.num_rows,
        "first_index": idx[0] if idx else 0,
        "last_index": idx[-1] if idx else -1,
        "movable_objects": movable,
        "sha256": sha256_of(p),
        "bytes": p.stat().st_size,
    }


def write_generate_manifest(root: Path, template: dict[str, Any]) -> None:
    """``DIR/manifest.json`` in the generate schema for the shards now in ``root``.

    ``template`` is the first input's generate manifest: recipe, robot and versions come from it;
    counts, shards and each split's ``first_scene_seed`` (the seed of its ``scene_0``) from the
    shards; a split's ``seed`` is the recipe's seed for that split name (nominal after a merge or a
    re-split, whose scenes keep their own seeds; ``toolkit.json`` says where they came from).
    """
    from grnfactory.generate.dataset import package_versions

    root = Path(root)
    recipe = template["recipe"]
    splits: dict[str, Any] = {}
    total = movable = shards = 0
    for s in layout.SPLITS:
        paths = scene_shard_paths(root, s)
        if not paths:
            continue
        entries = [_scene_entry(root, p) for p in paths]
        first_seed = pq.read_table(paths[0], columns=["seed"]).column("seed")[0].as_py()
        split_seed = (recipe.get("splits", {}).get(s) or {}).get(
            "seed", (template["splits"].get(s) or {}).get("seed", 0)
        )
        n = sum(e["rows"] for e in entries)
        splits[s] = {"scenes": n, "seed": int(split_seed), "first_scene_seed": int(first_seed), "shards": entries}
        total += n
        movable += sum(e["movable_objects"] for e in entries)
        shards += len(entries)
    manifest = {
        "schema": "grnfactory.manifest",
        "schema_version": 1,
        "kind": "scenes",
        "scene_schema": template["scene_schema"],
        "recipe_name": template["recipe_name"],
        "robot": template["robot"],
        "recipe": recipe,
        "seed": template.get("seed"),
        "shard_size": int(template["shard_size"]),
        "counts": {
            "scenes": total,
            "movable_objects": movable,
            "shards": shards,
            "per_split": {s: v["scenes"] for s, v in splits.items()},
        },
        "package_versions": package_versions(),
        "splits": splits,
    }
    write_atomic_json(layout.manifest_path(root), manifest)


def write_labels_manifest(root: Path, robot: str, scenes_per_shard: int, template: dict[str, Any] | None) -> None:
    """``labels/<robot>/manifest.json`` in annotate's layout for the label shards now in ``root``.

    Label shard k of a split must hold the scenes at positions [k*C, (k+1)*C) of that split (C =
    ``scenes_per_shard``) with a row for every movable object; only such shards get an entry, and
    ``complete`` is true only if every chunk of every split has one.
    """
    from grnfactory import __version__

    root = Path(root)
    # annotate's chunks are positional: chunk k = the scenes at positions [k*C, (k+1)*C) of a split
    order: dict[str, list[str]] = {}
    n_movable: dict[tuple[str, str], int] = {}
    for s in layout.SPLITS:
        for p in scene_shard_paths(root, s):
            t = pq.read_table(p, columns=["scene_id", "objects"])
            for sid, objs in zip(t.column("scene_id").to_pylist(), t.column("objects").to_pylist()):
                order.setdefault(s, []).append(sid)
                n_movable[(s, sid)] = sum(1 for o in objs if not o["fixed"])
    n_scenes = {s: len(v) for s, v in order.items()}
    shards: dict[str, Any] = {}
    objects = errors = 0
    for p in label_shard_paths(root, robot):
        split, k = p.stem.split("-")[1], int(p.stem.split("-")[2])
        t = pq.read_table(p, columns=["scene_id", "status"])
        ids = t.column("scene_id").to_pylist()
        n_err = sum(v == "error" for v in t.column("status").to_pylist())
        objects += t.num_rows
        errors += n_err
        expect_ids = order.get(split, [])[k * scenes_per_shard : (k + 1) * scenes_per_shard]
        seen = list(dict.fromkeys(ids))
        if not expect_ids or seen != expect_ids or t.num_rows != sum(n_movable[(split, i)] for i in expect_ids):
            continue  # not a complete chunk: annotate will redo it
        shards[f"{split}-{k:05d}"] = {
            "file": p.name,
            "rows": t.num_rows,
            "sha256": sha256_of(p),
            "bytes": p.stat().st_size,
            "split": split,
            "shard": k,
            "n_scenes": len(expect_ids),
            "first_scene": expect_ids[0],
            "last_scene": expect_ids[-1],
            "errors": n_err,
        }
    chunks = sum(-(-n // scenes_per_shard) for n in n_scenes.values())
    # a template's run statistics describe another run; its params, seeding etc. still hold
    base = {k: v for k, v in (template or {}).items() if not k.startswith("last_run")}
    base.update(
        {
            "schema": LABELS_SCHEMA_NAME,
            "schema_version": LABELS_SCHEMA_VERSION,
            "grnfactory_version": __version__,
            "robot": robot,
            "scenes_per_shard": scenes_per_shard,
            "shards": dict(sorted(shards.items())),
            "complete": len(shards) == chunks,
            "objects": objects,
            "errors": errors,
        }
    )
    write_atomic_json(layout.labels_manifest_path(root, robot), base)


def write_toolkit_record(root: Path, record: dict[str, Any]) -> None:
    write_atomic_json(Path(root) / TOOLKIT_FILE, record)


def scenes_per_label_shard(root: Path, robot: str) -> int:
    """The chunk size C recorded by a dataset's labels manifest (annotate's default if none)."""
    lm = labels_manifest(root, robot) or {}
    c = lm.get("scenes_per_shard")
    return int(c) if isinstance(c, int) and c > 0 else DEFAULT_SCENES_PER_LABEL_SHARD


def write_dataset_manifests(
    root: Path,
    created_by: str,
    generate_template: dict[str, Any] | None,
    label_templates: dict[str, tuple[int, dict[str, Any] | None]],
    provenance: dict[str, Any],
) -> None:
    """Every manifest of a dataset built by the toolkit (labels first, the generate manifest last)."""
    for robot, (c, tmpl) in label_templates.items():
        write_labels_manifest(root, robot, c, tmpl)
    write_toolkit_record(root, {"created_by": created_by, **provenance})
    if generate_template is not None:
        write_generate_manifest(root, generate_template)
