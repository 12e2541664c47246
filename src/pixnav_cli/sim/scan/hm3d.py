"""HM3D's semantic annotations: ``<scene>.semantic.txt`` and the colours of ``<scene>.semantic.glb``.

The text file's first line is a title; every other line is ``<instance id>,<hex colour>,"<category>",<region>``
(for example ``12,9D7B3F,"chair",3``). In the semantic mesh every face is painted in its instance's colour,
by texture (HM3D) or vertex colour (our exports). A face's colour is read at one point and never
interpolated: the nearest texel at the face's centroid, or its first vertex's colour.
"""

from __future__ import annotations

import csv
import io
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pixnav_cli.errors import InputError
from pixnav_cli.sim.scan.mesh import SceneMesh

TITLE = "HM3D Semantic Annotations"


@dataclass(frozen=True)
class SemanticEntry:
    instance: int
    color: tuple[int, int, int]
    category: str  # free text, as annotated
    region: int


def read_semantic_txt(path: Path) -> list[SemanticEntry]:
    try:
        text = Path(path).read_text()
    except OSError as e:
        raise InputError(f"cannot read {path} ({e.strerror}): check the scan folder") from None
    out = []
    for k, row in enumerate(csv.reader(io.StringIO(text)), 1):
        if k == 1 and row and not row[0].strip().isdigit():
            continue  # the title line
        if not row:
            continue
        try:
            iid, hexcol, cat, region = row[0], row[1], row[2], row[3]
            c = int(hexcol.strip(), 16)
            out.append(SemanticEntry(int(iid), ((c >> 16) & 255, (c >> 8) & 255, c & 255), cat.strip(), int(region)))
        except (ValueError, IndexError):
            raise InputError(f"{path}:{k}: expected 'id,HEXCOLOUR,\"category\",region', got {','.join(row)!r}: "
                             "fix or remove that line") from None
    return out


def write_semantic_txt(path: Path, entries: list[SemanticEntry]) -> None:
    lines = [TITLE] + [f'{e.instance},{"{:02X}{:02X}{:02X}".format(*e.color)},"{e.category}",{e.region}' for e in entries]
    tmp = Path(f"{path}.tmp")
    tmp.write_text("\n".join(lines) + "\n")
    os.replace(tmp, path)


def face_colors(mesh: SceneMesh) -> np.ndarray:
    """(F, 3) uint8: each face's colour in a semantic mesh, read at one point, never interpolated."""
    F = mesh.n_faces
    out = np.zeros((F, 3), np.uint8)
    if mesh.colors is not None:
        out[:] = np.rint(mesh.colors[mesh.faces[:, 0], :3] * 255).astype(np.uint8)
    base = np.rint(np.stack([m.base_color[:3] for m in mesh.materials]) * 255).astype(np.uint8)
    textured = np.array([m.texture is not None for m in mesh.materials])
    plain = ~textured[mesh.face_material]
    if mesh.colors is None:
        out[plain] = base[mesh.face_material[plain]]
    if textured.any():
        if mesh.uv is None:
            raise InputError("the semantic mesh has textures but no texture coordinates: re-export it with UVs")
        uv = mesh.uv[mesh.faces].mean(axis=1)
        uv -= np.floor(uv)
        for m in np.flatnonzero(textured):
            sel = mesh.face_material == m
            tex = mesh.materials[m].texture
            h, w = tex.shape[:2]
            col = np.minimum((uv[sel, 0] * w).astype(int), w - 1)
            row = np.minimum((uv[sel, 1] * h).astype(int), h - 1)
            out[sel] = tex[row, col, :3]
    return out


def face_instances(mesh: SceneMesh, entries: list[SemanticEntry]) -> np.ndarray:
    """(F,) int32 annotated instance id of each face of a semantic mesh (0 where the colour is unannotated)."""
    key = lambda c: (c[..., 0].astype(np.int64) << 16) | (c[..., 1].astype(np.int64) << 8) | c[..., 2]  # noqa: E731
    fk = key(face_colors(mesh))
    ek = key(np.array([e.color for e in entries], np.int64).reshape(-1, 3))
    ids = np.array([e.instance for e in entries], np.int32)
    order = np.argsort(ek)
    pos = np.clip(np.searchsorted(ek[order], fk), 0, max(len(ek) - 1, 0))
    found = (ek[order][pos] == fk) if len(ek) else np.zeros(len(fk), bool)
    return np.where(found, ids[order][pos] if len(ek) else 0, 0).astype(np.int32)
