"""A built wheel works outside the source tree: recipes, schemas and robot sphere files travel with it."""

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _tracked_files() -> list[str]:
    out = subprocess.run(
        ["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.split()
    return [f for f in out if (ROOT / f).is_file()]


def _installed_state() -> tuple[str, bool, bytes]:
    """What the test environment has installed: `pip show grnfactory`, and its console script's bytes."""
    show = subprocess.run(
        [sys.executable, "-m", "pip", "show", "-f", "grnfactory"], capture_output=True, text=True, cwd=ROOT
    ).stdout
    script = Path(sysconfig.get_path("scripts")) / "grnfactory"
    return show, script.is_file(), script.read_bytes() if script.is_file() else b""


@pytest.mark.slow
def test_built_wheel_installs_and_runs_outside_the_source_tree(tmp_path):
    src = tmp_path / "src"  # build from a copy, so that build/ and *.egg-info never land in the checkout
    for f in _tracked_files():
        (src / f).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / f, src / f)
    wheels = tmp_path / "wheels"
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", str(src), "-w", str(wheels)],
        check=True,
        capture_output=True,
        cwd=tmp_path,
    )
    (wheel,) = wheels.glob("grnfactory-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    assert any(n.endswith(".data/data/share/grnfactory/recipes/panda-3d-4.toml") for n in names)
    assert any(n.endswith(".data/data/share/grnfactory/schemas/recipe.schema.json") for n in names)
    assert "grnfactory/robots/spheres/panda.json" in names and "grnfactory/robots/spheres/pr2.json" in names
    assert "grnfactory/learn/pretrained/index.json" in names
    shipped = json.loads((ROOT / "grnfactory/learn/pretrained/index.json").read_text())
    assert {"panda-3d-4", "pr2-3d-4-right", "pr2-3d-4-left"} <= set(shipped)
    assert all(f"grnfactory/learn/pretrained/{e['file']}" in names for e in shipped.values())

    # install it into a fresh prefix (the wheel unpacked by pip's installer, offline, no dependencies).
    # --ignore-installed: without it pip first uninstalls the grnfactory of the environment running the
    # tests (the editable install of `make install`), and `.venv/bin/grnfactory` is gone after `make test`
    before = _installed_state()
    prefix = tmp_path / "prefix"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "install",
            "--no-deps",
            "--no-index",
            "--ignore-installed",
            "-q",
            "--prefix",
            str(prefix),
            str(wheel),
        ],
        check=True,
        capture_output=True,
        cwd=tmp_path,
    )
    assert _installed_state() == before, "installing the wheel changed the environment running the tests"
    rel = Path(sysconfig.get_path("purelib")).relative_to(sysconfig.get_path("data"))
    site = prefix / rel
    assert (prefix / "share/grnfactory/recipes/demo.toml").is_file()
    run_dir = tmp_path / "elsewhere"
    run_dir.mkdir()
    env = {**os.environ, "PYTHONPATH": str(site)}

    def run(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run(
            [sys.executable, "-m", "grnfactory", *args], cwd=run_dir, env=env, capture_output=True, text=True
        )

    where = subprocess.run(
        [
            sys.executable,
            "-c",
            "import grnfactory, grnfactory.resources as r; "
            "print(grnfactory.__file__); print(r.recipes_dir()); print(r.schemas_dir())",
        ],
        cwd=run_dir,
        env=env,
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    assert where == [
        str(site / "grnfactory/__init__.py"),
        str(prefix / "share/grnfactory/recipes"),
        str(prefix / "share/grnfactory/schemas"),
    ]
    res = run("recipes")
    assert res.returncode == 0, res.stderr
    assert [ln.split()[0] for ln in res.stdout.splitlines()] == [
        "demo",
        "panda-3d-10",
        "panda-3d-15",
        "panda-3d-20",
        "panda-3d-4",
        "panda-tabletop-4",
        "pr2-3d-4",
    ]
    res = run("generate", "--recipe", "demo", "--out", "d", "--split", "val", "--scenes", "2", "--quiet", "-j", "0")
    assert res.returncode == 0, res.stderr
    res = run("validate", "--quiet", "d")
    assert res.returncode == 0 and res.stdout.strip().endswith("d: valid"), res.stdout + res.stderr
    sph = subprocess.run(
        [
            sys.executable,
            "-c",
            "from importlib.resources import files; "
            "print(files('grnfactory.robots.spheres').joinpath('panda.json').is_file())",
        ],
        cwd=run_dir,
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    assert sph.stdout.strip() == "True"
