"""A procedural :class:`~pixnav_cli.sim.house.House` as one :class:`SceneMesh`: what the ray caster draws
and what ``pixnav scene --export`` writes in HM3D's layout.

The surfaces are the ones :class:`~pixnav_cli.sim.world.World` gives pybullet: per room a textured floor,
ceiling and its own walls (UVs in metres / the texture's period), every object part a box, cylinder or
sphere in its colour. Two differences, both for the mesh's sake: every box is closed (so a horizontal ray
can tell inside from outside when the nav grid is built from the mesh), and the light is baked into the
vertex colours with TinyRenderer's own formula, ``colour * (ambient + diffuse * max(0, n . l) * light)``
(checked against pybullet: equal to the 8-bit level on lit boxes), so a flat-shaded renderer, as habitat's
is, draws the house as pybullet does.
"""

from __future__ import annotations

import math

import numpy as np

from pixnav_cli.sim.elements import Part
from pixnav_cli.sim.house import House
from pixnav_cli.sim.scan.mesh import MeshMaterial, SceneMesh
from pixnav_cli.sim.textures import period_m, texture_image

CYLINDER_SEGMENTS = 24
SPHERE_RINGS = 12

_AXES = [(1, 2), (0, 2), (0, 1)]  # the in-plane axes of a quad facing along x, y, z


class _Builder:
    """Accumulates triangles with per-vertex uv, normal and colour, per-face material, instance and group."""

    def __init__(self) -> None:
        self.v: list[np.ndarray] = []
        self.n: list[np.ndarray] = []
        self.uv: list[np.ndarray] = []
        self.c: list[np.ndarray] = []
        self.f: list[np.ndarray] = []
        self.mat: list[np.ndarray] = []
        self.inst: list[np.ndarray] = []
        self.grp: list[np.ndarray] = []
        self.nv = 0

    def add(self, v, n, uv, faces, rgba, material: int, instance: int, group: int) -> None:
        v = np.asarray(v, np.float64)
        self.v.append(v)
        self.n.append(np.asarray(n, np.float64))
        self.uv.append(np.zeros((len(v), 2)) if uv is None else np.asarray(uv, np.float64))
        self.c.append(np.broadcast_to(np.asarray(rgba, np.float64), (len(v), 4)))
        faces = np.asarray(faces, np.int64) + self.nv
        self.f.append(faces)
        self.mat.append(np.full(len(faces), material))
        self.inst.append(np.full(len(faces), instance))
        self.grp.append(np.full(len(faces), group))
        self.nv += len(v)

    def quad(self, corners, normal, period: float, material: int, group: int) -> None:
        """An axis-aligned textured quad, counter-clockwise seen from `normal`; uv as World's OBJ meshes."""
        c = np.asarray(corners, np.float64)
        normal = np.asarray(normal, np.float64)
        if np.dot(np.cross(c[1] - c[0], c[2] - c[0]), normal) < 0:
            c = c[::-1]
        a, b = _AXES[int(np.argmax(np.abs(normal)))]
        uv = np.stack([c[:, a] / period, -c[:, b] / period], axis=1)  # OBJ's v up -> glTF's v down
        self.add(c, np.broadcast_to(normal, (4, 3)), uv, [[0, 1, 2], [0, 2, 3]], (1, 1, 1, 1), material, 0, group)


def _box(part: Part) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(vertices (24, 3), normals (24, 3), faces (12, 3)) of a closed box rotated by yaw about z."""
    hx, hy, hz = part.size
    verts, norms, faces = [], [], []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            n = np.zeros(3)
            n[axis] = sign
            a, b = _AXES[axis]
            quad = []
            for sa, sb in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                p = np.zeros(3)
                p[axis] = sign
                p[a], p[b] = sa, sb
                quad.append(p)
            quad = np.array(quad)
            if np.dot(np.cross(quad[1] - quad[0], quad[2] - quad[0]), n) < 0:
                quad = quad[::-1]
            base = len(verts) * 4
            verts.append(quad * (hx, hy, hz))
            norms.append(np.broadcast_to(n, (4, 3)))
            faces += [[base, base + 1, base + 2], [base, base + 2, base + 3]]
    return _placed(np.concatenate(verts), np.concatenate(norms), np.array(faces), part)


def _cylinder(part: Part) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A closed prism of CYLINDER_SEGMENTS sides (smooth side normals, flat caps), axis along z."""
    r, _, hz = part.size
    k = CYLINDER_SEGMENTS
    t = 2 * math.pi * np.arange(k) / k
    ring = np.stack([r * np.cos(t), r * np.sin(t)], axis=1)
    side_n = np.stack([np.cos(t), np.sin(t), np.zeros(k)], axis=1)
    lo = np.column_stack([ring, np.full(k, -hz)])
    hi = np.column_stack([ring, np.full(k, hz)])
    verts = [lo, hi]
    norms = [side_n, side_n]
    i = np.arange(k)
    j = (i + 1) % k
    faces = [np.stack([i, j, k + j], 1), np.stack([i, k + j, k + i], 1)]
    for z, sign in ((-hz, -1.0), (hz, 1.0)):  # caps: a centre vertex and a fan
        base = sum(len(v) for v in verts)
        verts.append(np.vstack([[0, 0, z], np.column_stack([ring, np.full(k, z)])]))
        norms.append(np.broadcast_to([0, 0, sign], (k + 1, 3)))
        fan = np.stack([np.zeros(k, int), 1 + i, 1 + j], 1) if sign > 0 else np.stack([np.zeros(k, int), 1 + j, 1 + i], 1)
        faces.append(fan + base)
    return _placed(np.concatenate(verts), np.concatenate(norms), np.concatenate(faces), part)


