"""Bounded, seeded fuzzing of the ``grnfactory`` command line (issue 10, acceptance 1).

Every case runs ``grnfactory ...`` in its own process with a timeout (a child forked from a process that
has imported the commands once, or with ``--spawn`` a fresh ``python -m grnfactory``), inside a sandbox,
on one mutated input: a recipe (field values, deleted/unknown keys, raw byte damage), a published-GRN
import folder (JSON values, nesting, stray file names, folders for files), a dataset (bytes flipped,
truncated, deleted, swapped or copied shards, scene ids rewritten to escape the output dir, with the
manifest checksum patched), CLI arguments (hostile values for every option), or a checkpoint (bytes
flipped). A case is a finding when the command

- prints a Python traceback, or exits with a code other than 0, 1, 2 (a crash or a signal);
- fails without a one-line ``Error: ...`` as its last stderr line;
- hangs (runs past the timeout);
- exits 0 on an input that a checksum or a check must refuse (``silent``);
- writes anything in the sandbox outside its own case folder (``outside``).

Usage: python bench/fuzz.py [--n 1000] [--seed 0] [--kinds recipe,import,args,dataset,checkpoint]
       [--timeout 60] [--jobs 2] [--report fuzz-report.json]
Prints counts per kind and per finding type, and each finding (kind, command, last stderr lines).
Exit 0 when there is no finding, 1 otherwise.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import random
import shutil
import subprocess
import sys
import tempfile
import time
import tomllib
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parent.parent
KINDS = ("recipe", "import", "args", "dataset", "checkpoint")
#: share of the cases per kind (recipes are the cheapest and the richest input)
WEIGHTS = {"recipe": 0.34, "import": 0.2, "args": 0.2, "dataset": 0.18, "checkpoint": 0.08}

HOSTILE: list[Any] = [
    0,
    -1,
    1,
    2.0,
    2.5,
    -0.0,
    1e300,
    -1e300,
    10**30,
    2**63,
    2**31,
    "",
    "x",
    "../../x",
    True,
    [],
    [1],
    [1, 2, 3],
    [2, 1],
    {},
    math.nan,
    math.inf,
    -math.inf,
]


@dataclass
class Case:
    """One input and the command run on it."""

    kind: str
    index: int
    mutation: str
    args: list[str]
    must_fail: bool = False  # exit 0 would be a silent wrong result
    files: dict[str, bytes] = field(default_factory=dict, repr=False)  # relative path -> bytes to write


@dataclass
class Outcome:
    kind: str
    index: int
    mutation: str
    args: list[str]
    rc: int | None
    seconds: float
    finding: str | None
    tail: str


# --------------------------------------------------------------------------------------------------
# a tiny TOML writer (enough for recipes: tables, inline scalars and lists)
# --------------------------------------------------------------------------------------------------
def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{json.dumps(k)} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(type(v))


def to_toml(d: dict[str, Any], prefix: str = "") -> str:
    scalars = [f"{json.dumps(k)} = {_toml_value(v)}" for k, v in d.items() if not isinstance(v, dict)]
    lines = ([f"[{prefix}]"] if prefix and scalars else []) + scalars
    for k, v in d.items():
        if isinstance(v, dict):
            sub = to_toml(v, f"{prefix}.{json.dumps(k)}" if prefix else json.dumps(k))
            if not v:
                sub = f"[{prefix + '.' if prefix else ''}{json.dumps(k)}]"
            lines.append(sub)
    return "\n".join(lines) + "\n"


def _leaves(d: Any, path: tuple = ()) -> list[tuple]:
    if isinstance(d, dict) and d:
        return [p for k, v in d.items() for p in _leaves(v, (*path, k))]
    if isinstance(d, list) and d and isinstance(d[0], (dict, list)):
        return [p for i, v in enumerate(d) for p in _leaves(v, (*path, i))]
    return [path]


def _set(d: Any, path: tuple, value: Any) -> None:
    for k in path[:-1]:
        d = d[k]
    d[path[-1]] = value


def _del(d: Any, path: tuple) -> None:
    for k in path[:-1]:
        d = d[k]
    del d[path[-1]]


def _flip(data: bytes, rng: random.Random, n: int = 1) -> bytes:
    b = bytearray(data)
    for _ in range(n):
        if b:
            i = rng.randrange(len(b))
            b[i] ^= 1 << rng.randrange(8)
    return bytes(b)


# --------------------------------------------------------------------------------------------------
# case makers
# --------------------------------------------------------------------------------------------------
def recipe_case(rng: random.Random, i: int, base: dict[str, Any], text: str) -> Case:
    d = json.loads(json.dumps(base))
    op = rng.choice(["value", "value", "value", "delete", "unknown", "swap", "bytes", "truncate", "deep", "digits"])
    leaf = rng.choice(_leaves(d))
    where = ".".join(map(str, leaf))
    if op == "value":
        v = rng.choice(HOSTILE)
        _set(d, leaf, v)
        body, what = to_toml(d), f"{where} = {v!r}"[:80]
    elif op == "delete":
        _del(d, leaf)
        body, what = to_toml(d), f"delete {where}"
    elif op == "unknown":
        _set(d, (*leaf[:-1], "zz_unknown"), 1)
        body, what = to_toml(d), f"unknown key beside {where}"
    elif op == "swap":
        cur = leaf and _get(d, leaf)
        if isinstance(cur, list):
            _set(d, leaf, list(reversed(cur)) + ([cur[0] * 1000] if cur and isinstance(cur[0], int) else []))
        else:
            _set(d, leaf, [cur, cur])
        body, what = to_toml(d), f"swap/list {where}"
    elif op == "bytes":
        body, what = _flip(text.encode(), rng, rng.randint(1, 8)), "flipped bytes"
    elif op == "truncate":
        body, what = text[: rng.randrange(len(text))], "truncated"
    elif op == "deep":
        depth = rng.choice([50, 500, 3000, 20000])
        body, what = text.replace("[0.03, 0.09]", "[" * depth + "]" * depth, 1), f"{depth}-deep array"
    else:
        body, what = text.replace("max_tries = 300", "max_tries = " + "7" * rng.choice([20, 4400, 10000])), "digits"
    name = "r.toml"
    return Case(
        "recipe",
        i,
        what,
        ["generate", "--recipe", name, "--out", "out", "--split", "val", "--scenes", "1", "-j", "0", "-q"],
        files={name: body if isinstance(body, bytes) else body.encode()},
    )


def _get(d: Any, path: tuple) -> Any:
    for k in path:
        d = d[k]
    return d


def import_case(rng: random.Random, i: int, grn: Path) -> Case:
    files = sorted(p for p in grn.rglob("*.json"))
    target = rng.choice(files)
    rel = target.relative_to(grn)
    op = rng.choice(["value", "value", "value", "delete", "bytes", "truncate", "deep", "stray", "folder", "badnum"])
    out: dict[str, bytes] = {}
    must_fail = False
    if op in ("value", "delete", "badnum"):
        doc = json.loads(target.read_text())
        leaf = rng.choice(_leaves(doc))
        if op == "delete" and leaf:
            _del(doc, leaf)
            what = f"{rel}: delete {'/'.join(map(str, leaf))}"
        else:
            v = rng.choice(HOSTILE) if op == "value" else rng.choice([-1.0, -5, 1e300, 2**31, math.nan])
            must_fail = op == "badnum" and _is_numeric_leaf(doc, leaf)
            if leaf:
                _set(doc, leaf, v)
            else:
                doc = v
            what = f"{rel}: {'/'.join(map(str, leaf))} = {v!r}"[:100]
        out[str(rel)] = json.dumps(doc, allow_nan=True).encode()
    elif op == "bytes":
        out[str(rel)], what = _flip(target.read_bytes(), rng, rng.randint(1, 6)), f"{rel}: flipped bytes"
    elif op == "truncate":
        b = target.read_bytes()
        out[str(rel)], what = b[: rng.randrange(len(b))], f"{rel}: truncated"
        must_fail = True
    elif op == "deep":
        depth = rng.choice([1000, 100_000])
        out[str(rel)], what = ("[" * depth + "]" * depth).encode(), f"{rel}: {depth}-deep list"
        must_fail = True
    elif op == "stray":
        name = rng.choice(["scene_x.json", "scene_1.bak.json", "scene_.json", "scene_01.json", "scene_ 1.json"])
        src = next(p for p in files if p.parent.name == "scenes")
        out[str(src.parent.relative_to(grn) / name)], what = src.read_bytes(), f"stray {name}"
        must_fail = True
    elif op == "folder":
        out[str(rel) + "/"], what = b"", f"{rel} is a folder"
        must_fail = True
    return Case(
        "import",
        i,
        what,
        ["import", "grn", "--out", "out", "--robot", "panda", "-q"],
        must_fail=must_fail,
        files=out,
    )


def _is_numeric_leaf(doc: Any, leaf: tuple) -> bool:
    try:
        v = _get(doc, leaf)
    except (KeyError, IndexError, TypeError):
        return False
    return isinstance(v, (int, float)) and not isinstance(v, bool) and len(leaf) > 0


ARG_POOL = ["-1", "0", "1", "nan", "inf", "-inf", "1e400", str(2**63), str(2**64), "", "x", "-", "../..", "0.5,0.5"]


def args_case(rng: random.Random, i: int) -> Case:
    cmd = rng.choice(
        [
            ["generate", "--recipe", "demo", "--out", "out", "--split", "val", "--scenes", "1", "-j", "0"],
            ["split", "ds", "--out", "out", "--seed", "0"],
            ["merge", "ds", "ds2", "--out", "out"],
            ["stats", "ds"],
            ["validate", "ds"],
            ["show", "ds", "--scene", "scene_0", "--out", "out.png"],
            ["export", "ds", "--out", "out", "--undecided", "infeasible"],
            ["train", "ds", "--robot", "panda", "--out", "out", "--epochs", "1", "--model", "mlp", "--threads", "1"],
            ["eval", "mlp.pt", "ds"],
            ["predict", "mlp.pt", "scene.json", "--out", "p.json"],
            ["robots"],
            ["recipes"],
        ]
    )
    opts = {
        "generate": ["--seed", "--scenes", "--shard-size", "--workers", "--split"],
        "split": ["--seed", "--fractions", "--shard-size"],
        "merge": ["--out"],
        "stats": ["--split", "--robot", "--workers", "--plots"],
        "validate": ["--max-problems"],
        "show": ["--elev", "--azim", "--scene", "--split"],
        "export": ["--robot", "--undecided", "--format"],
        "train": ["--lr", "--seed", "--batch-size", "--limit", "--stages", "--val-split", "--epochs"],
        "eval": ["--split", "--batch-size", "--json", "--markdown", "--robot"],
        "predict": ["--obstruction-threshold", "--device", "--png"],
        "robots": ["--json"],
        "recipes": ["--quiet"],
    }[cmd[0]]
    args = list(cmd)
    chosen = rng.sample(opts, k=min(len(opts), rng.randint(1, 2)))
    for o in chosen:
        if o in ("--json", "--quiet"):
            args.append(o)
            continue
        v = rng.choice(ARG_POOL + ["3", "panda", "kuka", "train", "nan,nan,nan", "1,0,0", "ik,zz"])
        if o == "--scenes" and v.lstrip("-").isdigit() and abs(int(v)) > 3:  # keep real runs short
            v = "-1"
        if o in ("--epochs", "--limit", "--batch-size") and v.isdigit() and int(v) > 8:
            v = "0"
        if o == "--json" and v not in ("-",):
            v = "m.json"
        args += [o, v]
    return Case("args", i, " ".join(args[1:])[:120], args + ["-q"] if cmd[0] != "recipes" else args)


def dataset_case(rng: random.Random, i: int, ds: Path, other: Path, top: Path) -> Case:
    shards = sorted(p for p in ds.rglob("*.parquet"))
    target = rng.choice(shards)
    rel = target.relative_to(ds)
    op = rng.choice(["flip", "flip", "truncate", "delete", "swap", "copy", "traversal"])
    files: dict[str, bytes] = {}
    if op == "flip":
        files[str(rel)] = _flip(target.read_bytes(), rng, rng.randint(1, 4))
    elif op == "truncate":
        b = target.read_bytes()
        files[str(rel)] = b[: rng.randrange(len(b))]
    elif op == "delete":
        files[str(rel)] = b"\0DELETE"
    elif op == "swap":
        twin = other / rel
        files[str(rel)] = twin.read_bytes() if twin.is_file() else target.read_bytes()[::-1]
    elif op == "copy":
        files[str(rel.with_name(rel.stem + "-copy.parquet"))] = target.read_bytes()
    else:
        scene_shards = [p for p in shards if p.name.startswith("scenes-")]
        target = rng.choice(scene_shards)
        rel = target.relative_to(ds)
        files.update(_traversal_files(ds, target, rng.choice(["../../../../../x", str(top / "abs-escape")])))
    cmd = rng.choice(
        [
            ["validate", "ds", "-q"],
            ["stats", "ds", "--json"],
            ["export", "ds", "--out", "out", "--undecided", "infeasible", "-q"],
            ["split", "ds", "--out", "out", "--seed", "0", "-q"],
            ["show", "ds", "--scene", "scene_0", "--out", "out.png"],
        ]
    )
    # a changed shard must be noticed by every reader that uses it (checksums, the manifest's list)
    must_fail = cmd[0] in ("validate", "stats", "export", "split") and not (
        cmd[0] == "validate" and "labels" in str(rel) and op != "traversal"
    )
    return Case("dataset", i, f"{op} {rel}", cmd, must_fail=must_fail, files={f"ds/{k}": v for k, v in files.items()})


def _traversal_files(ds: Path, shard: Path, evil: str) -> dict[str, bytes]:
    """Rewrite ``shard`` with scene_0 renamed ``evil`` and patch the manifest's sha256 of that shard."""
    import io

    import pyarrow as pa
    import pyarrow.parquet as pq

    t = pq.read_table(shard)
    if "scene_id" not in t.column_names:
        return {}
    ids = t.column("scene_id").to_pylist()
    ids[0] = evil
    t = t.set_column(t.column_names.index("scene_id"), "scene_id", pa.array(ids, type=t.schema.field("scene_id").type))
    buf = io.BytesIO()
    pq.write_table(t, buf)
    new = buf.getvalue()
    old_sha, new_sha = hashlib.sha256(shard.read_bytes()).hexdigest(), hashlib.sha256(new).hexdigest()
    out = {str(shard.relative_to(ds)): new}
    for m in ds.rglob("*.json"):
        text = m.read_text()
        if old_sha in text:
            out[str(m.relative_to(ds))] = text.replace(old_sha, new_sha).encode()
    return out


