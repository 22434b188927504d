"""Regenerate the collision model ``<robot>.json`` (spheres) and ``<robot>_triangles.npz``.

    python -m grnfactory.robots.spheres.generate [panda] [pr2]   # rewrites the files beside this script

For every link with collision geometry, its shapes (meshes, boxes, ...) are merged in the link frame.
Sphere centres come from a greedy set cover of deterministic surface samples: candidates are
offset inwards (and outwards, for meshes with inconsistent normals) from the samples, a candidate's
radius is its distance to the surface plus a slack that grows until at most ``MAX_SPHERES`` cover
every sample. Then the rigorous step: the mesh is subdivided (edges <= ``MAX_EDGE``), each piece
is assigned to the sphere needing the least growth to contain its three vertices, and radii grow
to contain them all (+1e-6 m). A ball containing a triangle's vertices contains the triangle
(convexity), so the spheres cover every point of the collision surface: a box or mesh touching the
link touches one of its spheres, and the sphere checker is conservative by construction.

The npz stores, per link, the mesh (``<link>/vertices``, ``<link>/faces``) and per sphere the
faces having a piece inside it (``<link>/sphere_ptr``, ``<link>/sphere_faces``), used by the exact
triangle narrow phase. Deterministic: no random numbers. Needs trimesh (this script only).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from grnfactory.robots.registry import get_robot
from grnfactory.robots.robot import Robot

MAX_EDGE = 0.01  # m, triangle subdivision for the rigorous coverage step
MAX_SPHERES = 32  # per link; the slack grows until this many spheres cover the samples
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


def _surface_samples(verts: np.ndarray, faces: np.ndarray, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Deterministic surface samples (points [M,3], unit normals [M,3]): barycentric grid points of
    every triangle at about ``spacing``."""
    tri = verts[faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area2 = np.linalg.norm(n, axis=1)
    n = n / np.where(area2 > 0, area2, 1.0)[:, None]
    pts, nor = [tri.mean(axis=1)], [n]
    edge = np.max(np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2), axis=1)
    for t, e in enumerate(edge):
        k = int(math.ceil(e / spacing))
        if k < 2:
            continue
        a, b = np.meshgrid(np.arange(k + 1), np.arange(k + 1), indexing="ij")
        m = a + b <= k
        u, v = a[m] / k, b[m] / k
        P = tri[t, 0] + u[:, None] * (tri[t, 1] - tri[t, 0]) + v[:, None] * (tri[t, 2] - tri[t, 0])
        pts.append(P)
        nor.append(np.repeat(n[t][None], len(P), axis=0))
    P, N = np.concatenate(pts), np.concatenate(nor)
    # thin out to at most one sample per spacing-sized voxel (keeps the first, deterministic)
    key = np.floor(P / spacing).astype(np.int64)
    _, first = np.unique(key, axis=0, return_index=True)
    first = np.sort(first)
    return P[first], N[first]


