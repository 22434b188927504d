"""The viewer's data model: per panel (ground truth, prediction) the colour class of every object and
grasp type, obstruction ratios, hover text; the robots and the trajectories the page can play.

Colour classes of a grasp type: ``feasible``; ``undecided`` (only planner timeouts, never
infeasible); ``no_ik`` (no candidate has an IK solution: the robot is drawn red, as in GRN Fig. 1);
``infeasible`` (IK exists, every candidate fails later: obstruction, motion); ``unknown`` (no label).
A prediction's type is ``feasible`` when P(F) >= 0.5, else ``no_ik`` when P(IK) < 0.5, else
``infeasible``.
"""

from __future__ import annotations

import html
from typing import Any

import numpy as np

from grnfactory.labels import GRASP_TYPES, AnnotationStatus, ObjectAnnotation
from grnfactory.scene import ObjectKind, Scene, SceneObject
from grnfactory.view.inputs import ViewInputs, registry_robot
from grnfactory.view.meshes import kinematic_chain, pose_matrix, robot_joint_values, robot_link_meshes

CLASS_COLOURS: dict[str, str] = {
    "feasible": "#1a9850",
    "infeasible": "#d73027",
    "no_ik": "#111111",
    "undecided": "#f59e0b",
    "unknown": "#9e9ac8",
    "error": "#7f7f7f",
}
CLASS_NAMES: dict[str, str] = {
    "feasible": "feasible",
    "infeasible": "infeasible (IK exists)",
    "no_ik": "no IK solution",
    "undecided": "undecided (planner timeout or undecided straight motion)",
    "unknown": "not labelled",
    "error": "annotation error",
}
FIXED_COLOURS = {ObjectKind.BASE: "#d9d4c7", ObjectKind.STRUCTURE: "#b08a5a", ObjectKind.OBSTACLE: "#5b6770"}
SUPPORT_COLOUR = "#caa472"
ROBOT_COLOUR = "#9aa3ad"
NO_IK_ROBOT_COLOUR = "#e41a1c"
TARGET_COLOUR = "#e7298a"
#: obstruction ratio gradient (rho 0 -> 1): light to dark blue, a hue no other class uses
RHO_STOPS: tuple[tuple[float, str], ...] = ((0.0, "#c6dbef"), (0.5, "#2171b5"), (1.0, "#08306b"))


def fixed_colour(o: SceneObject) -> str:
    if o.kind is ObjectKind.STRUCTURE and o.support:
        return SUPPORT_COLOUR
    return FIXED_COLOURS.get(o.kind, FIXED_COLOURS[ObjectKind.OBSTACLE])


def rho_colour(rho: float) -> str:
    """The gradient colour of an obstruction ratio in [0, 1] (hex)."""
    rho = min(max(float(rho), 0.0), 1.0)
    for (a, ca), (b, cb) in zip(RHO_STOPS, RHO_STOPS[1:]):
        if rho <= b:
            t = (rho - a) / (b - a)
            rgb = [round(int(ca[k : k + 2], 16) * (1 - t) + int(cb[k : k + 2], 16) * t) for k in (1, 3, 5)]
            return "#" + "".join(f"{v:02x}" for v in rgb)
    return RHO_STOPS[-1][1]


def truth_type_class(a: ObjectAnnotation | None, g: str) -> str:
    if a is None:
        return "unknown"
    if a.status is AnnotationStatus.ERROR:
        return "error"
    t = a.type_labels(g)
    if t.feasible:
        return "feasible"
    if t.undecided:
        return "undecided"
    return "no_ik" if not t.ik_feasible else "infeasible"


def truth_object_class(a: ObjectAnnotation | None) -> str:
    if a is None:
        return "unknown"
    if a.status is AnnotationStatus.ERROR:
        return "error"
    if a.action_feasible:
        return "feasible"
    return "undecided" if a.action_undecided else "infeasible"


def pred_type_class(entry: dict[str, Any]) -> str:
    if entry["p_feasible"] >= 0.5:
        return "feasible"
    p_ik = entry.get("p_ik")
    return "no_ik" if p_ik is not None and p_ik < 0.5 else "infeasible"


