"""The GRN model and its baselines: scene graphs, IK/GO/AGF modules, training, evaluation, prediction.

This is the only package that imports torch and torch_geometric. Modules:

- :mod:`~grnfactory.learn.graph` — Scene + labels → :class:`SceneGraph` (pure numpy, vectorised): the
  one neighbour rule, node features, edges, IK/GO/F labels and their masks.
- :mod:`~grnfactory.learn.store` — many scene graphs concatenated for fast batching; loading a dataset
  directory; the dataset fingerprint.
- :mod:`~grnfactory.learn.augment` — dimension-switch / rotation augmentation and the label permutation.
- :mod:`~grnfactory.learn.layers` — PyG MessagePassing layers (EdgeGATv2Conv, the GO edge MLP).
- :mod:`~grnfactory.learn.models` — IK, GO, AGF, GRN, and the MLP / F-GCN / F-GAT baselines.
- :mod:`~grnfactory.learn.metrics`, :mod:`~grnfactory.learn.checkpoint`, :mod:`~grnfactory.learn.train`,
  :mod:`~grnfactory.learn.evaluate`, :mod:`~grnfactory.learn.predict`, :mod:`~grnfactory.learn.runner` (what the
  CLI commands do).

Importing this package imports nothing heavy; the submodules import torch.
"""
