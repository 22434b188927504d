"""A small seeded subset of bench/fuzz.py in CI: the recipe, import and argument cases (this branch's
area) give no traceback, no hang, no non-one-line error and write nothing outside their case folder."""

import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_fuzz_subset_has_no_finding(tmp_path, capsys):
    sys.path.insert(0, str(ROOT / "bench"))
    try:
        import fuzz
    finally:
        sys.path.remove(str(ROOT / "bench"))
    report = tmp_path / "r.json"
    rc = fuzz.main(["--n", "45", "--seed", "3", "--kinds", "recipe,import,args", "--report", str(report)])
    doc = json.loads(report.read_text())
    bad = [o for o in doc["outcomes"] if o["finding"]]
    assert rc == 0 and bad == [] and doc["summary"]["writes_outside"] == [], bad
    assert doc["summary"]["cases"] >= 45
    assert set(doc["summary"]["by_kind"]) == {"recipe", "import", "args"}
    assert "fuzz: " in capsys.readouterr().out