def checkpoint_case(rng: random.Random, i: int, ckpt: Path) -> Case:
    data = ckpt.read_bytes()
    n = rng.randint(1, 8)
    bad = _flip(data, rng, n)
    cmd = rng.choice([["predict", "bad.pt", "scene.json", "--out", "p.json"], ["eval", "bad.pt", "ds", "-q"]])
    return Case("checkpoint", i, f"{n} flipped bits", cmd, must_fail=bad != data, files={"bad.pt": bad})


# --------------------------------------------------------------------------------------------------
# running
# --------------------------------------------------------------------------------------------------
def _tree(root: Path, skip: Path) -> dict[str, tuple[int, int]]:
    out = {}
    for dirpath, dirnames, filenames in os.walk(root):
        if Path(dirpath) == skip:
            dirnames[:] = []
            continue
        for f in filenames:
            p = Path(dirpath) / f
            try:
                st = p.lstat()
            except OSError:
                continue
            out[str(p)] = (st.st_size, st.st_mtime_ns)
    return out


def _prepare(case: Case, inputs: Path, cases_dir: Path) -> Path:
    """The case folder: copies of the inputs it needs, then the mutated files written over them."""
    work = cases_dir / f"{case.kind}-{case.index:05d}"
    work.mkdir(parents=True)
    needs = {"import": ["grn"], "args": ["ds", "ds2", "mlp.pt", "scene.json"], "dataset": ["ds"]}.get(case.kind, [])
    if case.kind == "checkpoint":
        needs = ["ds", "scene.json"]
    for n in needs:
        src = inputs / n
        (shutil.copytree if src.is_dir() else shutil.copy2)(src, work / n)
    for rel, data in case.files.items():
        dst = work / ("grn/" + rel if case.kind == "import" else rel)
        if rel.endswith("/"):
            if dst.is_file():
                dst.unlink()
            dst.mkdir(parents=True, exist_ok=True)
        elif data == b"\0DELETE":
            dst.unlink(missing_ok=True)
        else:
            dst.parent.mkdir(parents=True, exist_ok=True)
            dst.write_bytes(data)
    return work


