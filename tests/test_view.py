"""``grnfactory view``: the one-file HTML viewer, checked in real headless Chromium (the OS package).

The dataset is made by the real generator and annotator (demo recipe, a few scenes); the plan file
is built from a stored feasible trajectory in the format of ``grnfactory plan`` (grnfactory.plan v1).
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from grnfactory.cli import main
from grnfactory.view.browser import find_chromium, load_page

N_SCENES = 3


def _need_chromium() -> None:
    if find_chromium() is None:
        msg = "Chromium not installed (`make test` / .ci/run install the OS package `chromium` when apt-get is there)"
        if os.environ.get("CI"):
            pytest.fail(msg)
        pytest.skip(msg)


def run(*args: str):
    r = CliRunner().invoke(main, list(args))
    assert r.exit_code == 0, r.output
    return r


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> tuple[Path, str, str]:
    """(dataset dir, scene id, id of an object with a stored trajectory)."""
    from grnfactory.dataset.labels_io import iter_annotations

    root = tmp_path_factory.mktemp("viewds") / "d"
    run("generate", "--recipe", "demo", "--out", str(root), "--split", "train", "--scenes", str(N_SCENES), "--quiet")
    run("annotate", str(root), "--robot", "panda", "--workers", "0", "-q")
    for a in iter_annotations(root, "panda"):
        if a.trajectory is not None:
            return root, a.scene_id, a.object_id
    pytest.skip("no feasible object in the demo scenes")


def _scene_and_labels(root: Path, scene_id: str):
    from grnfactory.view.inputs import load_inputs

    return load_inputs(root, scene_id, "train")


def _prediction(inp) -> dict:
    """A prediction file in `grnfactory predict`'s format for the scene (values chosen by hand)."""
    objects = []
    for k, o in enumerate(inp.scene.movable):
        grasps = {}
        for i, g in enumerate(("Top", "Front", "Rear", "Right", "Left")):
            p = 0.9 if (i + k) % 2 == 0 else 0.2
            obs = [{"id": inp.scene.objects[1].id, "ratio": 0.7}] if p < 0.5 else []
            grasps[g] = {
                "p_feasible": p,
                "feasible": p >= 0.5,
                "p_ik": 0.3 if i == 4 else 0.9,
                "obstructors": obs,
                "cause": None if p >= 0.5 else ("no_ik" if i == 4 else "obstructed"),
            }
        objects.append({"id": o.id, "p_action": 0.8, "action_feasible": True, "grasps": grasps})
    return {
        "scene_id": inp.scene.scene_id,
        "robot": "panda",
        "threshold": 0.5,
        "obstruction_threshold": 0.1,
        "objects": objects,
        "model": "grn",
    }


def _pixels(png: Path) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(png).convert("RGB"), dtype=np.int16)


@pytest.mark.slow
def test_page_opens_in_headless_chromium_with_labels_prediction_and_trajectory(dataset, tmp_path):
    _need_chromium()
    root, scene_id, obj = dataset
    inp = _scene_and_labels(root, scene_id)
    pred = tmp_path / "pred.json"
    pred.write_text(json.dumps(_prediction(inp)))
    out = tmp_path / "view.html"
    r = run("view", str(root), "--scene", scene_id, "--split", "train", "--pred", str(pred), "--out", str(out))
    assert "wrote" in r.output and "prediction" in r.output
    shot = tmp_path / "view.png"
    page = load_page(out, fragment=f"object={obj}&traj=0&t=end", screenshot=shot)
    st = page.status()
    assert st.get("data-ready") == "1", page.log[-2000:]
    assert st.get("data-errors") == "0" and page.console_errors() == []
    # the trajectory slider exists and spans the stored trajectory (10 steps per waypoint)
    m = re.search(r'<input id="grn-slider"[^>]*max="(\d+)"', page.dom)
    a = inp.labels[obj]
    assert m and int(m.group(1)) == 10 * (len(a.trajectory) - 1)
    assert 'id="grn-play"' in page.dom
    # both panels were laid out (ground truth left, prediction right)
    assert "ground truth (planner labels)" in page.dom and "prediction (GRN)" in page.dom
    # the 3D canvas is drawn: the plot area is far from blank and shows the selected-object colour
    px = _pixels(shot)
    plot = px[80:, : int(px.shape[1] * 0.75)]
    assert plot.std() > 20
    assert (np.abs(plot - np.array([0xE7, 0x29, 0x8A])).sum(axis=2) < 30).sum() > 50  # selected object (magenta)
    assert (np.abs(plot - np.array([0xFF, 0xFF, 0xFF])).sum(axis=2) > 30).mean() > 0.15
    # the page's own forward kinematics puts the TCP where Python's does at the last configuration,
    # and the picked object travels with it
    from grnfactory.robots.registry import get_robot
    from grnfactory.view.meshes import pose_matrix

    dbg = json.loads(page.debug())
    robot = get_robot("panda")
    T = robot.link_poses(a.trajectory[-1:], [robot.gripper.tcp_link])[0, 0]
    assert np.allclose(dbg["tcp"][0], T[:3, 3], atol=1e-3)
    o = inp.scene.get(obj)
    assert not np.allclose(dbg["objects"][obj], (o.abs_pose.x, o.abs_pose.y, o.abs_pose.z), atol=0.02)
    lifted = np.asarray(dbg["objects"][obj])
    assert lifted[2] > o.abs_pose.z + 0.02
    assert np.allclose(pose_matrix(*o.abs_pose.as_tuple())[:2, 3], lifted[:2], atol=0.1)


