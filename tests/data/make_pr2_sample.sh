#!/usr/bin/env bash
# Re-make tests/data/pr2-3d-4-test and docs/results-sample-pr2-{right,left}.json
# (tests/test_learn_shipped.py): the first 20 test scenes of pr2-3d-4 (the recipe's own test seed,
# so the same scenes as the first 20 test scenes the shipped PR2 models were evaluated on in
# docs/results-pr2-3d-4.md), labelled for both arms by the current annotator, and the shipped
# pr2-3d-4-right / pr2-3d-4-left GRNs' figures on them. Run from the repository root.
set -euo pipefail
G="${PYTHON:-.venv/bin/python} -m grnfactory"
rm -rf tests/data/pr2-3d-4-test
$G generate --recipe pr2-3d-4 --split test --scenes 20 --out tests/data/pr2-3d-4-test --quiet
for arm in right left; do
  $G annotate tests/data/pr2-3d-4-test --robot "pr2_$arm" --workers 2 --quiet
  $G eval "pr2-3d-4-$arm" tests/data/pr2-3d-4-test --split test --json "docs/results-sample-pr2-$arm.json" --quiet
done