def _classify(case: Case, rc: int | None, err: str, secs: float) -> Outcome:
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    finding = None
    if rc is None:
        finding = "hang"
    elif "Traceback (most recent call last)" in err:
        finding = "traceback"
    elif rc not in (0, 1, 2):
        finding = f"crash (exit {rc})"
    elif rc != 0 and not (lines and lines[-1].startswith("Error: ")):
        finding = "not one line"
    elif rc == 0 and case.must_fail:
        finding = "silent"
    return Outcome(case.kind, case.index, case.mutation, case.args, rc, round(secs, 2), finding, "\n".join(lines[-3:]))


ENV = {"TQDM_DISABLE": "1", "PYTHONPATH": str(REPO)}


def run_spawned(case: Case, inputs: Path, cases_dir: Path, timeout: float) -> Outcome:
    """``python -m grnfactory ARGS`` in a fresh interpreter (``--spawn``: slower, nothing shared)."""
    work = _prepare(case, inputs, cases_dir)
    t0 = time.perf_counter()
    try:
        p = subprocess.run(
            [sys.executable, "-m", "grnfactory", *case.args],
            cwd=work,
            env={**os.environ, **ENV},
            capture_output=True,
            text=True,
            errors="replace",
            timeout=timeout,
            stdin=subprocess.DEVNULL,
        )
        rc, err = p.returncode, p.stderr
    except subprocess.TimeoutExpired:
        rc, err = None, ""
    out = _classify(case, rc, err, time.perf_counter() - t0)
    shutil.rmtree(work, ignore_errors=True)
    return out


