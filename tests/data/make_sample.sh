#!/usr/bin/env bash
# Re-make tests/data/panda-3d-4-sample and docs/results-sample-50.json (tests/test_learn_shipped.py):
# the first 50 test scenes of panda-3d-4 (the recipe's own test seed, so the same scenes as the first
# 50 test scenes of the shipped model's 3k training set), labelled by the current annotator, and the
# shipped panda-3d-4 GRN's figures on them. Run from the repository root.
set -euo pipefail
G="${PYTHON:-.venv/bin/python} -m grnfactory"
rm -rf tests/data/panda-3d-4-sample
$G generate --recipe panda-3d-4 --split test --scenes 50 --out tests/data/panda-3d-4-sample --quiet
$G annotate tests/data/panda-3d-4-sample --robot panda --workers 2 --quiet
$G eval panda-3d-4 tests/data/panda-3d-4-sample --split test --json docs/results-sample-50.json --quiet
