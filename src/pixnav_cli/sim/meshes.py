"""Room surfaces as textured triangle meshes: axis-aligned quads with UVs in metres, written as OBJ files.

pybullet's EGL renderer cannot draw vertex-defined meshes, so every mesh goes through a Wavefront OBJ in the
cache folder, named by its content and written once (several processes may race to write it: the last
``os.replace`` wins with identical bytes).
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numpy as np

from pixnav_cli.sim.textures import cache_dir


def cached_file(key: str, suffix: str, write) -> Path:
    """A file in the cache's mesh folder named by the sha1 of `key` (its content), written once by
    `write(tmp)` and renamed into place (racing processes write identical bytes: the last rename wins)."""
    folder = cache_dir().parent / "meshes"
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{hashlib.sha1(key.encode()).hexdigest()[:20]}{suffix}"
    if not path.exists():
        tmp = path.with_name(f"{path.stem}.{os.getpid()}.tmp{suffix}")
        write(tmp)
        os.replace(tmp, path)
    return path


class Mesh:
    """Accumulates axis-aligned quads with UVs in metres / period."""

    def __init__(self, period: float):
        self.period = period
        self.v: list = []
        self.n: list = []
        self.uv: list = []
        self.idx: list = []

    def quad(self, corners: np.ndarray, normal: np.ndarray) -> None:
        axis = int(np.argmax(np.abs(normal)))
        a, b = [(1, 2), (0, 2), (0, 1)][axis]
        base = len(self.v)
        c = corners
        if np.dot(np.cross(c[1] - c[0], c[2] - c[0]), normal) < 0:  # counter-clockwise seen from the normal
            c = c[::-1]
        for p in c:
            self.v.append(p.tolist())
            self.n.append(normal.tolist())
            self.uv.append([p[a] / self.period, p[b] / self.period])
        self.idx += [base, base + 1, base + 2, base, base + 2, base + 3]

    def obj_file(self) -> Path:
        """The mesh as a Wavefront OBJ in the cache folder (named by its content, written once)."""
        lines = [f"v {x:.5f} {y:.5f} {z:.5f}" for x, y, z in self.v]
        lines += [f"vt {u:.5f} {v:.5f}" for u, v in self.uv]
        lines += [f"vn {x:.0f} {y:.0f} {z:.0f}" for x, y, z in self.n]
        lines += [f"f {a}/{a}/{a} {b}/{b}/{b} {c}/{c}/{c}" for a, b, c in np.array(self.idx).reshape(-1, 3) + 1]
        text = "\n".join(lines) + "\n"
        return cached_file(text, ".obj", lambda tmp: tmp.write_text(text))

    def box_sides(self, lo, hi, bottom: bool = False, room=None) -> None:
        """The vertical faces of a box (and its underside for lintels), except faces on the room's outline
        that look out of the room: no camera ever sees those."""
        x0, y0, z0 = lo
        x1, y1, z1 = hi
        P = np.array
        eps = 1e-6
        if room is None or abs(x0 - room.x0) > eps:
            self.quad(P([[x0, y0, z0], [x0, y1, z0], [x0, y1, z1], [x0, y0, z1]]), P([-1.0, 0, 0]))
        if room is None or abs(x1 - room.x1) > eps:
            self.quad(P([[x1, y0, z0], [x1, y1, z0], [x1, y1, z1], [x1, y0, z1]]), P([1.0, 0, 0]))
        if room is None or abs(y0 - room.y0) > eps:
            self.quad(P([[x0, y0, z0], [x1, y0, z0], [x1, y0, z1], [x0, y0, z1]]), P([0, -1.0, 0]))
        if room is None or abs(y1 - room.y1) > eps:
            self.quad(P([[x0, y1, z0], [x1, y1, z0], [x1, y1, z1], [x0, y1, z1]]), P([0, 1.0, 0]))
        if bottom:
            self.quad(P([[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0]]), P([0, 0, -1.0]))
