"""The one owner of dataset metadata: typed, frozen scene and label manifests and their JSON IO.

- :class:`SceneManifest` is ``DIR/_manifest.json`` (``schemas/manifest.schema.json``): the recipe (None
  for an imported set), the splits and, per split, every scene shard with its row count and sha256.
- :class:`LabelsManifest` is ``DIR/labels/<robot>/_manifest.json`` (``schemas/labels.schema.json``,
  ``$defs/manifest``): the annotation parameters and, per chunk ``<split>-<NNNNN>``, the label shard
  with its checksum and the scene shards (file, sha256) it was made from.

Generate, annotate and the toolkit only fill these classes; :func:`read_json_object` is the one JSON
reader (one set of one-line errors); ``to_dict`` output is checked against the JSON schema on read
and on write. The dataset reader (:mod:`grnfactory.dataset.reader`) checks shards against them.
"""

from __future__ import annotations

import json
import platform
from dataclasses import dataclass, field, replace
from importlib import metadata
from pathlib import Path
from typing import Any

from grnfactory.dataset import layout
from grnfactory.dataset.labels_io import LABELS_SCHEMA_NAME, LABELS_SCHEMA_VERSION, outdated_labels_hint
from grnfactory.dataset.scenes_io import SCENES_SCHEMA_NAME, SCENES_SCHEMA_VERSION
from grnfactory.dataset.shards import write_atomic_json
from grnfactory.errors import DatasetError
from grnfactory.resources import schemas_dir

MANIFEST_SCHEMA_NAME = "grnfactory.manifest"
#: v2: metadata files renamed to ``_manifest.json`` / ``_generate.json``; ``recipe`` may be null
MANIFEST_SCHEMA_VERSION = 2


# --- JSON ----------------------------------------------------------------------------------------
def read_json_object(path: Path, what: str) -> dict[str, Any]:
    """The JSON object in ``path``; DatasetError (one line, naming ``path`` and ``what``) otherwise."""
    try:
        text = Path(path).read_bytes().decode("utf-8")
        data = json.loads(text)
    except FileNotFoundError:
        raise DatasetError(f"{path}: no {what}") from None
    except IsADirectoryError:
        raise DatasetError(f"{path}: {what} is a directory, not a file") from None
    except UnicodeDecodeError as exc:
        raise DatasetError(f"{path}: {what} is not valid JSON (not UTF-8 text at byte {exc.start})") from None
    except json.JSONDecodeError as exc:
        raise DatasetError(f"{path}: {what} is not valid JSON (truncated or corrupt: {exc.msg} at {exc.pos})") from None
    except RecursionError:
        raise DatasetError(f"{path}: {what} is nested too deeply") from None
    except OSError as exc:
        raise DatasetError(f"{path}: cannot read {what} ({exc.strerror or exc})") from None
    if not isinstance(data, dict):
        raise DatasetError(f"{path}: {what} is not a JSON object")
    return data


def schema_validator(name: str):  # -> jsonschema.Draft202012Validator
    """A validator for ``schemas/<name>.schema.json`` that resolves references to the sibling schemas."""
    import jsonschema
    from referencing import Registry, Resource

    schemas = {p.name: read_json_object(p, "schema file") for p in schemas_dir().glob("*.schema.json")}
    registry = Registry().with_resources((s["$id"], Resource.from_contents(s)) for s in schemas.values())
    return jsonschema.Draft202012Validator(schemas[f"{name}.schema.json"], registry=registry)


def schema_problems(name: str, data: object, where: str, definition: str | None = None) -> list[str]:
    """Violations of ``schemas/<name>.schema.json`` (or its ``$defs/<definition>``) by ``data``."""
    v = schema_validator(name)
    if definition is not None:
        v = v.evolve(schema={**v.schema["$defs"][definition], "$defs": v.schema["$defs"]})
    return [f"{where}: {'/'.join(map(str, e.absolute_path)) or '<top>'}: {e.message}" for e in v.iter_errors(data)]


def _checked(problems: list[str]) -> None:
    if problems:
        more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
        raise DatasetError(problems[0] + more)


