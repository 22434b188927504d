"""Errors a user can act on. The CLI turns each into a one-line message and a non-zero exit."""


class GrnFactoryError(Exception):
    """Base class of every error grnfactory raises on purpose."""


class RecipeError(GrnFactoryError):
    """A recipe file is malformed: unknown key, wrong type, impossible range."""


class ResourceError(GrnFactoryError):
    """A built-in data directory (recipes, schemas) is missing: an incomplete installation."""


class SceneError(GrnFactoryError):
    """A scene record is malformed or violates an invariant."""


class GenerationError(GrnFactoryError):
    """A recipe could not be satisfied within its bounded number of tries."""


class DatasetError(GrnFactoryError):
    """A dataset directory, manifest or shard is missing, corrupt or incompatible."""


class RobotError(GrnFactoryError):
    """Unknown robot, or a robot description that cannot be loaded."""


class PlanningError(GrnFactoryError):
    """A planner was misused (bad start/goal dimensions, unknown backend)."""


class ModelError(GrnFactoryError):
    """A checkpoint or model configuration is malformed or incompatible."""


class ExecutorError(GrnFactoryError):
    """An execution backend is unavailable or misconfigured (e.g. ``--executor ray`` without Ray)."""