def test_page_references_no_external_url(dataset, tmp_path):
    root, scene_id, _ = dataset
    out = tmp_path / "v.html"
    run("view", str(root), "--scene", scene_id, "--out", str(out))
    text = out.read_text()
    import plotly

    scripts = re.findall(r"<script([^>]*)>(.*?)</script>", text, re.S)
    assert scripts and all(attrs.strip() == "" for attrs, _ in scripts)  # every script inline, none by src
    bundle = plotly.offline.get_plotlyjs()
    ours = [body for _, body in scripts if body != bundle]
    assert len(ours) == len(scripts) - 1  # the plotly.js bundle of the Python package, embedded verbatim
    # our own data and code name no URL at all; the bundle's strings (map tile servers, the plotly
    # logo link) are code paths a 3D scene never runs, which the offline load test below checks
    assert not any(re.search(r"(https?:)?//[a-z0-9.-]+\.[a-z]{2,}", body, re.I) for body in ours)
    markup = re.sub(r"<script[^>]*>.*?</script>", "", text, flags=re.S)
    assert not re.search(r"https?:|//[a-z]", markup, re.I)
    assert not re.search(r"<link\b|<iframe\b|<img\b|@import", markup, re.I)


@pytest.mark.slow
def test_page_fetches_nothing_when_opened_offline(dataset, tmp_path):
    _need_chromium()
    root, scene_id, _ = dataset
    out = tmp_path / "v.html"
    run("view", str(root), "--scene", scene_id, "--out", str(out))
    page = load_page(out)  # every host name unresolvable: any fetch would log net::ERR_NAME_NOT_RESOLVED
    assert page.status().get("data-ready") == "1"
    assert not [line for line in page.log.splitlines() if "net::ERR" in line]


def _plan(root: Path, scene_id: str, obj: str, tmp_path: Path) -> tuple[Path, list[float]]:
    """A pick (the stored trajectory) then a place (the same motion backwards) 0.1 m to the side."""
    inp = _scene_and_labels(root, scene_id)
    a = inp.labels[obj]
    o = inp.scene.get(obj)
    traj = np.asarray(a.trajectory).tolist()
    place = [o.abs_pose.x, o.abs_pose.y + 0.1, o.abs_pose.z, o.abs_pose.yaw + 0.3]
    from grnfactory.robots.registry import get_robot

    plan = {
        "format": "grnfactory.plan",
        "version": 1,
        "problem": "access",
        "seed": 0,
        "planner": "grn",
        "status": "solved",
        "robots": {"panda": {"base_pose": [0.0, 0.0, 0.0, 0.0]}},
        "scene": inp.scene.to_dict(),
        "target": obj,
        "steps": [
            {
                "action": "pick",
                "object": obj,
                "robot": "panda",
                "grasp_type": a.trajectory_grasp_type,
                "object_pose": list(o.abs_pose.as_tuple()),
                "joint_names": list(get_robot("panda").joint_names),
                "trajectory": traj,
            },
            {
                "action": "place",
                "object": obj,
                "robot": "panda",
                "grasp_type": a.trajectory_grasp_type,
                "object_pose": place,
                "joint_names": list(get_robot("panda").joint_names),
                "trajectory": traj[::-1],
            },
        ],
        "stats": {"time_s": 0.1, "grn_queries": 1, "geometric_calls": 2},
    }
    p = tmp_path / "plan.json"
    p.write_text(json.dumps(plan))
    return p, place