def package_versions() -> dict[str, str]:
    """Versions of the packages that decide what a shard holds (recorded in the scene manifest)."""
    out = {"python": platform.python_version()}
    for dist in ("grnfactory", "numpy", "pyarrow", "python-fcl", "click"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            if dist == "grnfactory":
                from grnfactory import __version__

                out[dist] = __version__
    return out


# --- scenes ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SceneShardEntry:
    """One scene shard: ``file`` relative to the dataset root, its rows, scene indices and checksum."""

    file: str
    rows: int
    first_index: int
    last_index: int
    movable_objects: int
    sha256: str
    bytes: int

    @property
    def split(self) -> str:
        return self.file.split("/")[1]

    def to_dict(self) -> dict[str, Any]:
        return {
            "file": self.file,
            "rows": self.rows,
            "first_index": self.first_index,
            "last_index": self.last_index,
            "movable_objects": self.movable_objects,
            "sha256": self.sha256,
            "bytes": self.bytes,
        }

    @staticmethod
    def from_dict(d: dict[str, Any]) -> SceneShardEntry:
        return SceneShardEntry(**{k: d[k] for k in SceneShardEntry.__dataclass_fields__})


@dataclass(frozen=True)
class SplitInfo:
    """One split: its scene count, its seed, the seed of its ``scene_0`` and its shards in order."""

    scenes: int
    seed: int
    first_scene_seed: int
    shards: tuple[SceneShardEntry, ...]

    def to_dict(self) -> dict[str, Any]:
        return {
            "scenes": self.scenes,
            "seed": self.seed,
            "first_scene_seed": self.first_scene_seed,
            "shards": [e.to_dict() for e in self.shards],
        }


@dataclass(frozen=True)
class SceneManifest:
    """``DIR/_manifest.json``: written last by generate, merge, split and import.

    ``recipe`` is the recipe as a dict (None for an imported set, which has none); ``seed`` the run's
    seed override (None: the recipe's split seeds); ``splits`` in train, val, test order.
    """

    recipe_name: str
    robot: str
    recipe: dict[str, Any] | None
    seed: int | None
    shard_size: int
    splits: dict[str, SplitInfo]
    package_versions: dict[str, str] = field(default_factory=package_versions)
    scene_schema_version: int = SCENES_SCHEMA_VERSION

    # --- views -------------------------------------------------------------------------------
    def recipe_object(self):  # -> grnfactory.recipes.Recipe | None
        """The recipe as a :class:`~grnfactory.recipes.Recipe` (None for an imported set)."""
        from grnfactory.recipes import Recipe

        return None if self.recipe is None else Recipe.from_dict(self.recipe, source=f"{layout.MANIFEST}:recipe")

    @property
    def n_scenes(self) -> int:
        return sum(s.scenes for s in self.splits.values())

    def shard_entries(self, split: str | None = None) -> list[SceneShardEntry]:
        """The listed shards of ``split`` (all splits if None), in split then shard order."""
        return [e for s, info in self.splits.items() if split in (None, s) for e in info.shards]

    @property
    def counts(self) -> dict[str, Any]:
        return {
            "scenes": self.n_scenes,
            "movable_objects": sum(e.movable_objects for e in self.shard_entries()),
            "shards": len(self.shard_entries()),
            "per_split": {s: v.scenes for s, v in self.splits.items()},
        }

    @property
    def data(self) -> dict[str, Any]:
        return self.to_dict()

    # --- IO ----------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return {
            "schema": MANIFEST_SCHEMA_NAME,
            "schema_version": MANIFEST_SCHEMA_VERSION,
            "kind": "scenes",
            "scene_schema": {"name": SCENES_SCHEMA_NAME, "version": self.scene_schema_version},
            "recipe_name": self.recipe_name,
            "robot": self.robot,
            "recipe": self.recipe,
            "seed": self.seed,
            "shard_size": self.shard_size,
            "counts": self.counts,
            "package_versions": dict(self.package_versions),
            "splits": {s: v.to_dict() for s, v in self.splits.items()},
        }

    @staticmethod
    def from_dict(d: dict[str, Any], source: str = layout.MANIFEST) -> SceneManifest:
        """Check ``d`` against the JSON schema (DatasetError naming ``source``) and type it."""
        if d.get("schema") != MANIFEST_SCHEMA_NAME:
            raise DatasetError(f"{source}: not a {MANIFEST_SCHEMA_NAME!r} file")
        if isinstance(d.get("schema_version"), int) and d["schema_version"] != MANIFEST_SCHEMA_VERSION:
            raise DatasetError(outdated_scenes_message(source, d["schema_version"]))
        _checked(schema_problems("manifest", d, source))
        splits = {
            s: SplitInfo(
                v["scenes"], v["seed"], v["first_scene_seed"], tuple(SceneShardEntry.from_dict(e) for e in v["shards"])
            )
            for s, v in d["splits"].items()
        }
        m = SceneManifest(
            d["recipe_name"],
            d["robot"],
            d["recipe"],
            d["seed"],
            d["shard_size"],
            splits,
            dict(d["package_versions"]),
            d["scene_schema"]["version"],
        )
        if m.counts != d["counts"]:
            raise DatasetError(f"{source}: counts disagree with the listed splits and shards")
        for s, info in splits.items():
            for e in info.shards:
                parsed = layout.parse_scene_shard_name(e.file.split("/")[-1])
                if parsed is None or parsed[0] != s:
                    raise DatasetError(f"{source}: shard {e.file!r} is listed under split {s!r}")
        return m

    @staticmethod
    def read(root: Path) -> SceneManifest:
        """``DIR/_manifest.json``; DatasetError if missing, unreadable, invalid or of an older layout."""
        root = Path(root)
        path = layout.manifest_path(root)
        if not path.exists() and (root / layout.LEGACY_MANIFEST).is_file():
            raise DatasetError(outdated_scenes_message(str(root), 1))
        if not path.exists():
            raise DatasetError(f"{path}: no scene manifest (generation unfinished, or not a grnfactory dataset)")
        return SceneManifest.from_dict(read_json_object(path, "scene manifest"), source=str(path))

    def write(self, root: Path) -> None:
        d = self.to_dict()
        _checked(schema_problems("manifest", d, layout.MANIFEST))
        write_atomic_json(layout.manifest_path(Path(root)), d)