def _truth_panel(scene: Scene, labels: dict[str, ObjectAnnotation]) -> dict[str, Any]:
    objects: dict[str, Any] = {}
    for o in scene.movable:
        a = labels.get(o.id)
        types = {}
        for g in GRASP_TYPES:
            ok = a is not None and a.status is AnnotationStatus.OK
            t = a.type_labels(g) if ok and a is not None else None
            types[g] = {
                "cls": truth_type_class(a, g),
                "ik": bool(t.ik_feasible) if t is not None else None,
                "rho": {oid: round(n / t.grasps_tried, 4) for oid, n in t.obstructors} if t is not None else {},
            }
        objects[o.id] = {"cls": truth_object_class(a), "types": types, "info": truth_info(o.id, a)}
    return {"kind": "truth", "title": "ground truth (planner labels)", "objects": objects}


def _pred_panel(scene: Scene, pred: dict[str, Any]) -> dict[str, Any]:
    by_id = {p["id"]: p for p in pred["objects"]}
    objects: dict[str, Any] = {}
    for o in scene.movable:
        p = by_id[o.id]
        types = {}
        for g in GRASP_TYPES:
            e = p["grasps"][g]
            types[g] = {
                "cls": pred_type_class(e),
                "ik": None if e.get("p_ik") is None else bool(e["p_ik"] >= 0.5),
                "rho": {ob["id"]: float(ob["ratio"]) for ob in e.get("obstructors", [])},
            }
        objects[o.id] = {
            "cls": "feasible" if p["action_feasible"] else "infeasible",
            "types": types,
            "info": pred_info(p),
        }
    model = str(pred.get("model") or "model").upper()
    return {"kind": "pred", "title": f"prediction ({model})", "objects": objects}


def _plain_panel(scene: Scene) -> dict[str, Any]:
    objects = {
        o.id: {
            "cls": "unknown",
            "types": {g: {"cls": "unknown", "ik": None, "rho": {}} for g in GRASP_TYPES},
            "info": f"<b>{o.id}</b>: no labels or prediction given",
        }
        for o in scene.movable
    }
    return {"kind": "scene", "title": "scene", "objects": objects}


def truth_info(oid: str, a: ObjectAnnotation | None) -> str:
    """The label record of one object as an HTML snippet (hover text and side panel)."""
    if a is None:
        return f"<b>{html.escape(oid)}</b>: no label record"
    if a.status is AnnotationStatus.ERROR:
        return f"<b>{html.escape(oid)}</b>: annotation error: {html.escape(a.error or '')}"
    head = f"<b>{html.escape(oid)}</b>: {truth_object_class(a)} · failing stage {a.failing_stage} · planning {a.planning_time_s:.2f} s"
    rows = []
    for t in a.types:
        counts = ", ".join(f"{k} {v}" for k, v in sorted(t.outcomes.items(), key=lambda kv: -kv[1]) if v)
        obs = ", ".join(f"{html.escape(oid2)} ρ={n / t.grasps_tried:.2f}" for oid2, n in t.obstructors)
        ik = "IK ✓" if t.ik_feasible else "IK ✗"
        rows.append(
            f"{t.grasp_type}: {truth_type_class(a, t.grasp_type)} · {ik} · {t.grasps_tried} grasps ({counts})"
            + (f" · obstructors {obs}" if obs else "")
        )
    return head + "<br>" + "<br>".join(rows)


def pred_info(p: dict[str, Any]) -> str:
    """One predicted object as an HTML snippet."""
    head = f"<b>{html.escape(str(p['id']))}</b>: P(action) = {p['p_action']:.2f}"
    rows = []
    for g in GRASP_TYPES:
        e = p["grasps"][g]
        s = f"{g}: P(F) {e['p_feasible']:.2f}"
        if e.get("p_ik") is not None:
            s += f" · P(IK) {e['p_ik']:.2f}"
        if e.get("cause"):
            s += f" · {e['cause']}"
        obs = ", ".join(f"{html.escape(ob['id'])} ρ={ob['ratio']:.2f}" for ob in e.get("obstructors", [])[:4])
        rows.append(s + (f" · {obs}" if obs else ""))
    return head + "<br>" + "<br>".join(rows)


def panels(inp: ViewInputs) -> list[dict[str, Any]]:
    """The panels side by side: ground truth and/or prediction (a plain scene if neither)."""
    out = []
    if inp.labels:
        out.append(_truth_panel(inp.scene, inp.labels))
    if inp.pred is not None:
        out.append(_pred_panel(inp.scene, inp.pred))
    return out or [_plain_panel(inp.scene)]


def _r(a: np.ndarray, nd: int = 4) -> list[Any]:
    return np.round(np.asarray(a, dtype=np.float64), nd).tolist()


