"""Joint-space motion planning: explicit verdicts, a BiTRRT-style planner, an OMPL backend.

Pure numpy apart from the OMPL backend, which is imported only when ``backend="rrtconnect-ompl"``.
"""

from grnfactory.planning.bitrrt import BiTRRT, BiTRRTConfig, joint_limit_cost
from grnfactory.planning.path import CountingChecker, densify, interpolate_edge, path_valid, shortcut
from grnfactory.planning.planner import BACKENDS, DENSE_RESOLUTION, plan
from grnfactory.planning.result import JOINT_LIMIT_TOL, PlanResult, PlanStatus

__all__ = [
    "BACKENDS",
    "DENSE_RESOLUTION",
    "JOINT_LIMIT_TOL",
    "BiTRRT",
    "BiTRRTConfig",
    "CountingChecker",
    "PlanResult",
    "PlanStatus",
    "densify",
    "interpolate_edge",
    "joint_limit_cost",
    "path_valid",
    "plan",
    "shortcut",
]