def outdated_scenes_message(source: str, version: object) -> str:
    """The one-line refusal of a dataset of an older manifest/layout version."""
    return (
        f"{source} was written with dataset manifest v{version}; this grnfactory reads v{MANIFEST_SCHEMA_VERSION}: "
        "regenerate it with `grnfactory generate RECIPE --out NEWDIR` (or re-import it), then annotate the new directory"
    )


# --- labels ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SceneSource:
    """A scene shard a label shard was made from: its path relative to the dataset root and sha256."""

    file: str
    sha256: str

    def to_dict(self) -> dict[str, str]:
        return {"file": self.file, "sha256": self.sha256}


@dataclass(frozen=True)
class LabelShardEntry:
    """Label shard ``file`` (in ``labels/<robot>/``): chunk ``shard`` of ``split`` (scenes
    [shard*C, shard*C + n_scenes)), its rows, checksum, error rows and the scene shards it was made from."""

    file: str
    rows: int
    sha256: str
    bytes: int
    split: str
    shard: int
    n_scenes: int
    first_scene: str
    last_scene: str
    errors: int
    scene_shards: tuple[SceneSource, ...]

    @property
    def key(self) -> str:
        return f"{self.split}-{self.shard:05d}"

    def to_dict(self) -> dict[str, Any]:
        return {
            "file": self.file,
            "rows": self.rows,
            "sha256": self.sha256,
            "bytes": self.bytes,
            "split": self.split,
            "shard": self.shard,
            "n_scenes": self.n_scenes,
            "first_scene": self.first_scene,
            "last_scene": self.last_scene,
            "errors": self.errors,
            "scene_shards": [s.to_dict() for s in self.scene_shards],
        }

    @staticmethod
    def from_dict(d: dict[str, Any]) -> LabelShardEntry:
        kw = {k: d[k] for k in LabelShardEntry.__dataclass_fields__ if k != "scene_shards"}
        return LabelShardEntry(**kw, scene_shards=tuple(SceneSource(s["file"], s["sha256"]) for s in d["scene_shards"]))