def robot_model(name: str, base: np.ndarray) -> dict[str, Any]:
    """One drawn robot: kinematic chain, link meshes (link frame), base transform, home values."""
    from grnfactory.robots.registry import get_robot

    meshes = robot_link_meshes(name)
    return {
        "name": name,
        "chain": kinematic_chain(name),
        "links": [{"link": m.link, "v": _r(m.vertices.reshape(-1))} for m in meshes],
        "base": _r(base.reshape(-1), 6),
        "home": robot_joint_values(name),
        "tcp_link": get_robot(name).gripper.tcp_link,
    }


def _grasp_index(robot_name: str, base: np.ndarray, points: np.ndarray, obj: SceneObject, gtype: str | None) -> int:
    """The trajectory index where the hand holds ``obj``: the TCP closest to one of the object's grasp
    candidates (of ``gtype``, or of any type)."""
    from grnfactory.robots.grasps import sample_grasps
    from grnfactory.robots.registry import get_robot

    robot = get_robot(robot_name)
    tcp = (base[None] @ robot.tcp_pose(points))[:, :3, 3]
    gs = sample_grasps(obj, robot)
    cands = np.concatenate([gs[g].poses[:, :3, 3] for g in ([gtype] if gtype in gs else list(gs))])
    d = np.linalg.norm(tcp[:, None, :] - cands[None, :, :], axis=2).min(axis=1)
    return int(np.argmin(d))


def _attachment(robot_name: str, base: np.ndarray, q: np.ndarray, obj: SceneObject) -> list[Any]:
    """Object pose relative to the TCP link at configuration q ([16] row-major)."""
    from grnfactory.robots.registry import get_robot

    robot = get_robot(robot_name)
    link = robot.link_poses(q[None], [robot.gripper.tcp_link])[0, 0]
    rel = np.linalg.inv(base @ link) @ pose_matrix(*obj.abs_pose.as_tuple())
    return _r(rel.reshape(-1), 6)


def label_timelines(inp: ViewInputs) -> list[dict[str, Any]]:
    """One playable timeline per stored feasible trajectory: home -> pre-grasp -> grasp -> lift, the
    object carried from the grasp on."""
    if inp.robot is None:
        return []
    from grnfactory.robots.registry import get_robot

    robot = get_robot(inp.robot)
    out = []
    for o in inp.scene.movable:
        a = inp.labels.get(o.id)
        if a is None or a.trajectory is None or len(a.trajectory) == 0:
            continue
        pts = np.asarray(a.trajectory, dtype=np.float64)
        if pts.shape[1] != robot.dof:
            continue
        ig = _grasp_index(inp.robot, np.eye(4), pts, o, a.trajectory_grasp_type)
        seg = {
            "robot": 0,
            "joints": list(robot.joint_names),
            "points": _r(pts, 5),
            "mode": "pick",
            "object": o.id,
            "grasp": ig,
            "rel": _attachment(inp.robot, np.eye(4), pts[ig], o),
            "text": f"{o.id}: {a.trajectory_grasp_type} grasp #{a.trajectory_grasp_index} (stored trajectory)",
        }
        out.append({"name": f"{o.id} · {a.trajectory_grasp_type} (label trajectory)", "segments": [seg]})
    return out


def plan_robots(plan: dict[str, Any]) -> tuple[list[dict[str, Any]], dict[str, int]]:
    """Drawn robots of a plan and plan-robot name -> drawn index. The two arms of one PR2 (same
    base pose) are one drawn robot whose joints both arms' steps set."""
    drawn: list[dict[str, Any]] = []
    index: dict[str, int] = {}
    keys: dict[tuple[str, tuple[float, ...]], int] = {}
    for name, r in plan["robots"].items():
        reg = registry_robot(name)
        family = reg.split("_")[0]
        pose = tuple(round(float(v), 6) for v in r["base_pose"])
        key = (family, pose)
        if key not in keys:
            keys[key] = len(drawn)
            drawn.append(robot_model(reg, pose_matrix(*pose)))
        index[name] = keys[key]
    return drawn, index


