"""A scene as one triangle soup: what every scan reader returns and what the ray caster draws.

Conventions: world z up, metres (readers convert habitat's Y-up glTF on load). Faces index ``positions``;
per-vertex ``uv`` and ``colors`` are optional. Each face has a material (an index into ``materials``) and
an instance id (0 = structure or unlabelled). A material is a base colour times an optional texture; the
texture carries the light (habitat's flat shading), so rendering does no lighting of its own.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class MeshMaterial:
    name: str
    base_color: np.ndarray = field(default_factory=lambda: np.ones(4, np.float32))  # (4,) RGBA in [0, 1]
    texture: np.ndarray | None = None  # (H, W, 3) uint8, row 0 = top of the image (glTF's uv (0, 0))


@dataclass
class SceneMesh:
    positions: np.ndarray  # (V, 3) float32, world, z up, metres
    faces: np.ndarray  # (F, 3) int32, counter-clockwise seen from the front
    materials: list[MeshMaterial]
    face_material: np.ndarray  # (F,) int32 index into materials
    uv: np.ndarray | None = None  # (V, 2) float32, glTF convention (v down the image)
    colors: np.ndarray | None = None  # (V, 4) float32 RGBA in [0, 1], multiplies the material
    face_instance: np.ndarray | None = None  # (F,) int32, 0 = structure / unlabelled
    groups: list[str] = field(default_factory=list)  # node or mesh names
    face_group: np.ndarray | None = None  # (F,) int32 index into groups, -1 = unnamed

    @property
    def n_faces(self) -> int:
        return int(len(self.faces))

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        used = self.positions[np.unique(self.faces)] if len(self.faces) else self.positions
        return used.min(axis=0), used.max(axis=0)

    def face_normals(self) -> np.ndarray:
        """(F, 3) unit normals by the counter-clockwise winding (zero for degenerate faces)."""
        v = self.positions[self.faces]
        n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
        norm = np.linalg.norm(n, axis=1, keepdims=True)
        return np.divide(n, norm, out=np.zeros_like(n), where=norm > 0)

    @staticmethod
    def concat(parts: list[SceneMesh]) -> SceneMesh:
        """One mesh of several: materials and groups are appended, indices shifted."""
        pos, faces, fmat, uv, col, inst, fgrp = [], [], [], [], [], [], []
        mats: list[MeshMaterial] = []
        groups: list[str] = []
        nv = 0
        for m in parts:
            V = len(m.positions)
            pos.append(m.positions)
            faces.append(m.faces + nv)
            fmat.append(m.face_material + len(mats))
            uv.append(m.uv if m.uv is not None else np.zeros((V, 2), np.float32))
            col.append(m.colors if m.colors is not None else np.ones((V, 4), np.float32))
            inst.append(m.face_instance if m.face_instance is not None else np.zeros(m.n_faces, np.int32))
            fg = m.face_group if m.face_group is not None else np.full(m.n_faces, -1, np.int32)
            fgrp.append(np.where(fg >= 0, fg + len(groups), -1))
            mats += m.materials
            groups += m.groups
            nv += V
        if not parts:
            return SceneMesh(np.zeros((0, 3), np.float32), np.zeros((0, 3), np.int32), [], np.zeros(0, np.int32))
        return SceneMesh(
            np.concatenate(pos).astype(np.float32), np.concatenate(faces).astype(np.int32), mats,
            np.concatenate(fmat).astype(np.int32),
            uv=np.concatenate(uv).astype(np.float32) if any(m.uv is not None for m in parts) else None,
            colors=np.concatenate(col).astype(np.float32) if any(m.colors is not None for m in parts) else None,
            face_instance=np.concatenate(inst).astype(np.int32), groups=groups,
            face_group=np.concatenate(fgrp).astype(np.int32),
        )