@dataclass(frozen=True)
class LabelsManifest:
    """``DIR/labels/<robot>/_manifest.json``: rewritten by annotate after every shard, written by the toolkit.

    ``params`` are the AnnotateParams as a dict (labels made with other params are another label
    set); ``scenes_per_shard`` is the chunk size C; ``complete`` is false while a run is in progress.
    """

    robot: str
    params: dict[str, Any]
    scenes_per_shard: int
    shards: dict[str, LabelShardEntry] = field(default_factory=dict)
    complete: bool = False
    grnfactory_version: str = ""
    dense_resolution_rad: float | None = None
    seeding: str | None = None
    last_run_s: float | None = None
    last_run_workers: int | None = None

    @property
    def objects(self) -> int:
        return sum(e.rows for e in self.shards.values())

    @property
    def errors(self) -> int:
        return sum(e.errors for e in self.shards.values())

    def with_shard(self, entry: LabelShardEntry) -> LabelsManifest:
        """This manifest with ``entry`` added (or replacing the chunk's old entry), not complete."""
        return replace(self, shards=dict(sorted({**self.shards, entry.key: entry}.items())), complete=False)

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {
            "schema": LABELS_SCHEMA_NAME,
            "schema_version": LABELS_SCHEMA_VERSION,
            "grnfactory_version": self.grnfactory_version,
            "robot": self.robot,
            "params": self.params,
            "scenes_per_shard": self.scenes_per_shard,
            "dense_resolution_rad": self.dense_resolution_rad,
            "seeding": self.seeding,
            "shards": {k: e.to_dict() for k, e in sorted(self.shards.items())},
            "complete": self.complete,
            "objects": self.objects,
            "errors": self.errors,
            "last_run_s": self.last_run_s,
            "last_run_workers": self.last_run_workers,
        }
        return {k: v for k, v in d.items() if v is not None}

    @staticmethod
    def from_dict(d: dict[str, Any], source: str) -> LabelsManifest:
        """Check ``d`` (schema name, version, JSON schema) and type it; DatasetError naming ``source``."""
        if d.get("schema") != LABELS_SCHEMA_NAME:
            raise DatasetError(f"{source}: not a {LABELS_SCHEMA_NAME!r} manifest")
        version = d.get("schema_version")
        if version != LABELS_SCHEMA_VERSION:
            raise DatasetError(outdated_labels_message(source, version, d.get("robot")))
        _checked(schema_problems("labels", d, source, definition="manifest"))
        shards = {k: LabelShardEntry.from_dict(e) for k, e in d["shards"].items()}
        for k, e in shards.items():
            if e.key != k or layout.parse_label_shard_name(e.file) != (e.split, e.shard):
                raise DatasetError(f"{source}: shard entry {k!r} does not match its file {e.file!r}")
        m = LabelsManifest(
            d["robot"],
            d["params"],
            d["scenes_per_shard"],
            shards,
            d["complete"],
            d.get("grnfactory_version", ""),
            d.get("dense_resolution_rad"),
            d.get("seeding"),
            d.get("last_run_s"),
            d.get("last_run_workers"),
        )
        for key in ("objects", "errors"):
            if key in d and d[key] != getattr(m, key):
                raise DatasetError(f"{source}: {key} = {d[key]} disagrees with the listed shards")
        return m

    @staticmethod
    def path(root: Path, robot: str) -> Path:
        return layout.labels_manifest_path(Path(root), robot)

    @staticmethod
    def read(root: Path, robot: str) -> LabelsManifest | None:
        """The labels manifest of ``robot`` (None when ``labels/<robot>`` holds none); DatasetError if it
        is unreadable, invalid or of an older label schema (the message says how to re-annotate)."""
        root = Path(root)
        path = layout.labels_manifest_path(root, robot)
        legacy = layout.labels_dir(root, robot) / layout.LEGACY_MANIFEST
        if not path.exists():
            if legacy.is_file():
                raise DatasetError(outdated_labels_message(str(layout.labels_dir(root, robot)), 1, robot))
            return None
        return LabelsManifest.from_dict(read_json_object(path, "labels manifest"), source=str(path))

    def write(self, root: Path) -> None:
        d = self.to_dict()
        _checked(schema_problems("labels", d, layout.MANIFEST, definition="manifest"))
        write_atomic_json(layout.labels_manifest_path(Path(root), self.robot), d)


def outdated_labels_message(source: str, version: object, robot: object = None) -> str:
    """The one-line refusal of a label set of another label schema version."""
    r = robot if isinstance(robot, str) else None
    return (
        f"{source} was written with label schema v{version}; this grnfactory reads v{LABELS_SCHEMA_VERSION}: "
        f"{outdated_labels_hint(r)}"
    )
