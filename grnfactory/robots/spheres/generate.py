"""Regenerate the sphere models ``panda.json`` and ``pr2.json`` from the URDF collision meshes.

    python -m grnfactory.robots.spheres.generate        # rewrites both files beside this script

For every link with collision geometry, its shapes (meshes, boxes) are merged in the link frame,
triangles are subdivided to at most ``MAX_EDGE`` m, sphere centres are placed by k-means over a
deterministic grid of points inside the link's convex hull (so centres lie on the medial region),
and every triangle is assigned to the centre that minimises its farthest vertex. A sphere's radius
is the largest distance from its centre to a vertex of an assigned triangle (+ 1e-6 m): a sphere
containing a triangle's three vertices contains the whole triangle (convexity), so the union of
the spheres covers every point of the collision surface. Therefore a box that intersects the mesh
surface intersects some sphere, and the sphere checker is conservative with respect to an exact
triangle-mesh checker (FCL), by construction.

Deterministic: no random numbers (grid points, farthest-point initialisation, fixed iterations).
Needs trimesh (a development-time dependency of this script only).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from grnfactory.robots.registry import get_robot
from grnfactory.robots.robot import Robot

MAX_EDGE = 0.02  # m, triangle subdivision
SPHERE_PER_M = 25.0  # spheres per metre of the link's longest extent
MAX_SPHERES = 14
GRID = 0.006  # m, interior grid spacing
HERE = Path(__file__).parent


def link_mesh(robot: Robot, link: str):
    """The link's collision shapes merged into one trimesh in the link frame (None if none)."""
    import trimesh

    parts = []
    for shape in robot.tree.model.links.get(link, []):
        if shape.kind == "mesh":
            m = trimesh.load(str(shape.mesh_path), force="mesh")
            m.apply_scale(shape.params)
        elif shape.kind == "box":
            m = trimesh.creation.box(extents=shape.params)
        elif shape.kind == "cylinder":
            m = trimesh.creation.cylinder(radius=shape.params[0], height=shape.params[1], sections=32)
        elif shape.kind == "sphere":
            m = trimesh.creation.icosphere(subdivisions=3, radius=shape.params[0])
        else:
            continue
        m.apply_transform(shape.origin)
        parts.append(m)
    if not parts:
        return None
    return trimesh.util.concatenate(parts)


def _kmeans(points: np.ndarray, k: int, iters: int = 30) -> np.ndarray:
    c0 = points.mean(axis=0)
    centres = [points[int(np.argmax(np.linalg.norm(points - c0, axis=1)))]]
    d = np.linalg.norm(points - centres[0], axis=1)
    while len(centres) < k:
        i = int(np.argmax(d))
        centres.append(points[i])
        d = np.minimum(d, np.linalg.norm(points - points[i], axis=1))
    C = np.array(centres)
    for _ in range(iters):
        lab = np.argmin(((points[:, None, :] - C[None]) ** 2).sum(-1), axis=1)
        for j in range(k):
            if np.any(lab == j):
                C[j] = points[lab == j].mean(axis=0)
    return C


