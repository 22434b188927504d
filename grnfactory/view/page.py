"""The one-file HTML page: a Plotly figure (one 3D scene per panel) plus the page's own controls.

The page embeds the plotly.js bundle that ships inside the ``plotly`` Python package (nothing is
fetched at view time), the figure as JSON (written by plotly's serialiser), the data the controls
need (robot kinematic chains and link meshes, trajectories, labels per panel) and ``viewer.js``,
which draws the robot by forward kinematics, plays trajectories and plans, and recolours the
obstructors of the selected object by their ratio.
"""

from __future__ import annotations

import html
import json
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from grnfactory.labels import GRASP_TYPES
from grnfactory.view import model as vm
from grnfactory.view.inputs import ViewInputs
from grnfactory.view.meshes import BOX_EDGES, BOX_TRIANGLES, box_corners, robot_mesh_at

#: per panel, the traces viewer.js updates, in this order
TRACE_ROLES = ("fixed", "fixed_edges", "movable", "movable_edges")


def _mesh_arrays(objs: list[Any]) -> tuple[np.ndarray, np.ndarray]:
    if not objs:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    v = np.concatenate([box_corners(o) for o in objs])
    f = np.concatenate([BOX_TRIANGLES + 8 * k for k in range(len(objs))])
    return v, f


def _edge_trace(go: Any, objs: list[Any], colour: str, width: float) -> Any:
    """The outline of the boxes ``objs`` as one line trace (no hover, no legend entry)."""
    ex, ey, ez = _edges(objs)
    return go.Scatter3d(
        x=ex, y=ey, z=ez, mode="lines", line={"color": colour, "width": width}, hoverinfo="skip", showlegend=False
    )


def _edges(objs: list[Any]) -> tuple[list[Any], list[Any], list[Any]]:
    xs: list[Any] = []
    ys: list[Any] = []
    zs: list[Any] = []
    for o in objs:
        c = box_corners(o)
        for a, b in BOX_EDGES:
            xs += [c[a, 0], c[b, 0], None]
            ys += [c[a, 1], c[b, 1], None]
            zs += [c[a, 2], c[b, 2], None]
    return xs, ys, zs


