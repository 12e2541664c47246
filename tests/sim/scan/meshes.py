"""Small synthetic meshes for the scan tests: quads and closed boxes, wound so their normals point where asked."""

from __future__ import annotations

import numpy as np

from pixnav_cli.sim.scan.mesh import MeshMaterial, SceneMesh

UP, DOWN = (0, 0, 1), (0, 0, -1)


def quad(corners, normal, uv=None, material: MeshMaterial | None = None) -> SceneMesh:
    """Two triangles over 4 corners in order around the quad, wound counter-clockwise seen from `normal`."""
    c = np.asarray(corners, np.float32)
    order = [0, 1, 2, 3]
    if np.dot(np.cross(c[1] - c[0], c[2] - c[0]), normal) < 0:
        order = [0, 3, 2, 1]
    faces = np.array([[order[0], order[1], order[2]], [order[0], order[2], order[3]]], np.int32)
    return SceneMesh(c, faces, [material or MeshMaterial("grey")], np.zeros(2, np.int32),
                     uv=None if uv is None else np.asarray(uv, np.float32))


def floor(x0, y0, x1, y1, z=0.0, normal=UP) -> SceneMesh:
    return quad([(x0, y0, z), (x1, y0, z), (x1, y1, z), (x0, y1, z)], normal)


def box(lo, hi) -> SceneMesh:
    """A closed axis-aligned box, normals outward."""
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    sides = [
        floor(x0, y0, x1, y1, z0, DOWN), floor(x0, y0, x1, y1, z1, UP),
        quad([(x0, y0, z0), (x1, y0, z0), (x1, y0, z1), (x0, y0, z1)], (0, -1, 0)),
        quad([(x0, y1, z0), (x1, y1, z0), (x1, y1, z1), (x0, y1, z1)], (0, 1, 0)),
        quad([(x0, y0, z0), (x0, y1, z0), (x0, y1, z1), (x0, y0, z1)], (-1, 0, 0)),
        quad([(x1, y0, z0), (x1, y1, z0), (x1, y1, z1), (x1, y0, z1)], (1, 0, 0)),
    ]
    return merge(*sides)


def merge(*parts: SceneMesh) -> SceneMesh:
    """One mesh with one material, no names."""
    m = SceneMesh.concat(list(parts))
    m.materials, m.face_material = m.materials[:1], np.zeros(m.n_faces, np.int32)
    return m


def named(**parts: SceneMesh) -> SceneMesh:
    """One mesh whose groups are the keyword names (what a GLB's node names become)."""
    out = []
    for name, p in parts.items():
        p = merge(p)
        p.groups, p.face_group = [name], np.zeros(p.n_faces, np.int32)
        out.append(p)
    return SceneMesh.concat(out)
