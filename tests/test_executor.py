"""The executor layer: outcomes, bounded in-flight units, crash retry then error, missing Ray extra."""

from __future__ import annotations

import os
import subprocess
import sys
from collections import deque
from pathlib import Path

import pytest

from grnfactory.errors import ExecutorError
from grnfactory.executor import CRASHED, ExecutorSpec, Unit, WorkerInit, make_executor, run_units

ROOT = Path(__file__).resolve().parents[1]
_STATE: dict[str, int] = {}


def _set_offset(k: int) -> None:
    _STATE["offset"] = k


def square_plus_offset(x: int) -> int:
    """A unit that needs the worker init to have run."""
    return x * x + _STATE["offset"]


def crash_once(marker: str, x: int) -> int:
    """Kills its worker the first time (marker file absent), returns x after."""
    if not os.path.exists(marker):
        Path(marker).write_text("crashed")
        os._exit(7)
    return x


def always_crash() -> None:
    os._exit(9)


def raise_value_error(x: int) -> None:
    raise ValueError(f"bad unit {x}\nsecond line")


def _run(spec: ExecutorSpec, units: list[Unit]) -> dict:
    with make_executor(spec, WorkerInit(_set_offset, (10,))) as ex:
        out = {}
        for o in run_units(ex, iter(units)):
            assert ex.in_flight <= ex.capacity
            out[o.key] = o
    return out


@pytest.mark.parametrize("workers", [0, 2])
def test_every_unit_comes_back_once_with_its_value(workers):
    got = _run(ExecutorSpec("local", workers), [Unit(i, square_plus_offset, (i,)) for i in range(20)])
    assert {k: o.value for k, o in got.items()} == {i: i * i + 10 for i in range(20)}
    assert all(o.error is None for o in got.values())


@pytest.mark.parametrize("workers", [0, 2])
def test_a_raising_unit_is_a_one_line_error_outcome(workers):
    got = _run(ExecutorSpec("local", workers), [Unit(1, raise_value_error, (1,)), Unit(2, square_plus_offset, (2,))])
    assert got[1].error == "ValueError: bad unit 1" and isinstance(got[1].exc, ValueError)
    assert got[2].value == 14


def test_a_crashed_worker_costs_only_a_retry_and_a_crashing_unit_becomes_an_error(tmp_path):
    units = [Unit(i, square_plus_offset, (i,)) for i in range(6)]
    units.insert(3, Unit("once", crash_once, (str(tmp_path / "marker"), 42)))
    units.insert(5, Unit("always", always_crash))
    got = _run(ExecutorSpec("local", 2), units)
    assert got["once"].value == 42 and got["once"].error is None
    assert got["always"].error == CRASHED and got["always"].crashed
    assert {k: o.value for k, o in got.items() if isinstance(k, int)} == {i: i * i + 10 for i in range(6)}


def test_more_units_can_be_added_while_iterating():
    more: deque[Unit] = deque()
    seen = []
    with make_executor(ExecutorSpec("local", 0), WorkerInit(_set_offset, (0,))) as ex:
        for o in run_units(ex, iter([Unit(2, square_plus_offset, (2,))]), more):
            seen.append(o.value)
            if o.value < 100:
                more.append(Unit(o.value, square_plus_offset, (o.value,)))
    assert seen == [4, 16, 256]


def test_bad_specs_are_refused():
    with pytest.raises(ExecutorError, match="unknown executor"):
        ExecutorSpec("dask")
    with pytest.raises(ExecutorError, match="--ray-address needs --executor ray"):
        ExecutorSpec("local", 1, "auto")
    with pytest.raises(ExecutorError, match="needs --workers >= 1"):
        ExecutorSpec("ray", 0)


@pytest.mark.parametrize("command", ["generate", "annotate", "stats"])
def test_executor_ray_without_ray_installed_is_a_one_line_error(tmp_path, command):
    # `import ray` fails as it does where the extra is not installed (None in sys.modules)
    blocker = "import sys; sys.modules['ray'] = None; from grnfactory.cli import main; main()"
    args = {
        "generate": ["generate", "--recipe", "demo", "--out", str(tmp_path / "d"), "--split", "test", "--scenes", "8"],
        "annotate": ["annotate", str(tmp_path), "--robot", "panda"],
        "stats": ["stats", str(tmp_path)],
    }[command]
    if command != "generate":  # a dataset to run on
        r = subprocess.run(
            [sys.executable, "-m", "grnfactory", "generate", "--recipe", "demo", "--out", str(tmp_path / "d")]
            + ["--split", "test", "--scenes", "1", "--quiet"],
            cwd=ROOT,
            capture_output=True,
            text=True,
        )
        assert r.returncode == 0, r.stderr
        args[1] = str(tmp_path / "d")
        if command == "stats":
            r = subprocess.run(
                [sys.executable, "-m", "grnfactory", "annotate", str(tmp_path / "d"), "-r", "panda", "-j", "0", "-q"],
                cwd=ROOT,
                capture_output=True,
                text=True,
            )
            assert r.returncode == 0, r.stderr
            args += ["--workers", "2"]
    r = subprocess.run(
        [sys.executable, "-c", blocker, *args, "--executor", "ray"], cwd=ROOT, capture_output=True, text=True
    )
    assert r.returncode == 1
    assert r.stderr == "Error: --executor ray needs Ray: pip install 'grnfactory[ray]'\n"


def test_admit_holds_back_new_units_but_never_stalls_the_run():
    with make_executor(ExecutorSpec("local", 2), WorkerInit(_set_offset, (0,))) as ex:
        assert ex.capacity == 4
        peak = 0
        got = []
        for o in run_units(ex, (Unit(i, square_plus_offset, (i,)) for i in range(12)), admit=lambda: ex.in_flight < 2):
            peak = max(peak, ex.in_flight + 1)  # +1: the outcome in hand
            got.append(o.key)
        assert sorted(got) == list(range(12)) and peak <= 2
    # admit never true: units still run, one at a time
    with make_executor(ExecutorSpec("local", 0), WorkerInit(_set_offset, (0,))) as ex:
        assert [
            o.value for o in run_units(ex, (Unit(i, square_plus_offset, (i,)) for i in range(3)), admit=lambda: False)
        ] == [0, 1, 4]