def _sphere(part: Part) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r = part.size[0]
    nr, ns = SPHERE_RINGS, 2 * SPHERE_RINGS
    th = np.linspace(0, math.pi, nr + 1)[:, None]
    ph = np.linspace(0, 2 * math.pi, ns + 1)[None, :]
    n = np.stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.broadcast_to(np.cos(th), (nr + 1, ns + 1))], -1)
    n = n.reshape(-1, 3)
    idx = np.arange((nr + 1) * (ns + 1)).reshape(nr + 1, ns + 1)
    a, b, c, d = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
    faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    v = n * r
    e = v[faces]
    good = np.linalg.norm(np.cross(e[:, 1] - e[:, 0], e[:, 2] - e[:, 0]), axis=1) > 1e-12  # pole slivers
    return _placed(v, n, faces[good], part)


def _placed(v: np.ndarray, n: np.ndarray, faces: np.ndarray, part: Part):
    cy, sy = math.cos(part.yaw), math.sin(part.yaw)
    R = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    return v @ R.T + np.asarray(part.center), n @ R.T, faces


_SHAPES = {"box": _box, "cylinder": _cylinder, "sphere": _sphere}


def house_mesh(house: House, bake_light: bool = True) -> SceneMesh:
    """The whole house as one mesh: instance ids of objects on their faces, groups named ``category_id``
    for objects (``chair_12``) and by surface for structure (``room3_floor``)."""
    b = _Builder()
    materials: list[MeshMaterial] = [MeshMaterial("object")]
    groups: list[str] = []
    mat_of: dict[int, int] = {}

    def textured(m) -> int:
        if id(m) not in mat_of:
            mat_of[id(m)] = len(materials)
            materials.append(MeshMaterial(f"{m.kind}_{len(materials)}", texture=texture_image(m)))
        return mat_of[id(m)]

    def group(name: str) -> int:
        groups.append(name)
        return len(groups) - 1

    H = house.wall_height_m
    for r in house.rooms:
        fm, wm, cm = house.floor_materials[r.id], house.wall_materials[r.id], house.ceiling_material
        rect = np.array([[r.x0, r.y0], [r.x1, r.y0], [r.x1, r.y1], [r.x0, r.y1]])
        b.quad(np.column_stack([rect, np.zeros(4)]), (0, 0, 1), period_m(fm), textured(fm), group(f"room{r.id}_floor"))
        b.quad(np.column_stack([rect, np.full(4, H)]), (0, 0, -1), period_m(cm), textured(cm), group(f"room{r.id}_ceiling"))
        g = group(f"room{r.id}_walls")
        for w in (w for w in house.walls if w.room_id == r.id):
            _wall(b, w, period_m(wm), textured(wm), g)
    for o in house.objects:
        g = group(f"{o.category}_{o.id}")
        for q in o.parts:
            v, n, f = _SHAPES[q.shape](q)
            b.add(v, n, None, f, q.rgba, 0, o.id, g)
    for d in house.decor:
        g = group(f"{d.kind}_room{d.room_id}")
        for q in d.parts:
            v, n, f = _SHAPES[q.shape](q)
            b.add(v, n, None, f, q.rgba, 0, 0, g)
    colors = np.concatenate(b.c)
    if bake_light:
        colors = colors * light_factor(np.concatenate(b.n), house.lighting)
    return SceneMesh(
        np.concatenate(b.v).astype(np.float32), np.concatenate(b.f).astype(np.int32), materials,
        np.concatenate(b.mat).astype(np.int32), uv=np.concatenate(b.uv).astype(np.float32),
        colors=colors.astype(np.float32), face_instance=np.concatenate(b.inst).astype(np.int32),
        groups=groups, face_group=np.concatenate(b.grp).astype(np.int32),
    )


def _wall(b: _Builder, w, period: float, material: int, group: int) -> None:
    """A wall box's four sides, and its underside for a lintel (its top is hidden in the ceiling)."""
    x0, y0, z0, x1, y1, z1 = w.x0, w.y0, w.z0, w.x1, w.y1, w.z1
    P = np.array
    b.quad(P([[x0, y0, z0], [x0, y1, z0], [x0, y1, z1], [x0, y0, z1]]), (-1, 0, 0), period, material, group)
    b.quad(P([[x1, y0, z0], [x1, y1, z0], [x1, y1, z1], [x1, y0, z1]]), (1, 0, 0), period, material, group)
    b.quad(P([[x0, y0, z0], [x1, y0, z0], [x1, y0, z1], [x0, y0, z1]]), (0, -1, 0), period, material, group)
    b.quad(P([[x0, y1, z0], [x1, y1, z0], [x1, y1, z1], [x0, y1, z1]]), (0, 1, 0), period, material, group)
    if z0 > 0:
        b.quad(P([[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0]]), (0, 0, -1), period, material, group)


def light_factor(normals: np.ndarray, lighting) -> np.ndarray:
    """(N, 4) RGBA multipliers: TinyRenderer's ``ambient + diffuse * max(0, n . l) * light colour``."""
    d = np.asarray(lighting.direction, float)
    d = d / np.linalg.norm(d)
    lam = np.clip(normals @ d, 0.0, None)[:, None]
    rgb = lighting.ambient + lighting.diffuse * lam * np.asarray(lighting.color, float)[None]
    return np.column_stack([rgb, np.ones(len(normals))])