@pytest.mark.slow
def test_plan_plays_step_by_step(dataset, tmp_path):
    _need_chromium()
    root, scene_id, obj = dataset
    plan, place = _plan(root, scene_id, obj, tmp_path)
    out = tmp_path / "plan.html"
    r = run("view", "--plan", str(plan), "--out", str(out))
    assert "plan" in r.output
    n = len(json.loads(plan.read_text())["steps"][0]["trajectory"])
    # end of the pick: the object is in the hand, lifted
    page = load_page(out, fragment=f"traj=0&t={10 * (n - 1)}")
    assert page.status().get("data-ready") == "1" and page.console_errors() == []
    assert "step 1/2: panda picks" in page.dom
    held = json.loads(page.debug())["objects"][obj]
    scene = _scene_and_labels(root, scene_id).scene
    assert held[2] > scene.get(obj).abs_pose.z + 0.02
    # end of the place: the object stands at the place pose
    page = load_page(out, fragment="traj=0&t=end")
    assert "step 2/2: panda places" in page.dom
    assert np.allclose(json.loads(page.debug())["objects"][obj], place[:3], atol=1e-4)


def test_view_errors_are_one_line(dataset, tmp_path):
    root, scene_id, _ = dataset
    bad = tmp_path / "plan.json"
    bad.write_text(json.dumps({"format": "grnfactory.plan", "version": 1, "steps": []}))
    for args, expect in [
        ([str(root), "--out", str(tmp_path / "a.html")], "needs --scene ID"),
        (["--plan", str(bad), "--out", str(tmp_path / "a.html")], "malformed plan"),
        (["--out", str(tmp_path / "a.html")], "nothing to show"),
        ([str(root), "--scene", "scene_999", "--out", str(tmp_path / "a.html")], "no scene 'scene_999'"),
    ]:
        r = CliRunner().invoke(main, ["view", *args])
        assert r.exit_code == 1, r.output
        assert r.output.startswith("Error: ") and expect in r.output and len(r.output.strip().splitlines()) == 1
    pred = tmp_path / "p.json"
    pred.write_text(json.dumps({"objects": [{"id": "object9", "p_action": 0.5, "grasps": {}}]}))
    r = CliRunner().invoke(main, ["view", str(root), "--scene", scene_id, "--pred", str(pred), "--out", "x.html"])
    assert r.exit_code == 1 and "do not match the scene's movable objects" in r.output


def test_view_without_pred_never_imports_torch(dataset, tmp_path):
    root, scene_id, _ = dataset
    code = (
        "import sys; from grnfactory.cli import main\n"
        f"main(['view', {str(root)!r}, '--scene', {scene_id!r}, '--out', {str(tmp_path / 'v.html')!r}],"
        " standalone_mode=False)\n"
        "assert 'torch' not in sys.modules, 'torch imported'\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=os.environ.copy())
    assert r.returncode == 0, r.stderr[-2000:]


def test_scene_file_input_and_clipped_floor(dataset, tmp_path):
    from grnfactory.view.model import clipped_base, drawn_extent

    root, scene_id, _ = dataset
    scene = _scene_and_labels(root, scene_id).scene
    f = tmp_path / "scene.json"
    f.write_text(json.dumps(scene.to_grn_json()))
    out = tmp_path / "s.html"
    r = run("view", str(f), "--robot", "panda", "--out", str(out))
    assert "0 labels" in r.output and out.stat().st_size > 1e6
    b = clipped_base(scene)
    lo, hi = drawn_extent(scene)
    assert b.dimensions[0] <= scene.objects[0].dimensions[0] and b.dimensions[2] == scene.objects[0].dimensions[2]
    assert b.abs_pose.x - b.dimensions[0] / 2 >= lo[0] - 1e-9 and b.abs_pose.x + b.dimensions[0] / 2 <= hi[0] + 1e-9


@pytest.mark.parametrize("name", ["panda", "pr2_right"])
def test_page_kinematics_match_the_robot_registry(name):
    from grnfactory.robots.registry import get_robot
    from grnfactory.view.meshes import chain_fk, kinematic_chain, robot_joint_values

    robot = get_robot(name)
    q = robot.sample_configurations(3, np.random.default_rng(1))
    P = robot.link_poses(q)
    chain = kinematic_chain(name)
    for b in range(3):
        T = chain_fk(chain, robot_joint_values(name, q[b]))
        for i, link in enumerate(robot.link_names):
            assert np.allclose(T[link], P[b, i], atol=1e-5), link
