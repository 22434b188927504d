"""``grnfactory annotate`` / ``verify`` over a generated dataset: workers, resume, error rows, schema."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

from grnfactory.cli import main
from grnfactory.dataset import labels_io, layout
from grnfactory.dataset.labels_io import LABELS_SCHEMA, iter_annotations, read_label_shard, write_label_shard
from grnfactory.dataset.manifest import LabelsManifest
from grnfactory.labels import AnnotationStatus, annotation_to_dict


def _default_sigint() -> None:
    """Child pre-exec: SIGINT back to its default, so the child's Python installs its KeyboardInterrupt
    handler even when this test runs in a job whose SIGINT is ignored (a background job of a
    non-interactive shell inherits SIG_IGN, and Python then leaves Ctrl-C ignored)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


ROOT = Path(__file__).resolve().parents[1]
N_SCENES = 4  # demo recipe: 2 movable objects per scene


def run(*args: str, env: dict | None = None):
    return CliRunner().invoke(main, list(args), catch_exceptions=False, env=env)


def labels(root: Path) -> list[dict]:
    """Rows as plain dicts without the wall-time columns (the only ones allowed to differ)."""
    out = []
    for a in iter_annotations(root, "panda"):
        d = annotation_to_dict(a)
        d.pop("planning_time_s")
        d.pop("stage_times_s")
        out.append(d)
    return out


