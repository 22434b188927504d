"""Where the built-in data files live: ``recipes/*.toml`` and ``schemas/*.json``.

They sit at the top of the source tree (so people find and edit them there). A built wheel installs
them as data files under ``<prefix>/share/grnfactory/{recipes,schemas}`` (pyproject
``[tool.setuptools.data-files]``). The locators below look, in order, in the source tree next to the
package, then under the prefix the package itself was installed into (derived from this file's
location, so ``pip install --prefix P`` and virtual environments both work), then ``sys.prefix`` and
the user base; the first directory that holds the expected files wins. Neither found: ResourceError
(:class:`grnfactory.errors.ResourceError`) naming every place looked at.
"""

from __future__ import annotations

import site
import sys
import sysconfig
from pathlib import Path

from grnfactory.errors import ResourceError

__all__ = ["ResourceError", "recipes_dir", "schemas_dir"]

_PACKAGE_DIR = Path(__file__).resolve().parent


def _candidates(name: str) -> list[Path]:
    out = [_PACKAGE_DIR.parent / name]  # the source tree: <repo>/grnfactory/.. / recipes
    # installed: <prefix>/lib/pythonX.Y/site-packages/grnfactory (posix: 3 levels up to the prefix)
    # or <prefix>/Lib/site-packages/grnfactory (windows: 2 levels) -> <prefix>/share/grnfactory/<name>
    for up in (3, 2):
        if len(_PACKAGE_DIR.parents) > up:
            out.append(_PACKAGE_DIR.parents[up] / "share" / "grnfactory" / name)
    for base in (sys.prefix, sysconfig.get_path("data"), getattr(site, "USER_BASE", None)):
        if base:
            out.append(Path(base) / "share" / "grnfactory" / name)
    seen: list[Path] = []
    for p in out:
        if p not in seen:
            seen.append(p)
    return seen


def _locate(name: str, pattern: str) -> Path:
    tried = _candidates(name)
    for p in tried:
        if p.is_dir() and any(p.glob(pattern)):
            return p
    raise ResourceError(
        f"no built-in {name} found (looked for {pattern} in: {', '.join(map(str, tried))}); "
        "the installation is incomplete: reinstall grnfactory"
    )


def recipes_dir() -> Path:
    """The directory holding the built-in ``*.toml`` recipes (source tree or installed copy)."""
    return _locate("recipes", "*.toml")


def schemas_dir() -> Path:
    """The directory holding the JSON Schema files ``*.schema.json`` (source tree or installed copy)."""
    return _locate("schemas", "*.schema.json")
