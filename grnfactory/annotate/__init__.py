"""Pick-feasibility annotation: the per-object pipeline and the parallel, resumable dataset run.

Heavy backends (robots, collision, IK, OMPL) are imported inside the functions that need them.
"""

from grnfactory.annotate.params import AnnotateParams, default_params
from grnfactory.annotate.pipeline import ObjectAnnotator, annotate_object, error_annotation
from grnfactory.annotate.runner import DEFAULT_SCENES_PER_SHARD, annotate_dataset
from grnfactory.annotate.worker import task_rng

__all__ = [
    "AnnotateParams",
    "DEFAULT_SCENES_PER_SHARD",
    "ObjectAnnotator",
    "annotate_dataset",
    "annotate_object",
    "default_params",
    "error_annotation",
    "task_rng",
]