def _preload() -> None:
    """Import what the commands import, once, so that forked cases start in milliseconds."""
    import click  # noqa: F401
    import numpy  # noqa: F401
    import pyarrow.parquet  # noqa: F401
    import torch  # noqa: F401

    from grnfactory.cli import COMMANDS, main

    ctx = click.Context(main)
    for name in COMMANDS:
        main.get_command(ctx, name)
    import grnfactory.generate.dataset  # noqa: F401
    import grnfactory.learn.runner  # noqa: F401
    import grnfactory.toolkit.grn_import  # noqa: F401
    import grnfactory.toolkit.stats  # noqa: F401


def _child(case: Case, work: Path, err_path: Path) -> None:
    """In the forked child: become ``grnfactory ARGS`` run in ``work``; never returns."""
    import traceback

    code = 1
    try:
        os.setpgid(0, 0)
        os.chdir(work)
        fd_out = os.open(os.devnull, os.O_WRONLY)
        fd_err = os.open(err_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
        fd_in = os.open(os.devnull, os.O_RDONLY)
        os.dup2(fd_in, 0)
        os.dup2(fd_out, 1)
        os.dup2(fd_err, 2)
        # the parent's sys.std* may be wrappers of other files (pytest's capture): use fds 0-2 themselves
        sys.stdin = open(0, closefd=False)  # noqa: SIM115 - lives until os._exit
        sys.stdout = open(1, "w", closefd=False)  # noqa: SIM115
        sys.stderr = open(2, "w", closefd=False, buffering=1)  # noqa: SIM115
        os.environ.update(ENV)
        from grnfactory.cli import main

        try:
            main.main(case.args, prog_name="grnfactory", standalone_mode=True)
            code = 0
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        except BaseException:  # what the interpreter would print for an uncaught exception
            traceback.print_exc()
            code = 1
    finally:
        try:
            sys.stdout.flush()
            sys.stderr.flush()
        finally:
            os._exit(code)


def run_forked(cases: list[Case], inputs: Path, cases_dir: Path, timeout: float, jobs: int) -> list[Outcome]:
    """Each case in a child forked from this (preloaded) process, ``jobs`` at a time, killed at ``timeout``."""
    import signal

    _preload()
    pending = list(cases)
    running: dict[int, tuple[Case, Path, Path, float]] = {}
    outcomes: list[Outcome] = []
    while pending or running:
        while pending and len(running) < jobs:
            case = pending.pop(0)
            work = _prepare(case, inputs, cases_dir)
            err_path = cases_dir / f"{work.name}.stderr"
            sys.stdout.flush()
            sys.stderr.flush()
            pid = os.fork()
            if pid == 0:
                _child(case, work, err_path)
            running[pid] = (case, work, err_path, time.perf_counter())
        time.sleep(0.02)
        for pid, (case, work, err_path, t0) in list(running.items()):
            done, status = os.waitpid(pid, os.WNOHANG)
            late = time.perf_counter() - t0 > timeout
            if not done and not late:
                continue
            if not done:  # a hang: kill the case's whole process group
                try:
                    os.killpg(pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                os.waitpid(pid, 0)
                rc = None
            else:
                rc = os.waitstatus_to_exitcode(status)
                rc = rc if rc >= 0 else 128 - rc
            err = err_path.read_text(errors="replace") if err_path.is_file() else ""
            outcomes.append(_classify(case, rc, err, time.perf_counter() - t0))
            del running[pid]
            err_path.unlink(missing_ok=True)
            shutil.rmtree(work, ignore_errors=True)
    return sorted(outcomes, key=lambda o: o.index)


def build_inputs(inputs: Path) -> None:
    """The base inputs every case copies: a dataset (real generator, fixture labels), a second one, the
    GRN export of the first, a trained ``mlp`` checkpoint and one scene JSON."""
    sys.path[:0] = [str(REPO), str(REPO / "tests")]
    from toolkit_fixtures import make_dataset

    from grnfactory.toolkit.grn_export import export_grn

    make_dataset(inputs / "ds", seed=7, n_scenes={"train": 4, "val": 2, "test": 2}, shard_size=2)
    make_dataset(inputs / "ds2", seed=8, n_scenes={"train": 4, "val": 2, "test": 2}, shard_size=2)
    export_grn(inputs / "ds", inputs / "grn", undecided="infeasible")
    env = {**os.environ, **ENV}
    subprocess.run(
        [sys.executable, "-m", "grnfactory", "train", "ds", "--robot", "panda", "--out", "ck", "--model", "mlp"]
        + ["--epochs", "1", "--threads", "1", "-q"],
        cwd=inputs,
        env=env,
        check=True,
        capture_output=True,
    )
    shutil.move(str(inputs / "ck" / "mlp.pt"), str(inputs / "mlp.pt"))
    shutil.rmtree(inputs / "ck")
    scene = next((inputs / "grn").glob("*_set/scenes/scene_*.json"))
    shutil.copy2(scene, inputs / "scene.json")


def make_cases(n: int, seed: int, kinds: list[str], inputs: Path) -> list[Case]:
    rng = random.Random(seed)
    text = (REPO / "recipes" / "demo.toml").read_text()
    base = tomllib.loads(text)
    total = sum(WEIGHTS[k] for k in kinds)
    counts = {k: max(1, round(n * WEIGHTS[k] / total)) for k in kinds}
    cases: list[Case] = []
    for k in kinds:
        for _ in range(counts[k]):
            i = len(cases)
            if k == "recipe":
                cases.append(recipe_case(rng, i, base, text))
            elif k == "import":
                cases.append(import_case(rng, i, inputs / "grn"))
            elif k == "args":
                cases.append(args_case(rng, i))
            elif k == "dataset":
                cases.append(dataset_case(rng, i, inputs / "ds", inputs / "ds2", inputs.parent))
            else:
                cases.append(checkpoint_case(rng, i, inputs / "mlp.pt"))
    return cases


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=1000, help="number of cases (split over the kinds)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--kinds", default=",".join(KINDS))
    ap.add_argument("--timeout", type=float, default=60.0, help="seconds per case before it counts as a hang")
    ap.add_argument("--jobs", type=int, default=2, help="cases run at once")
    ap.add_argument("--report", type=Path, default=None, help="write every outcome as JSON here")
    ap.add_argument(
        "--spawn", action="store_true", help="a fresh interpreter per case (default: fork a preloaded process)"
    )
    a = ap.parse_args(argv)
    kinds = [k for k in a.kinds.split(",") if k]
    if any(k not in KINDS for k in kinds):
        ap.error(f"--kinds: known: {','.join(KINDS)}")
    with tempfile.TemporaryDirectory(prefix="grnfactory-fuzz-") as tmp:
        top = Path(tmp)
        inputs, cases_dir = top / "inputs", top / "cases"
        cases_dir.mkdir()
        t0 = time.perf_counter()
        build_inputs(inputs)
        cases = make_cases(a.n, a.seed, kinds, inputs)
        print(f"fuzz: {len(cases)} cases, seed {a.seed}, inputs built in {time.perf_counter() - t0:.0f} s", flush=True)
        before = _tree(top, cases_dir)
        if a.spawn:
            with ThreadPoolExecutor(max_workers=max(1, a.jobs)) as pool:
                outcomes = list(pool.map(lambda c: run_spawned(c, inputs, cases_dir, a.timeout), cases))
        else:
            outcomes = run_forked(cases, inputs, cases_dir, a.timeout, max(1, a.jobs))
        after = _tree(top, cases_dir)
        outside = sorted(p for p in after if after[p] != before.get(p))
        outside += sorted(p for p in before if p not in after)
    by_kind: dict[str, dict[str, int]] = {}
    for o in outcomes:
        c = by_kind.setdefault(o.kind, {"cases": 0, "exit0": 0, "errors": 0})
        c["cases"] += 1
        c["exit0" if o.rc == 0 else "errors"] += 1
        if o.finding:
            c[o.finding] = c.get(o.finding, 0) + 1
    findings = [o for o in outcomes if o.finding]
    summary = {
        "cases": len(outcomes),
        "seed": a.seed,
        "by_kind": by_kind,
        "findings": len(findings),
        "writes_outside": outside,
        "wall_s": round(time.perf_counter() - t0, 1),
    }
    for o in findings:
        print(f"FINDING {o.finding}: [{o.kind} #{o.index}] {o.mutation} :: grnfactory {' '.join(o.args)}")
        for ln in o.tail.splitlines():
            print(f"    {ln[:200]}")
    for p in outside:
        print(f"FINDING outside: {p}")
    print(json.dumps(summary, indent=1))
    if a.report is not None:
        a.report.write_text(json.dumps({"summary": summary, "outcomes": [asdict(o) for o in outcomes]}, indent=1))
    return 0 if not findings and not outside else 1


if __name__ == "__main__":
    raise SystemExit(main())