def _min_dist(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    out = np.empty(len(A))
    for i in range(0, len(A), 2048):
        out[i : i + 2048] = np.sqrt(((A[i : i + 2048, None, :] - B[None]) ** 2).sum(-1).min(axis=1))
    return out


def spheres_for_mesh(mesh) -> tuple[np.ndarray, list[np.ndarray]]:
    """[S,4] spheres (x, y, z, r) in the mesh frame covering every triangle of ``mesh``, and per
    sphere the indices of the mesh faces having a (subdivided) piece assigned to it.

    Greedy set cover: candidate centres are pushed inwards (and outwards, since some meshes have
    inconsistent normals) from surface samples; a candidate's radius is its distance to the surface
    plus a slack ``eps``; we repeatedly take the candidate covering most uncovered samples. Then each
    (subdivided) triangle is assigned to the sphere needing the least growth to contain its three
    vertices and radii grow to contain them all -- the rigorous coverage step.
    """
    import trimesh

    lo, hi = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
    extent = float(np.max(hi - lo))
    spacing = max(0.006, extent / 40.0)
    eps = max(0.006, extent / 40.0)
    verts, faces, origin = trimesh.remesh.subdivide_to_size(
        mesh.vertices, mesh.faces, max_edge=max(MAX_EDGE, 2 * spacing), max_iter=20, return_index=True
    )
    S, Nrm = _surface_samples(np.asarray(mesh.vertices), np.asarray(mesh.faces), spacing)
    depths = np.array([0.25, 0.5, 1.0, 1.5, 2.0, 3.0]) * max(0.01, extent / 12.0)
    step = max(1, len(S) // 450)
    cand = np.concatenate(
        [S[::step] - d * Nrm[::step] for d in depths] + [S[::step] + d * Nrm[::step] for d in depths[:3]]
    )
    dist = np.empty((len(cand), len(S)), dtype=np.float32)
    for i in range(0, len(cand), 512):
        dist[i : i + 512] = np.sqrt(((cand[i : i + 512, None, :] - S[None]) ** 2).sum(-1))
    D = dist.min(axis=1).astype(np.float64)
    while True:
        R = D + eps
        cover = dist <= R[:, None].astype(np.float32)
        uncovered = np.ones(len(S), dtype=bool)
        chosen: list[int] = []
        while uncovered.any() and len(chosen) < MAX_SPHERES:
            gain = cover[:, uncovered].sum(axis=1)
            k = int(np.argmax(gain))
            chosen.append(k)
            uncovered &= ~cover[k]
        if not uncovered.any():
            break
        eps *= 1.25
    C, r = cand[chosen].copy(), R[chosen].copy()
    tri = verts[faces]
    far = np.linalg.norm(tri[:, None, :, :] - C[None, :, None, :], axis=-1).max(axis=2)  # [T,k]
    assign = np.argmin(far - r[None], axis=1)
    out, tris = [], []
    for j in range(len(C)):
        sel = assign == j
        if np.any(sel):
            rj = max(r[j], float(far[sel, j].max()))
            out.append([*C[j], rj + 1e-6])
            tris.append(np.unique(origin[sel]))  # original faces with a piece inside this sphere
    return np.array(out), tris


def generate(robot: Robot) -> tuple[dict, dict[str, np.ndarray]]:
    """(sphere JSON data, triangle arrays for the exact narrow phase) of every collision link."""
    links = {}
    arrays: dict[str, np.ndarray] = {}
    done: dict[
        tuple, tuple[list, dict[str, np.ndarray]]
    ] = {}  # identical shape lists (left/right arm links) are computed once
    for link in robot.link_names:
        shapes = robot.tree.model.links.get(link, [])
        key = tuple((sh.kind, str(sh.mesh_path), sh.params, sh.origin.round(9).tobytes()) for sh in shapes)
        if key in done:
            links[link] = done[key][0]
            for name, a in done[key][1].items():
                arrays[f"{link}/{name}"] = a
            continue
        mesh = link_mesh(robot, link)
        if mesh is None:
            continue
        print(f"  {link}", flush=True)
        sph, tris = spheres_for_mesh(mesh)
        links[link] = [[round(float(v), 7) for v in s[:3]] + [math.ceil(float(s[3]) * 1e6) / 1e6] for s in sph]
        # the coverage radius was computed for the unrounded centre: grow it by the rounding error
        for row, s in zip(links[link], sph):
            row[3] = math.ceil((row[3] + float(np.linalg.norm(np.array(row[:3]) - s[:3]))) * 1e6) / 1e6
        arr = {
            "vertices": np.asarray(mesh.vertices, dtype=np.float64),
            "faces": np.asarray(mesh.faces, dtype=np.int64),
            "sphere_ptr": np.cumsum([0] + [len(t) for t in tris]).astype(np.int64),
            "sphere_faces": np.concatenate(tris).astype(np.int64),
        }
        done[key] = (links[link], arr)
        for name, a in arr.items():
            arrays[f"{link}/{name}"] = a
    return {
        "comment": "generated by grnfactory/robots/spheres/generate.py; do not edit by hand",
        "urdf_model": robot.tree.model.name,
        "max_edge": MAX_EDGE,
        "links": links,
    }, arrays


def _dump(d: dict) -> str:
    """JSON with one sphere per line (diff-friendly)."""
    lines = [
        "{",
        f' "comment": {json.dumps(d["comment"])},',
        f' "urdf_model": {json.dumps(d["urdf_model"])},',
        f' "max_edge": {d["max_edge"]},',
        ' "links": {',
    ]
    items = list(d["links"].items())
    for i, (k, v) in enumerate(items):
        end = "]" if i == len(items) - 1 else "],"
        lines.append(f"  {json.dumps(k)}: [" + ", ".join(json.dumps(s) for s in v) + end)
    lines += [" }", "}"]
    return "\n".join(lines) + "\n"


def main() -> None:
    import sys

    wanted = sys.argv[1:] or ["panda", "pr2"]
    for name, robot_name in (("panda.json", "panda"), ("pr2.json", "pr2_right")):
        if name[:-5] not in wanted:
            continue
        data, arrays = generate(get_robot(robot_name))
        (HERE / name).write_text(_dump(data))
        np.savez_compressed(HERE / name.replace(".json", "_triangles.npz"), **arrays)  # type: ignore[arg-type]
        n = sum(len(v) for v in data["links"].values())
        print(f"{name}: {len(data['links'])} links, {n} spheres")


if __name__ == "__main__":
    main()