def _interior_points(tri: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Grid points inside the triangle soup by vertical ray parity (a heuristic for placing
    centres only; coverage never depends on it)."""
    xs = np.arange(lo[0] + GRID / 2, hi[0], GRID)
    ys = np.arange(lo[1] + GRID / 2, hi[1], GRID)
    zs = np.arange(lo[2] + GRID / 2, hi[2], GRID)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    P = np.stack([X.ravel(), Y.ravel()], axis=1)  # [C,2]
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    v0, v1 = (b - a)[:, :2], (c - a)[:, :2]
    den = v0[:, 0] * v1[:, 1] - v0[:, 1] * v1[:, 0]
    ok = np.abs(den) > 1e-12
    out = []
    for start in range(0, len(P), 256):
        p = P[start:start + 256]
        w = p[:, None, :] - a[None, :, :2]
        u = (w[..., 0] * v1[None, :, 1] - w[..., 1] * v1[None, :, 0]) / np.where(ok, den, 1.0)
        v = (v0[None, :, 0] * w[..., 1] - v0[None, :, 1] * w[..., 0]) / np.where(ok, den, 1.0)
        hit = ok[None] & (u >= 0) & (v >= 0) & (u + v <= 1)
        zh = a[None, :, 2] + u * (b - a)[None, :, 2] + v * (c - a)[None, :, 2]
        for i in range(len(p)):
            z = np.sort(zh[i][hit[i]])
            if len(z) < 2:
                continue
            cnt = np.searchsorted(z, zs)  # crossings below each grid z
            inside = (cnt % 2) == 1
            for zz in zs[inside]:
                out.append((p[i, 0], p[i, 1], zz))
    return np.array(out) if out else np.zeros((0, 3))


def _enclosing_centre(points: np.ndarray, c: np.ndarray, iters: int = 200) -> np.ndarray:
    """Approximate minimum-enclosing-ball centre (Badoiu-Clarkson iterations from ``c``)."""
    c = c.copy()
    for i in range(iters):
        far = points[int(np.argmax(np.linalg.norm(points - c, axis=1)))]
        c += (far - c) / (i + 2)
    return c


def spheres_for_mesh(mesh) -> np.ndarray:
    """[S,4] spheres (x, y, z, r) in the mesh frame covering every triangle of ``mesh``."""
    import trimesh

    verts, faces = trimesh.remesh.subdivide_to_size(mesh.vertices, mesh.faces, max_edge=MAX_EDGE, max_iter=20)
    lo, hi = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
    pts = _interior_points(mesh.vertices[mesh.faces], lo, hi)
    if len(pts) < 8:
        pts = verts
    extent = float(np.max(hi - lo))
    k = int(min(MAX_SPHERES, max(1, math.ceil(extent * SPHERE_PER_M))))
    k = min(k, len(pts))
    C = _kmeans(pts, k)
    tri = verts[faces]  # [T,3,3]
    for _ in range(4):
        far = np.linalg.norm(tri[:, None, :, :] - C[None, :, None, :], axis=-1).max(axis=2)  # [T,k]
        assign = np.argmin(far, axis=1)
        for j in range(k):
            sel = assign == j
            if np.any(sel):
                C[j] = _enclosing_centre(tri[sel].reshape(-1, 3), C[j])
    far = np.linalg.norm(tri[:, None, :, :] - C[None, :, None, :], axis=-1).max(axis=2)
    assign = np.argmin(far, axis=1)
    out = []
    for j in range(k):
        sel = assign == j
        if not np.any(sel):
            continue
        out.append([*C[j], float(far[sel, j].max()) + 1e-6])
    return np.array(out)


def generate(robot: Robot) -> dict:
    links = {}
    for link in robot.link_names:
        mesh = link_mesh(robot, link)
        if mesh is None:
            continue
        links[link] = [[round(float(v), 7) for v in s[:3]] + [math.ceil(float(s[3]) * 1e6) / 1e6] for s in spheres_for_mesh(mesh)]
    return {
        "comment": "generated by grnfactory/robots/spheres/generate.py; do not edit by hand",
        "urdf_model": robot.tree.model.name,
        "max_edge": MAX_EDGE,
        "links": links,
    }


def _dump(d: dict) -> str:
    """JSON with one sphere per line (diff-friendly)."""
    lines = ["{", f' "comment": {json.dumps(d["comment"])},', f' "urdf_model": {json.dumps(d["urdf_model"])},',
             f' "max_edge": {d["max_edge"]},', ' "links": {']
    items = list(d["links"].items())
    for i, (k, v) in enumerate(items):
        end = "]" if i == len(items) - 1 else "],"
        lines.append(f"  {json.dumps(k)}: [" + ", ".join(json.dumps(s) for s in v) + end)
    lines += [" }", "}"]
    return "\n".join(lines) + "\n"


def main() -> None:
    for name, robot_name in (("panda.json", "panda"), ("pr2.json", "pr2_right")):
        data = generate(get_robot(robot_name))
        (HERE / name).write_text(_dump(data))
        n = sum(len(v) for v in data["links"].values())
        print(f"{name}: {len(data['links'])} links, {n} spheres")


if __name__ == "__main__":
    main()
