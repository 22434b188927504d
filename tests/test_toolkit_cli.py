"""Toolkit commands: --help works and pulls in no heavy backend."""

import subprocess
import sys

import pytest
from click.testing import CliRunner

from grnfactory.cli import main


@pytest.mark.parametrize(
    "name, words",
    [
        ("stats", "--plots"),
        ("export", "--undecided"),
        ("import", "--robot"),
        ("merge", "--out"),
        ("split", "--fractions"),
    ],
)
def test_help(name, words):
    r = CliRunner().invoke(main, [name, "--help"])
    assert r.exit_code == 0 and words in r.output


def test_toolkit_imports_no_heavy_backend():
    code = (
        "import sys, grnfactory.toolkit.stats, grnfactory.toolkit.grn_export, grnfactory.toolkit.grn_import, "
        "grnfactory.toolkit.merge_split, grnfactory.toolkit.plots, grnfactory.cli.stats; "
        "print(sorted(m for m in ('torch', 'pybullet', 'ompl', 'fcl', 'matplotlib') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
