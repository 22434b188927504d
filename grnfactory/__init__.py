"""grnfactory: scenes, planner-based pick-feasibility labels and the GRN model.

Import layering (imports point one way only; heavy backends are imported lazily inside adapters):
    geometry (numpy) -> recipes, scene (data) -> robots, planning (pybullet, fcl, ompl)
    -> annotate, dataset IO -> learn (torch, PyG) -> cli
"""

__version__ = "0.1.0"
