"""``schemas/recipe.schema.json``, generated from the recipe loader's field specs (grnfactory.recipes).

The loader's dataclasses (types, ``min``/``strict``/``max`` bounds, ``choices``, ``min_items``) are the
single source: this module turns them into a JSON Schema (draft 2020-12), so the schema and the loader
accept the same single-field values (a test checks that the committed file equals the generated one,
and probes both with the same values). Cross-field rules (min <= max, sections for listed types,
geometry that can never fit) are the loader's alone.

Regenerate after changing a recipe field:  ``python -m grnfactory.recipe_schema --write``
(``make schemas``); without ``--write`` the schema is printed on stdout.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import types
import typing
from pathlib import Path
from typing import Any

from grnfactory import recipes as R

_HEADER = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "$id": "https://grnfactory/schemas/recipe.schema.json",
    "title": "grnfactory recipe (TOML file, as a JSON object)",
    "description": (
        "A scene distribution (paper App. B). Units: metres and radians, robot base frame. Generated from "
        "grnfactory.recipes by `python -m grnfactory.recipe_schema --write`; the loader also checks cross-field "
        "rules."
    ),
}


def _bounds(meta: Any) -> dict[str, Any]:
    out: dict[str, Any] = {}
    if "min" in meta:
        out["exclusiveMinimum" if meta.get("strict") else "minimum"] = meta["min"]
    if "max" in meta:
        out["maximum"] = meta["max"]
    return out


def _scalar(kind: str, meta: Any) -> dict[str, Any]:
    return {"type": kind, **_bounds(meta)}


def _field_schema(tp: Any, meta: Any) -> dict[str, Any]:
    origin = typing.get_origin(tp)
    if tp is float:
        return _scalar("number", meta)
    if tp is int:
        return _scalar("integer", meta)
    if tp is str:
        return {"type": "string", "enum": list(meta["choices"])} if "choices" in meta else {"type": "string"}
    if tp in (R.Range, R.IntRange):
        item = _scalar("integer" if tp is R.IntRange else "number", meta)
        return {"type": "array", "items": item, "minItems": 2, "maxItems": 2}
    if tp == R.Vec3:
        return {"type": "array", "items": _scalar("number", meta), "minItems": 3, "maxItems": 3}
    if origin is tuple:
        out: dict[str, Any] = {"type": "array", "items": {"enum": list(meta.get("choices", ()))}, "uniqueItems": True}
        if meta.get("min_items"):
            out["minItems"] = meta["min_items"]
        return out
    if origin is dict:  # the splits table
        split = _object_schema(R.SplitSpec)
        return {
            "type": "object",
            "properties": {name: split for name in R.SPLIT_NAMES},
            "minProperties": 1,
            "additionalProperties": False,
        }
    if dataclasses.is_dataclass(tp):
        return _object_schema(tp)
    if origin in (typing.Union, types.UnionType):
        inner = [a for a in typing.get_args(tp) if a is not type(None)][0]
        return _field_schema(inner, meta)
    raise TypeError(f"unsupported recipe field type {tp!r}")


def _object_schema(cls: Any) -> dict[str, Any]:
    hints = typing.get_type_hints(cls, vars(R))
    props: dict[str, Any] = {}
    required: list[str] = []
    for f in dataclasses.fields(cls):
        if f.name == "source":
            continue
        props[f.name] = _field_schema(hints[f.name], f.metadata)
        if f.default is not None:
            required.append(f.name)
    return {"type": "object", "properties": props, "required": required, "additionalProperties": False}


def recipe_schema() -> dict[str, Any]:
    """The recipe JSON Schema as a dict (what ``schemas/recipe.schema.json`` must hold)."""
    body = _object_schema(R.Recipe)
    body["properties"]["name"] = {"type": "string", "pattern": "^\\S+$"}
    body["properties"]["robot"]["description"] = "grnfactory.robot_names.ROBOT_NAMES"
    return {**_HEADER, **body}


def schema_text() -> str:
    """The file's exact text (2-space indent, trailing newline)."""
    return json.dumps(recipe_schema(), indent=2) + "\n"


def main(argv: list[str] | None = None) -> int:
    """``--write``: (re)write the schema into the schemas directory; otherwise print it."""
    argv = sys.argv[1:] if argv is None else argv
    if argv == ["--write"]:
        from grnfactory.resources import schemas_dir

        path = Path(schemas_dir()) / "recipe.schema.json"
        path.write_text(schema_text(), encoding="utf-8")
        print(f"wrote {path}", file=sys.stderr)
        return 0
    if argv:
        print("usage: python -m grnfactory.recipe_schema [--write]", file=sys.stderr)
        return 2
    sys.stdout.write(schema_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