def _arrow_heads(
    heads: list[tuple[np.ndarray, np.ndarray, str]], length: float = 0.03, radius: float = 0.012
) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Square pyramids with their tip at each point, pointing along each unit direction (one mesh:
    vertices [5n,3], triangles [6n,3], a colour per triangle); cheaper to draw than cone traces."""
    verts, faces, colours = [], [], []
    for k, (tip, d, colour) in enumerate(heads):
        a = np.array([1.0, 0.0, 0.0]) if abs(d[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        u = np.cross(d, a)
        u /= np.linalg.norm(u)
        w = np.cross(d, u)
        base = tip - d * length
        verts += [tip] + [base + radius * (cu * u + cw * w) for cu, cw in ((1, 0), (0, 1), (-1, 0), (0, -1))]
        b = 5 * k
        faces += [[b, b + 1, b + 2], [b, b + 2, b + 3], [b, b + 3, b + 4], [b, b + 4, b + 1]]
        faces += [[b + 1, b + 3, b + 2], [b + 1, b + 4, b + 3]]
        colours += [colour] * 6
    return np.array(verts), np.array(faces), colours


def default_eye(scene: Any) -> dict[str, float]:
    """Camera eye on the side of the movable objects, 35 degrees off their bearing from the robot, so
    that the objects stand between the camera and the robot instead of behind it."""
    xy = np.array([[o.abs_pose.x, o.abs_pose.y] for o in scene.movable]).reshape(-1, 2)
    c = xy.mean(axis=0) if len(xy) else np.zeros(2)
    bearing = float(np.arctan2(c[1], c[0])) if np.linalg.norm(c) > 0.05 else float(np.pi + 0.83)
    a = bearing + np.radians(35.0)
    return {"x": round(1.75 * float(np.cos(a)), 3), "y": round(1.75 * float(np.sin(a)), 3), "z": 0.95}


def build_figure(inp: ViewInputs, pans: list[dict[str, Any]], robots: list[dict[str, Any]]) -> tuple[Any, dict]:
    """The Plotly figure and, per panel, the indices of the traces the page updates."""
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    n = len(pans)
    fig = make_subplots(
        rows=1,
        cols=n,
        specs=[[{"type": "scene"}] * n],
        subplot_titles=[p["title"] for p in pans],
        horizontal_spacing=0.01,
    )
    scene = inp.scene
    fixed = [vm.clipped_base(scene) if o.kind.value == "base" else o for o in scene.objects if o.fixed]
    movable = list(scene.movable)
    fv, ff = _mesh_arrays(fixed)
    mv, mf = _mesh_arrays(movable)
    indices: dict[str, list[Any]] = {r: [] for r in TRACE_ROLES}
    indices["robots"] = []
    seen_legend: set[str] = set()
    annotations: list[list[dict[str, Any]]] = []

    def add(trace: Any, col: int) -> int:
        fig.add_trace(trace, row=1, col=col)
        return len(fig.data) - 1

    def legend(name: str) -> bool:
        first = name not in seen_legend
        seen_legend.add(name)
        return first

    for k, pan in enumerate(pans):
        col = k + 1
        fixed_text = [f"{o.id} ({o.kind.value}{', support' if o.support else ''})" for o in fixed for _ in range(8)]
        indices["fixed"].append(
            add(
                go.Mesh3d(
                    x=fv[:, 0],
                    y=fv[:, 1],
                    z=fv[:, 2],
                    i=ff[:, 0],
                    j=ff[:, 1],
                    k=ff[:, 2],
                    facecolor=[vm.fixed_colour(o) for o in fixed for _ in range(12)],
                    flatshading=True,
                    opacity=1.0,
                    name="fixed objects",
                    legendgroup="fixed",
                    showlegend=legend("fixed"),
                    hovertext=fixed_text,
                    hoverinfo="text",
                    lighting={"ambient": 0.6, "diffuse": 0.6, "specular": 0.05},
                ),
                col,
            )
        )
        indices["fixed_edges"].append(add(_edge_trace(go, fixed, "#555", 1.5), col))
        mcol = [vm.CLASS_COLOURS[pan["objects"][o.id]["cls"]] for o in movable for _ in range(12)]
        mtext = [pan["objects"][o.id]["info"] for o in movable for _ in range(8)]
        indices["movable"].append(
            add(
                go.Mesh3d(
                    x=mv[:, 0],
                    y=mv[:, 1],
                    z=mv[:, 2],
                    i=mf[:, 0],
                    j=mf[:, 1],
                    k=mf[:, 2],
                    facecolor=mcol,
                    flatshading=True,
                    opacity=1.0,
                    name="movable objects (by action label)",
                    legendgroup="movable",
                    showlegend=legend("movable"),
                    hovertext=mtext,
                    hoverinfo="text",
                    lighting={"ambient": 0.65, "diffuse": 0.6},
                ),
                col,
            )
        )
        indices["movable_edges"].append(add(_edge_trace(go, movable, "#111", 2.5), col))
        # object ids above the boxes: scene annotations (an HTML overlay; WebGL text is slow to build)
        annotations.append(
            [
                {
                    "x": o.abs_pose.x,
                    "y": o.abs_pose.y,
                    "z": o.abs_pose.z + o.dimensions[2] / 2 + 0.03,
                    "text": o.id,
                    "showarrow": False,
                    "font": {"size": 11, "color": "#111"},
                    "bgcolor": "rgba(255,255,255,0.6)",
                }
                for o in movable
            ]
        )
        # approach arrows: shafts one trace per colour class (legend entries), heads one mesh
        heads: list[tuple[np.ndarray, np.ndarray, str]] = []
        for cls in vm.CLASS_COLOURS:
            xs: list[Any] = []
            ys: list[Any] = []
            zs: list[Any] = []
            texts: list[Any] = []
            tips, dirs = [], []
            for o in movable:
                for g in GRASP_TYPES:
                    if pan["objects"][o.id]["types"][g]["cls"] != cls:
                        continue
                    c, d = vm.face_centre_and_approach(o, g)
                    L = vm.arrow_length(o)
                    s0 = c - d * L
                    label = f"{o.id} · {g}: {vm.CLASS_NAMES[cls]}"
                    xs += [s0[0], c[0], None]
                    ys += [s0[1], c[1], None]
                    zs += [s0[2], c[2], None]
                    texts += [label, label, None]
                    tips.append(c)
                    dirs.append(d)
            if not tips:
                continue
            colour = vm.CLASS_COLOURS[cls]
            name = f"approach: {vm.CLASS_NAMES[cls]}"
            add(
                go.Scatter3d(
                    x=xs,
                    y=ys,
                    z=zs,
                    mode="lines",
                    line={"color": colour, "width": 6},
                    text=texts,
                    hoverinfo="text",
                    name=name,
                    legendgroup=cls,
                    showlegend=legend(cls),
                ),
                col,
            )
            heads += [(t, d_, colour) for t, d_ in zip(tips, dirs)]
        if heads:
            hv, hf, hc = _arrow_heads(heads)
            add(
                go.Mesh3d(
                    x=hv[:, 0],
                    y=hv[:, 1],
                    z=hv[:, 2],
                    i=hf[:, 0],
                    j=hf[:, 1],
                    k=hf[:, 2],
                    facecolor=hc,
                    flatshading=True,
                    hoverinfo="skip",
                    showlegend=False,
                ),
                col,
            )
        row = []
        for r in robots:
            B = np.asarray(r["base"]).reshape(4, 4)
            v, f = robot_mesh_at(r["name"], r["home"], B)
            row.append(
                add(
                    go.Mesh3d(
                        x=v[:, 0],
                        y=v[:, 1],
                        z=v[:, 2],
                        i=f[:, 0],
                        j=f[:, 1],
                        k=f[:, 2],
                        color=vm.ROBOT_COLOUR,
                        flatshading=True,
                        name=f"robot ({r['name']})",
                        legendgroup="robot",
                        showlegend=legend("robot"),
                        hoverinfo="name",
                        lighting={"ambient": 0.5, "diffuse": 0.8, "specular": 0.2},
                    ),
                    col,
                )
            )
        indices["robots"].append(row)
    eye = default_eye(scene)
    axis = {"showbackground": False, "gridcolor": "#e5e5e5", "zerolinecolor": "#ccc"}
    for k in range(n):
        key = "scene" if k == 0 else f"scene{k + 1}"
        fig.layout[key].update(
            aspectmode="data",
            xaxis={**axis, "title": "x (m)"},
            yaxis={**axis, "title": "y (m)"},
            zaxis={**axis, "title": "z (m)"},
            camera={"eye": eye, "up": {"x": 0, "y": 0, "z": 1}},
            annotations=annotations[k],
        )
    fig.update_layout(
        margin={"l": 0, "r": 0, "t": 30, "b": 0},
        legend={"x": 0.0, "y": 0.0, "bgcolor": "rgba(255,255,255,0.8)"},
        paper_bgcolor="white",
        uirevision="grn",
    )
    return fig, indices


def _json(obj: Any) -> str:
    # "</" would close the <script> element early
    return json.dumps(obj, separators=(",", ":")).replace("</", "<\\/")


def _legend_html() -> str:
    rows = [
        f'<div><span class="sw" style="background:{c}"></span>{html.escape(vm.CLASS_NAMES[k])}</div>'
        for k, c in vm.CLASS_COLOURS.items()
    ]
    rows.append(f'<div><span class="sw" style="background:{vm.TARGET_COLOUR}"></span>selected object</div>')
    rows.append(
        f'<div><span class="sw" style="background:{vm.NO_IK_ROBOT_COLOUR}"></span>robot: no IK for the selected grasp</div>'
    )
    stops = ", ".join(f"{c} {int(100 * t)}%" for t, c in vm.RHO_STOPS)
    rows.append(
        f'<div>obstructors of the selected object, ratio ρ:<div class="grad" style="background:linear-gradient(90deg,{stops})"></div>'
        '<div class="gradlab"><span>0</span><span>0.5</span><span>1</span></div></div>'
    )
    return "\n".join(rows)


def render_html(inp: ViewInputs, title: str | None = None) -> str:
    """The complete page for ``inp`` as one HTML string (self-contained, no external reference)."""
    import plotly
    import plotly.io as pio

    pans = vm.panels(inp)
    if inp.plan is not None:
        robots, index = vm.plan_robots(inp.plan)
        timelines = [vm.plan_timeline(inp.plan, inp.scene, index)]
    elif inp.robot is not None:
        robots = [vm.robot_model(inp.robot, np.eye(4))]
        timelines = vm.label_timelines(inp)
    else:
        robots, timelines = [], []
    fig, indices = build_figure(inp, pans, robots)
    data = {
        "panels": [{"kind": p["kind"], "objects": p["objects"]} for p in pans],
        "traces": indices,
        "objects": vm.scene_objects(inp.scene),
        "robots": robots,
        "timelines": timelines,
        "colours": {
            "classes": vm.CLASS_COLOURS,
            "robot": vm.ROBOT_COLOUR,
            "robot_no_ik": vm.NO_IK_ROBOT_COLOUR,
            "target": vm.TARGET_COLOUR,
            "rho": [list(s) for s in vm.RHO_STOPS],
        },
        "grasp_types": list(GRASP_TYPES),
        "box_edges": BOX_EDGES.tolist(),
    }
    title = title or f"grnfactory view · {inp.scene.scene_id}" + (f" · {inp.robot}" if inp.robot else "")
    js = resources.files("grnfactory.view").joinpath("viewer.js").read_text()
    css = resources.files("grnfactory.view").joinpath("viewer.css").read_text()
    movable = [o.id for o in inp.scene.movable]
    options = "".join(f'<option value="{html.escape(m)}">{html.escape(m)}</option>' for m in movable)
    types = "".join(f'<option value="{g}">{g}</option>' for g in GRASP_TYPES)
    tl = "".join(f'<option value="{k}">{html.escape(t["name"])}</option>' for k, t in enumerate(timelines))
    figure_json = pio.to_json(fig, validate=False).replace("</", "<\\/")
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title>
<style>{css}</style>
<script>window.GRN_ERRORS=[];window.addEventListener("error",function(e){{window.GRN_ERRORS.push(String(e.message));}});</script>
</head><body>
<div id="grn-bar"><b>{html.escape(title)}</b>
<label>object <select id="grn-object"><option value="">(none)</option>{options}</select></label>
<label>grasp <select id="grn-type"><option value="">all types</option>{types}</select></label>
<label>motion <select id="grn-traj"><option value="-1">robot at home</option>{tl}</select></label>
<button id="grn-play" type="button">▶ play</button>
<input id="grn-slider" type="range" min="0" max="0" step="1" value="0" aria-label="trajectory time">
<span id="grn-step"></span></div>
<div id="grn-main"><div id="grn-plot"></div>
<div id="grn-side"><div id="grn-legend">{_legend_html()}</div><div id="grn-info">Select an object (or click a box) to see its record and its obstructors.</div></div></div>
<div id="grn-error" hidden></div>
<pre id="grn-debug" hidden></pre><div id="grn-status" data-ready="0" data-plotly="{plotly.__version__}"></div>
<script>{plotly.offline.get_plotlyjs()}</script>
<script>window.GRN={_json(data)};window.GRN_FIGURE={figure_json};</script>
<script>{js}</script>
</body></html>
"""


def write_view(inp: ViewInputs, out: Path, title: str | None = None) -> Path:
    """Write the page to ``out`` (parents created); returns the path."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(render_html(inp, title), encoding="utf-8")
    return out
