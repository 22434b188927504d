"""Scene generation: recipes -> scenes (``generate_scene``) -> sharded datasets (``generate_dataset``).

fcl is imported lazily inside :mod:`grnfactory.generate.boxes`, so importing this package is cheap.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from grnfactory.generate.sampler import generate_scene, generate_scene_from_seed, scene_seed

if TYPE_CHECKING:
    from grnfactory.generate.dataset import Manifest, generate_dataset  # noqa: F401

__all__ = ["generate_scene", "generate_scene_from_seed", "scene_seed", "generate_dataset", "Manifest"]


def __getattr__(name: str) -> Any:
    if name in ("generate_dataset", "Manifest"):
        from grnfactory.generate import dataset

        return getattr(dataset, name)
    raise AttributeError(name)
