"""A procedural house written in HM3D's layout: ``<name>.glb`` (textured, the light baked into vertex
colours), ``<name>.semantic.glb`` (every face in its instance's colour) and ``<name>.semantic.txt``.

Instances as HM3D has them: every object keeps its id and category; each room's floor, ceiling and walls,
and each piece of decoration, are instances too (categories ``floor``, ``ceiling``, ``wall``, ``window``, ...,
which the category table leaves unlabelled); the region of an instance is its room id.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pixnav_cli.sim.house import House
from pixnav_cli.sim.scan.gltf import write_glb
from pixnav_cli.sim.scan.hm3d import SemanticEntry, write_semantic_txt
from pixnav_cli.sim.scan.house_mesh import house_mesh
from pixnav_cli.sim.scan.mesh import MeshMaterial, SceneMesh


def hm3d_name(split: str, index: int) -> str:
    """The scene name an exported house gets: ``pixnav-<split>-<index, 5 digits>``."""
    return f"pixnav-{split}-{int(index):05d}"


def instance_color(instance: int) -> tuple[int, int, int]:
    """A distinct colour per id (an odd multiplier is a bijection modulo 2^24)."""
    c = (instance * 2654435761 + 0x3C6EF3) & 0xFFFFFF
    return ((c >> 16) & 255, (c >> 8) & 255, c & 255)


@dataclass
class Exported:
    glb: Path
    semantic_glb: Path
    semantic_txt: Path
    triangles: int
    instances: int


def _structure_entry(name: str) -> tuple[str, int]:
    """'room3_floor' -> ('floor', 3); 'window_room2' -> ('window', 2)."""
    if name.startswith("room"):
        rid, kind = name[4:].split("_", 1)
        return {"walls": "wall"}.get(kind, kind), int(rid)
    kind, room = name.rsplit("_room", 1)
    return kind, int(room)


def semantic_entries(house: House, mesh: SceneMesh) -> tuple[list[SemanticEntry], np.ndarray]:
    """The annotation lines and each face's annotated instance (objects keep their ids)."""
    entries = [SemanticEntry(o.id, instance_color(o.id), o.category, o.room_id) for o in house.objects]
    group_instance = np.zeros(len(mesh.groups), np.int32)
    next_id = len(house.objects) + 1
    object_ids = {f"{o.category}_{o.id}": o.id for o in house.objects}
    for g, name in enumerate(mesh.groups):
        if name in object_ids:
            group_instance[g] = object_ids[name]
            continue
        category, region = _structure_entry(name)
        entries.append(SemanticEntry(next_id, instance_color(next_id), category, region))
        group_instance[g] = next_id
        next_id += 1
    return entries, group_instance[mesh.face_group]


def export_hm3d(house: House, folder: Path, name: str, ktx2_encoder=None) -> Exported:
    """Write `house` as `folder`/`name`.glb, .semantic.glb and .semantic.txt (z up, as habitat's HM3D files);
    with `ktx2_encoder` the textures are KTX2 and the file is `name`.basis.glb, as HM3D names it."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    mesh = house_mesh(house)
    entries, face_inst = semantic_entries(house, mesh)
    color_of = {e.instance: e.color for e in entries}
    vert_color = np.ones((len(mesh.positions), 4), np.float32)
    cols = np.array([color_of[i] for i in face_inst], np.float32) / 255.0
    vert_color[mesh.faces.reshape(-1), :3] = np.repeat(cols, 3, axis=0)  # no vertex is shared across instances
    semantic = SceneMesh(mesh.positions, mesh.faces, [MeshMaterial("semantic")], np.zeros(mesh.n_faces, np.int32),
                         colors=vert_color, groups=mesh.groups, face_group=mesh.face_group)
    visual = folder / (f"{name}.basis.glb" if ktx2_encoder is not None else f"{name}.glb")
    out = Exported(visual, folder / f"{name}.semantic.glb", folder / f"{name}.semantic.txt", mesh.n_faces, len(entries))
    write_glb(mesh, out.glb, up="z", ktx2_encoder=ktx2_encoder)
    write_glb(semantic, out.semantic_glb, up="z")
    write_semantic_txt(out.semantic_txt, entries)
    return out