def plan_timeline(plan: dict[str, Any], scene: Scene, index: dict[str, int]) -> dict[str, Any]:
    """The plan's steps as one timeline: a pick carries its object from the grasp on, a place puts
    it down at its ``object_pose`` at the step's end."""
    segs = []
    for k, s in enumerate(plan["steps"]):
        reg = registry_robot(s["robot"])
        base = pose_matrix(*(float(v) for v in plan["robots"][s["robot"]]["base_pose"]))
        pts = np.asarray(s.get("trajectory") or [], dtype=np.float64).reshape(-1, len(s["joint_names"]))
        seg: dict[str, Any] = {
            "robot": index[s["robot"]],
            "joints": list(s["joint_names"]),
            "points": _r(pts, 5),
            "mode": s["action"],
            "object": s["object"],
            "pose": _r(pose_matrix(*(float(v) for v in s["object_pose"])).reshape(-1), 6),
            "text": f"step {k + 1}/{len(plan['steps'])}: {s['robot']} {s['action']}s {s['object']}"
            + (f" ({s['grasp_type']})" if s.get("grasp_type") else ""),
            "grasp": 0,
            "rel": None,
        }
        if s["action"] == "pick" and len(pts) and s["object"] in {o.id for o in scene.objects}:
            from grnfactory.robots.registry import get_robot

            robot = get_robot(reg)
            if list(s["joint_names"]) == list(robot.joint_names):
                x, y, z, yaw = (float(v) for v in s["object_pose"])
                o = scene.get(s["object"])
                held = type(o)(
                    o.id, o.kind, o.dimensions, o.pose, type(o.abs_pose)(x, y, z, yaw), o.frame_id, o.fixed, o.support
                )
                seg["grasp"] = _grasp_index(reg, base, pts, held, s.get("grasp_type"))
                seg["rel"] = _attachment(reg, base, pts[seg["grasp"]], held)
        segs.append(seg)
    status = plan.get("status", "?")
    return {"name": f"plan: {len(segs)} steps ({plan.get('planner', '?')}, {status})", "segments": segs}


def scene_objects(scene: Scene) -> list[dict[str, Any]]:
    return [
        {
            "id": o.id,
            "kind": o.kind.value,
            "fixed": o.fixed,
            "support": o.support,
            "dims": [float(v) for v in o.dimensions],
            "pose": _r(pose_matrix(*o.abs_pose.as_tuple()).reshape(-1), 6),
            "colour": fixed_colour(o) if o.fixed else None,
        }
        for o in scene.objects
    ]


def arrow_length(o: SceneObject) -> float:
    """Approach arrow length (m): long enough to read, short next to small boxes."""
    return float(min(0.12, max(0.06, 0.8 * max(o.dimensions))))


def face_centre_and_approach(o: SceneObject, g: str) -> tuple[np.ndarray, np.ndarray]:
    """Centre of the face entered by grasp type ``g`` and the approach direction (unit), scene frame."""
    from grnfactory.robots.grasps import GRASP_AXES

    ax, sign = GRASP_AXES[g]
    n = np.zeros(3)
    n[ax] = sign
    T = pose_matrix(*o.abs_pose.as_tuple())
    centre = T[:3, :3] @ (n * np.asarray(o.dimensions) / 2) + T[:3, 3]
    return centre, -(T[:3, :3] @ n)


def drawn_extent(scene: Scene, margin: float = 0.25) -> tuple[np.ndarray, np.ndarray]:
    """The x/y region worth drawing (m): every object but the base, the robot origin, plus a margin."""
    from grnfactory.view.meshes import box_corners

    pts = [np.zeros((1, 3))] + [box_corners(o) for o in scene.objects if o.kind is not ObjectKind.BASE]
    P = np.concatenate(pts)[:, :2]
    return P.min(axis=0) - margin, P.max(axis=0) + margin


def clipped_base(scene: Scene, margin: float = 0.25) -> SceneObject:
    """The ``base`` cut down to :func:`drawn_extent` (a 3 m floor would dwarf a 5 cm box)."""
    from dataclasses import replace

    from grnfactory.scene import Pose

    b = scene.objects[0]
    if b.kind is not ObjectKind.BASE or abs(b.abs_pose.yaw) > 1e-9:
        return b
    lo, hi = drawn_extent(scene, margin)
    half = np.asarray(b.dimensions[:2]) / 2
    c = np.array([b.abs_pose.x, b.abs_pose.y])
    lo, hi = np.maximum(lo, c - half), np.minimum(hi, c + half)
    if np.any(hi <= lo):
        return b
    mid = (lo + hi) / 2
    p = Pose(float(mid[0]), float(mid[1]), b.abs_pose.z, 0.0)
    return replace(b, dimensions=(float(hi[0] - lo[0]), float(hi[1] - lo[1]), b.dimensions[2]), pose=p, abs_pose=p)
