"""Dataset toolkit: label statistics, the published GRN layout in and out, merge and split.

Modules:
- :mod:`~grnfactory.toolkit.io` — shard readers that check every column (name, type, nulls) first.
- :mod:`~grnfactory.toolkit.stats` — a mergeable per-shard statistics accumulator.
- :mod:`~grnfactory.toolkit.plots` — PNG figures of those statistics (matplotlib, Agg).
- :mod:`~grnfactory.toolkit.grn_format` — the label mapping onto the published 26 columns and the
  published label derivation (formats.md §2.1).
- :mod:`~grnfactory.toolkit.grn_export` / :mod:`~grnfactory.toolkit.grn_import` — that layout out and in.
- :mod:`~grnfactory.toolkit.compat` / :mod:`~grnfactory.toolkit.merge_split` — combining and re-splitting.
"""