@pytest.fixture(scope="module")
def scenes(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("ds") / "demo"
    r = run("generate", "--recipe", "demo", "--out", str(root), "--split", "train", "--scenes", str(N_SCENES))
    assert r.exit_code == 0, r.output
    return root


def copy_scenes(scenes: Path, dest: Path) -> Path:
    shutil.copytree(scenes, dest)
    return dest


@pytest.fixture(scope="module")
def reference(scenes, tmp_path_factory) -> Path:
    """An uninterrupted run with one worker process."""
    root = copy_scenes(scenes, tmp_path_factory.mktemp("ref") / "demo")
    r = run("annotate", str(root), "--robot", "panda", "--workers", "1", "--scenes-per-shard", "1", "-q")
    assert r.exit_code == 0, r.output
    assert f"annotated {2 * N_SCENES} objects for panda" in r.output
    return root


def test_annotate_rejects_a_directory_without_scenes(tmp_path):
    r = CliRunner().invoke(main, ["annotate", str(tmp_path), "--robot", "panda"])
    assert r.exit_code == 1
    assert r.output.strip() == (
        f"Error: {tmp_path / '_manifest.json'}: no scene manifest (generation unfinished, or not a grnfactory dataset)"
    )
    r = CliRunner().invoke(main, ["annotate", str(tmp_path), "--robot", "ur5"])
    assert r.exit_code == 2 and "'ur5' is not one of 'panda', 'pr2_left', 'pr2_right'" in r.output


def test_reference_rows_are_complete_and_valid(reference):
    rows = list(iter_annotations(reference, "panda"))
    assert [(a.scene_id, a.object_id) for a in rows] == [
        (f"scene_{i}", f"object{k}") for i in range(N_SCENES) for k in range(2)
    ]
    assert all(a.status is AnnotationStatus.OK for a in rows)
    m = json.loads(layout.labels_manifest_path(reference, "panda").read_text())
    assert m["complete"] and m["objects"] == 2 * N_SCENES and m["errors"] == 0
    assert m["params"]["planner"] == "bitrrt" and m["params"]["dense_resolution"] <= 0.01
    assert len(m["shards"]) == N_SCENES


def test_two_workers_and_inline_give_identical_labels(scenes, reference, tmp_path):
    for workers in ("2", "0"):
        root = copy_scenes(scenes, tmp_path / f"w{workers}")
        r = run("annotate", str(root), "--robot", "panda", "--workers", workers, "--scenes-per-shard", "1", "-q")
        assert r.exit_code == 0, r.output
        assert labels(root) == labels(reference)


def test_rerun_of_a_finished_run_changes_nothing(reference):
    before = {p.name: p.read_bytes() for p in layout.labels_dir(reference, "panda").glob("*.parquet")}
    r = run("annotate", str(reference), "--robot", "panda", "--workers", "0", "--scenes-per-shard", "1", "-q")
    assert r.exit_code == 0
    assert {p.name: p.read_bytes() for p in layout.labels_dir(reference, "panda").glob("*.parquet")} == before


def test_a_smaller_limit_never_throws_away_finished_labels(scenes, reference, tmp_path):
    # whole shards beyond the limit (one scene per shard) are kept, files and manifest entries
    root = copy_scenes(reference, tmp_path / "lim1")
    before = {p.name: p.read_bytes() for p in layout.labels_dir(root, "panda").glob("*.parquet")}
    r = run(
        "annotate", str(root), "--robot", "panda", "--workers", "0", "--scenes-per-shard", "1", "--limit", "2", "-q"
    )
    assert r.exit_code == 0, r.output
    assert {p.name: p.read_bytes() for p in layout.labels_dir(root, "panda").glob("*.parquet")} == before
    assert labels(root) == labels(reference)
    assert f"annotated {2 * N_SCENES} objects" in r.output
    # a finished shard is never cut down to the limit (all 4 scenes in one shard, then --limit 2)
    root = copy_scenes(scenes, tmp_path / "lim4")
    r = run("annotate", str(root), "--robot", "panda", "--workers", "0", "--scenes-per-shard", "4", "-q")
    assert r.exit_code == 0, r.output
    full = labels(root)
    r = run(
        "annotate", str(root), "--robot", "panda", "--workers", "0", "--scenes-per-shard", "4", "--limit", "2", "-q"
    )
    assert r.exit_code == 0, r.output
    assert labels(root) == full and len(full) == 2 * N_SCENES


def test_rerun_after_a_kill_between_shard_and_manifest_writes_resumes(reference, tmp_path):
    # SIGKILL after a label shard was renamed into place but before the manifest listed it: the
    # folder holds one unlisted shard, which readers refuse ("an interrupted annotate: rerun it");
    # the rerun must then redo that chunk, not refuse it too
    root = copy_scenes(reference, tmp_path / "orphan")
    mpath = layout.labels_manifest_path(root, "panda")
    m = LabelsManifest.read(root, "panda")
    last = sorted(m.shards)[-1]
    orphan = layout.labels_dir(root, "panda") / m.shards[last].file
    replace(m, shards={k: e for k, e in m.shards.items() if k != last}, complete=False).write(root)
    assert orphan.is_file() and len(json.loads(mpath.read_text())["shards"]) == N_SCENES - 1
    r = CliRunner().invoke(main, ["stats", str(root)])
    assert r.exit_code == 1 and "an interrupted annotate: rerun it" in r.output
    r = run("annotate", str(root), "--robot", "panda", "--workers", "0", "--scenes-per-shard", "1", "-q")
    assert r.exit_code == 0, r.output
    assert labels(root) == labels(reference)
    assert len(json.loads(mpath.read_text())["shards"]) == N_SCENES


def test_different_parameters_are_refused(reference):
    r = CliRunner().invoke(main, ["annotate", str(reference), "--robot", "panda", "--scenes-per-shard", "2"])
    assert r.exit_code == 1 and "different scenes_per_shard" in r.output


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGINT], ids=["SIGKILL", "SIGINT"])
def test_resume_after_a_kill_gives_exactly_the_uninterrupted_rows(scenes, reference, tmp_path, sig):
    root = copy_scenes(scenes, tmp_path / "killed")
    cmd = [
        sys.executable,
        "-m",
        "grnfactory",
        "annotate",
        str(root),
        "--robot",
        "panda",
        "--workers",
        "1",
        "--scenes-per-shard",
        "1",
        "-q",
    ]
    proc = subprocess.Popen(
        cmd,
        cwd=ROOT,
        start_new_session=True,
        preexec_fn=_default_sigint,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    manifest = layout.labels_manifest_path(root, "panda")
    deadline = time.time() + 120
    while time.time() < deadline and proc.poll() is None:
        if manifest.is_file() and len(json.loads(manifest.read_text()).get("shards", {})) >= 1:
            break
        time.sleep(0.05)
    assert proc.poll() is None, "the run finished before it could be killed"
    os.killpg(proc.pid, sig)  # the CLI and its worker processes (Ctrl-C reaches the whole group too)
    _, err = proc.communicate(timeout=60)
    if sig == signal.SIGINT:
        assert proc.returncode == 1
        assert (
            err.strip().splitlines()[-1]
            == "Error: interrupted; finished shards are kept, rerun the same command to resume"
        )
    m = json.loads(manifest.read_text())
    assert 1 <= len(m["shards"]) < N_SCENES and not m["complete"]
    r = run("annotate", str(root), "--robot", "panda", "--workers", "1", "--scenes-per-shard", "1", "-q")
    assert r.exit_code == 0, r.output
    assert labels(root) == labels(reference)
    assert not list(layout.labels_dir(root, "panda").glob("*.tmp-*"))


def test_cli_stdout_carries_only_its_own_lines(scenes, tmp_path):
    # C-level prints of IK / collision / OMPL libraries in workers and in-process must not leak.
    root = copy_scenes(scenes, tmp_path / "quiet")
    for workers, planner in (("1", "bitrrt"), ("0", "rrtconnect-ompl")):
        out = subprocess.run(
            [
                sys.executable,
                "-m",
                "grnfactory",
                "annotate",
                str(root),
                "--robot",
                "panda",
                "--workers",
                workers,
                "--planner",
                planner,
                "--limit",
                "1",
                "-q",
            ],
            cwd=ROOT,
            capture_output=True,
            text=True,
        )
        assert out.returncode == 0, out.stderr
        assert out.stdout.splitlines() == [
            f"annotated 2 objects for panda into {root / 'labels' / 'panda'} (1 shards, 0 error rows)"
        ]
        assert out.stderr == ""
        shutil.rmtree(root / "labels")


def test_raising_and_crashing_objects_become_error_rows(scenes, reference, tmp_path):
    root = copy_scenes(scenes, tmp_path / "faults")
    env = {"GRNFACTORY_ANNOTATE_FAULT": "scene_1/object0:raise,scene_2/object1:crash"}
    r = run("annotate", str(root), "--robot", "panda", "--workers", "2", "--scenes-per-shard", "1", "-q", env=env)
    assert r.exit_code == 0, r.output
    assert "2 error rows" in r.output
    got = {(d["scene_id"], d["object_id"]): d for d in labels(root)}
    ref = {(d["scene_id"], d["object_id"]): d for d in labels(reference)}
    assert got.keys() == ref.keys()
    raised, crashed = got.pop(("scene_1", "object0")), got.pop(("scene_2", "object1"))
    assert raised["status"] == "error" and raised["error"].startswith(
        "RuntimeError: injected fault for scene_1/object0"
    )
    assert crashed["status"] == "error" and crashed["error"] == "worker process crashed"
    assert all(got[k] == ref[k] for k in got)  # everything else, including scene_2/object0, unaffected


def test_written_rows_and_manifest_match_the_json_schema(reference):
    import jsonschema

    schema = json.loads((ROOT / "schemas" / "labels.schema.json").read_text())
    row_schema = dict(schema["$defs"]["row"], **{"$defs": schema["$defs"]})
    assert set(row_schema["properties"]) == set(LABELS_SCHEMA.names)
    for path in layout.labels_dir(reference, "panda").glob("labels-*.parquet"):
        for row in pq.read_table(path).to_pylist():
            jsonschema.validate(json.loads(json.dumps(row)), row_schema)
    manifest = json.loads(layout.labels_manifest_path(reference, "panda").read_text())
    jsonschema.validate(manifest, dict(schema["$defs"]["manifest"]))
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(dict(manifest, schema_version=1), dict(schema["$defs"]["manifest"]))


def test_verify_accepts_the_labels_and_reports_a_tampered_one(reference, tmp_path):
    r = run("verify", str(reference), "--robot", "panda", "-q")
    assert r.exit_code == 0, r.output
    assert f"verified {2 * N_SCENES} objects: no disagreement" in r.output
    # tamper: claim that more candidates lack IK than really do, choosing a type where that stays
    # self-consistent (only candidates stopped at stage 1 may lack IK, so the reader accepts it)
    from dataclasses import replace

    from grnfactory.labels import Outcome

    root = copy_scenes(reference, tmp_path / "tampered")
    shard = sorted(layout.labels_dir(root, "panda").glob("labels-*.parquet"))[0]
    rows = read_label_shard(shard)
    found = None
    for i, a in enumerate(rows):
        for j, t in enumerate(a.types):
            ceiling = t.count(Outcome.EEF_OBSTRUCTED) + t.count(Outcome.NO_IK)  # candidates that may lack IK
            if a.status.value == "ok" and t.no_ik_count < ceiling:
                found = (i, j, ceiling)
                break
        if found:
            break
    assert found, "the reference labels should hold a type with stage-1 failures that had IK"
    i, j, ceiling = found
    a, t = rows[i], rows[i].types[j]
    rows[i] = replace(a, types=a.types[:j] + (replace(t, no_ik_count=ceiling),) + a.types[j + 1 :])
    write_label_shard(shard, rows, labels_io.scene_sources_of(pq.read_schema(shard)))
    from toolkit_fixtures import reseal

    reseal(root)  # a label set consistent in its metadata, wrong in one count: verify must find it
    r = CliRunner().invoke(main, ["verify", str(root), "--robot", "panda", "-q"])
    assert r.exit_code == 1
    assert f"{a.scene_id}/{a.object_id} [ik] {t.grasp_type}: no_ik_count {ceiling} stored" in r.output
    assert "disagreement(s) in" in r.output


def test_trajectories_replay_through_fk_to_the_grasp_pose(reference):
    from grnfactory.annotate.verify import POS_TOL
    from grnfactory.dataset.scenes_io import iter_scenes
    from grnfactory.robots import get_robot
    from grnfactory.robots.grasps import sample_grasps

    robot = get_robot("panda")
    scenes = {s.scene_id: s for s in iter_scenes(reference)}
    n = 0
    for a in iter_annotations(reference, "panda"):
        if not a.action_feasible:
            continue
        n += 1
        gs = sample_grasps(scenes[a.scene_id].get(a.object_id), robot)[a.trajectory_grasp_type]
        d = np.linalg.norm(robot.tcp_pose(a.trajectory)[:, :3, 3] - gs.poses[a.trajectory_grasp_index][:3, 3], axis=1)
        assert d.min() <= POS_TOL
        assert robot.tcp_pose(a.trajectory[-1:])[0, 2, 3] > gs.poses[a.trajectory_grasp_index][2, 3] + 0.09  # lifted
    assert n >= 1
