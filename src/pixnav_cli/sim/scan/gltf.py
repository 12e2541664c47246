"""Scan meshes in and out: glTF 2.0 (.glb/.gltf) read and written, OBJ and PLY read through trimesh.

Every reader returns one :class:`SceneMesh` in the world convention (z up, metres, uv with v down the
image as glTF stores it). ``up`` names the file's up axis: ``"y"`` is glTF's own convention, converted by
(x, y, z) -> (x, -z, y); ``"z"`` is a file already z up, as habitat's HM3D/MP3D/Gibson .glb files are.
Each face keeps the name of the node it came from (or its mesh's name) in ``groups``/``face_group``, so a
later step can turn names like ``chair_2`` into categories; ``write_glb`` writes one node per group so
those names survive a round trip.
"""

from __future__ import annotations

import base64
import os
import struct
import urllib.parse
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pixnav_cli.errors import InputError
from pixnav_cli.sim.scan.mesh import MeshMaterial, SceneMesh

SUPPORTED_SUFFIXES = (".glb", ".gltf", ".obj", ".ply")

_DTYPES = {5120: "<i1", 5121: "<u1", 5122: "<i2", 5123: "<u2", 5125: "<u4", 5126: "<f4"}
_N_COMPONENTS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}
_TRIANGLES, _STRIP, _FAN = 4, 5, 6
_BASIS_EXTENSIONS = ("KHR_texture_basisu", "GOOGLE_texture_basis")
_BASIS_MIMES = {".basis": "image/x-basis", ".ktx2": "image/ktx2"}
_COMPRESSED_GEOMETRY = ("KHR_draco_mesh_compression", "EXT_meshopt_compression")
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963
_NEAREST, _REPEAT = 9728, 10497


def up_rotation(up: str) -> np.ndarray:
    """(3, 3) rotation taking a file's coordinates with ``up`` as its up axis to our z-up world."""
    if up == "z":
        return np.eye(3)
    if up == "y":
        return np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # (x, y, z) -> (x, -z, y)
    raise InputError(f"unknown up axis {up!r}: pass up='y' (glTF's own convention) or up='z' (habitat scans)")


def read_mesh(path: str | Path, up: str = "y") -> SceneMesh:
    """A .glb/.gltf, .obj or .ply file as one SceneMesh (see the module docstring for ``up``)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix in (".glb", ".gltf"):
        return read_gltf(path, up=up)
    if suffix in (".obj", ".ply"):
        return _read_trimesh(path, up)
    raise InputError(f"{path}: unsupported mesh format {suffix!r}; convert it to one of {', '.join(SUPPORTED_SUFFIXES)}")


# ----------------------------------------------------------------------------------------------- glTF in


def read_gltf(path: str | Path, up: str = "y") -> SceneMesh:
    """Every triangle of the default scene, node transforms applied, as one SceneMesh."""
    rotation = up_rotation(up)
    reader = _GltfReader(Path(path))
    parts, groups = [], {}
    for node_index, world in _mesh_instances(reader.gltf, reader.path):
        node = reader.gltf.nodes[node_index]
        name = node.name or reader.gltf.meshes[node.mesh].name
        group = groups.setdefault(name, len(groups)) if name else -1
        for prim in reader.mesh_primitives(node.mesh):
            parts.append(_place(prim, world, rotation, group))
    # the parts' face_material and face_group already index the file-wide lists, so concat must not shift them
    mesh = SceneMesh.concat(parts)
    mesh.materials, mesh.groups = reader.materials, list(groups)
    return mesh


@dataclass
class _Primitive:
    positions: np.ndarray  # (V, 3) float32, mesh-local
    faces: np.ndarray  # (F, 3) int32
    uv: np.ndarray | None
    colors: np.ndarray | None
    material: int  # index into the reader's materials


def _place(prim: _Primitive, world: np.ndarray, rotation: np.ndarray, group: int) -> SceneMesh:
    """One instance of a primitive in the world; a mirroring transform gets its winding swapped back."""
    linear = rotation @ world[:3, :3]
    positions = (prim.positions @ linear.T + rotation @ world[:3, 3]).astype(np.float32)
    faces = prim.faces[:, [0, 2, 1]] if np.linalg.det(world[:3, :3]) < 0 else prim.faces
    n = len(faces)
    return SceneMesh(
        positions, faces, [], np.full(n, prim.material, np.int32), uv=prim.uv, colors=prim.colors,
        face_group=np.full(n, group, np.int32),
    )


def _mesh_instances(gltf, path: Path) -> list[tuple[int, np.ndarray]]:
    """(node index, (4, 4) world matrix) of every node holding a mesh in the default scene."""
    if gltf.scenes:
        roots = gltf.scenes[gltf.scene or 0].nodes or []
    else:  # no scene: every node that is nobody's child
        children = {c for node in gltf.nodes for c in node.children or []}
        roots = [i for i in range(len(gltf.nodes)) if i not in children]
    out, seen = [], set()
    stack = [(i, np.eye(4)) for i in reversed(roots)]
    while stack:
        index, parent = stack.pop()
        if index in seen:
            raise InputError(f"{path}: node {index} is reached twice (a cycle or a shared child); re-export the file")
        seen.add(index)
        node = gltf.nodes[index]
        world = parent @ _local_matrix(node)
        if node.mesh is not None:
            out.append((index, world))
        stack += [(c, world) for c in reversed(node.children or [])]
    return out


def _local_matrix(node) -> np.ndarray:
    if node.matrix:
        return np.asarray(node.matrix, np.float64).reshape(4, 4).T  # glTF stores column-major
    x, y, z, w = node.rotation or (0.0, 0.0, 0.0, 1.0)
    norm = np.sqrt(x * x + y * y + z * z + w * w) or 1.0
    x, y, z, w = x / norm, y / norm, z / norm, w / norm
    m = np.eye(4)
    m[:3, :3] = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ]
    m[:3, :3] *= np.asarray(node.scale or (1.0, 1.0, 1.0))  # T @ R @ S: S scales R's columns
    m[:3, 3] = node.translation or (0.0, 0.0, 0.0)
    return m


class _GltfReader:
    """One parsed glTF file with its buffers, textures, materials and primitives decoded once each."""

    def __init__(self, path: Path):
        import pygltflib

        if not path.is_file():
            raise InputError(f"{path}: no such file; check the path")
        try:
            self.gltf = pygltflib.GLTF2.load(str(path))
        except Exception as e:  # pygltflib raises whatever its parser meets
            raise InputError(f"{path}: not a readable glTF 2.0 file ({e}); re-export it as .glb or .gltf") from e
        self.path = path
        compressed = set(self.gltf.extensionsRequired or []) & set(_COMPRESSED_GEOMETRY)
        if compressed:
            raise InputError(
                f"{path}: geometry is compressed with {', '.join(sorted(compressed))}, which pixnav cannot read; "
                "re-export it without mesh compression"
            )
        self.materials: list[MeshMaterial] = []
        self._material_of: dict[int | None, tuple[int, int]] = {}
        self._buffers: dict[int, bytes] = {}
        self._textures: dict[int, np.ndarray] = {}
        self._meshes: dict[int, list[_Primitive]] = {}

    # -- raw bytes

    def uri_bytes(self, uri: str) -> bytes:
        if uri.startswith("data:"):
            header, _, payload = uri.partition(",")
            return base64.b64decode(payload) if header.endswith(";base64") else urllib.parse.unquote_to_bytes(payload)
        file = self.path.parent / urllib.parse.unquote(uri)
        if not file.is_file():
            raise InputError(f"{self.path}: refers to {file}, which is missing; put it next to {self.path.name}")
        return file.read_bytes()

    def buffer(self, index: int) -> bytes:
        if index not in self._buffers:
            uri = self.gltf.buffers[index].uri
            data = self.gltf.binary_blob() if uri is None else self.uri_bytes(uri)
            if data is None:
                raise InputError(f"{self.path}: buffer {index} has no data (no uri, no GLB chunk); re-export the file")
            self._buffers[index] = bytes(data)
        return self._buffers[index]

    def view(self, index: int) -> memoryview:
        view = self.gltf.bufferViews[index]
        start = view.byteOffset or 0
        return memoryview(self.buffer(view.buffer))[start : start + view.byteLength]

    # -- accessors

    def accessor(self, index: int) -> np.ndarray:
        """(count, components) array of accessor ``index``; normalized integers come back as float32."""
        acc = self.gltf.accessors[index]
        if acc.type not in _N_COMPONENTS:
            raise InputError(f"{self.path}: accessor {index} has type {acc.type}, not a scalar or vector; re-export")
        n = _N_COMPONENTS[acc.type]
        if acc.bufferView is None:
            out = np.zeros((acc.count, n), _DTYPES[acc.componentType])
        else:
            stride = self.gltf.bufferViews[acc.bufferView].byteStride
            out = self._strided(acc.bufferView, acc.byteOffset or 0, acc.componentType, acc.count, n, stride)
        if acc.sparse is not None and acc.sparse.count:
            sparse = acc.sparse
            rows = self._strided(sparse.indices.bufferView, sparse.indices.byteOffset or 0,
                                 sparse.indices.componentType, sparse.count, 1)
            out[rows.ravel()] = self._strided(sparse.values.bufferView, sparse.values.byteOffset or 0,
                                              acc.componentType, sparse.count, n)
        return _normalized(out) if acc.normalized else out

    def _strided(self, view: int, offset: int, component: int, count: int, n: int, stride: int | None = None):
        dtype = np.dtype(_DTYPES[component])
        stride = stride or dtype.itemsize * n
        data = self.view(view)
        if count and offset + (count - 1) * stride + dtype.itemsize * n > len(data):
            raise InputError(f"{self.path}: an accessor reads past the end of bufferView {view}; the file is truncated")
        if not count:
            return np.zeros((0, n), dtype)
        return np.ndarray((count, n), dtype, buffer=data, offset=offset, strides=(stride, dtype.itemsize)).copy()

    # -- primitives

    def mesh_primitives(self, index: int) -> list[_Primitive]:
        if index not in self._meshes:
            prims = [self._primitive(p) for p in self.gltf.meshes[index].primitives]
            self._meshes[index] = [p for p in prims if p is not None]
        return self._meshes[index]

    def _primitive(self, prim) -> _Primitive | None:
        mode = _TRIANGLES if prim.mode is None else prim.mode
        attrs = prim.attributes
        if mode not in (_TRIANGLES, _STRIP, _FAN) or attrs.POSITION is None:
            return None  # points and lines have no surface to see
        if set(prim.extensions or {}) & set(_COMPRESSED_GEOMETRY):
            raise InputError(f"{self.path}: a primitive is mesh-compressed; re-export it without mesh compression")
        positions = self.accessor(attrs.POSITION).astype(np.float32)
        indices = np.arange(len(positions)) if prim.indices is None else self.accessor(prim.indices).ravel()
        faces = _triangles(indices.astype(np.int64), mode)
        if len(faces) and (faces.min() < 0 or faces.max() >= len(positions)):
            raise InputError(f"{self.path}: a primitive indexes past its {len(positions)} vertices; re-export the file")
        material, texcoord = self.material(prim.material)
        uv_accessor = getattr(attrs, f"TEXCOORD_{texcoord}", None)
        uv = None if uv_accessor is None else self.accessor(uv_accessor).astype(np.float32)
        colors = None if attrs.COLOR_0 is None else _rgba(self.accessor(attrs.COLOR_0))
        return _Primitive(positions, faces.astype(np.int32), uv, colors, material)

    # -- materials and textures

    def material(self, index: int | None) -> tuple[int, int]:
        """(index into self.materials, TEXCOORD set of its base colour texture) of glTF material ``index``."""
        if index not in self._material_of:
            material, texcoord = self._decode_material(index)
            self._material_of[index] = (len(self.materials), texcoord)
            self.materials.append(material)
        return self._material_of[index]

    def _decode_material(self, index: int | None) -> tuple[MeshMaterial, int]:
        if index is None:
            return MeshMaterial("default"), 0
        m = self.gltf.materials[index]
        pbr = m.pbrMetallicRoughness
        factor = (pbr.baseColorFactor if pbr else None) or [1.0, 1.0, 1.0, 1.0]
        info = pbr.baseColorTexture if pbr else None
        texture = None if info is None or info.index is None else self.texture(info.index)
        texcoord = (info.texCoord or 0) if info is not None else 0
        return MeshMaterial(m.name or f"material_{index}", np.asarray(factor, np.float32), texture), texcoord

    def texture(self, index: int) -> np.ndarray:
        if index not in self._textures:
            tex = self.gltf.textures[index]
            extensions = tex.extensions or {}
            basis = next((extensions[k].get("source") for k in _BASIS_EXTENSIONS if k in extensions), None)
            if tex.source is not None:  # a PNG/JPEG fallback beside a basis source is the cheaper decode
                self._textures[index] = self.image(tex.source, basis=False)
            elif basis is not None:
                self._textures[index] = self.image(basis, basis=True)
            else:
                raise InputError(f"{self.path}: texture {index} names no image; re-export the file with its textures")
        return self._textures[index]

    def image(self, index: int, basis: bool) -> np.ndarray:
        """(H, W, 3) uint8 RGB of image ``index``; ``basis`` (or a basis/KTX2 mime type) picks the basis decoder."""
        img = self.gltf.images[index]
        mime, where = img.mimeType, f"image {index}"
        if img.bufferView is not None:
            data = bytes(self.view(img.bufferView))
        elif img.uri:
            data = self.uri_bytes(img.uri)
            if img.uri.startswith("data:"):
                mime = mime or img.uri[5:].split(";")[0].split(",")[0] or None
            else:
                where = f"image {index} ({img.uri})"
                mime = mime or _BASIS_MIMES.get(Path(img.uri).suffix.lower())
        else:
            raise InputError(f"{self.path}: {where} has neither a bufferView nor a uri; re-export the file")
        if basis or mime in _BASIS_MIMES.values():
            from pixnav_cli.sim.scan.basis import decode_texture  # written beside this module; see its docs

            return decode_texture(data, mime)
        return _decode_image(data, f"{self.path}: {where}")


def _decode_image(data: bytes, where: str) -> np.ndarray:
    import cv2

    bgr = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR) if data else None
    if bgr is None:
        raise InputError(f"{where} could not be decoded as PNG or JPEG; re-export the file with PNG or JPEG textures")
    return np.ascontiguousarray(bgr[..., ::-1])


def _triangles(indices: np.ndarray, mode: int) -> np.ndarray:
    """(F, 3) counter-clockwise faces of a TRIANGLES, TRIANGLE_STRIP or TRIANGLE_FAN index list."""
    if mode == _TRIANGLES:
        return indices[: len(indices) // 3 * 3].reshape(-1, 3)
    i = np.arange(max(len(indices) - 2, 0))
    if mode == _STRIP:  # glTF: {v_i, v_(i + 1 + i % 2), v_(i + 2 - i % 2)}
        odd = i % 2
        return np.stack([indices[i], indices[i + 1 + odd], indices[i + 2 - odd]], axis=1)
    return np.stack([indices[i + 1], indices[i + 2], np.full(len(i), indices[0] if len(i) else 0)], axis=1)


def _normalized(a: np.ndarray) -> np.ndarray:
    """glTF's normalized integers as float32: unsigned c / max, signed max(c / max, -1)."""
    if a.dtype.kind == "f":
        return a.astype(np.float32)
    return np.maximum(a.astype(np.float32) / np.iinfo(a.dtype).max, -1.0)


def _rgba(colors: np.ndarray) -> np.ndarray:
    """(V, 4) float32 RGBA of a COLOR_0 accessor (VEC3 or VEC4; integer colours are always normalized)."""
    colors = _normalized(colors)
    if colors.shape[1] == 3:
        colors = np.concatenate([colors, np.ones((len(colors), 1), np.float32)], axis=1)
    return colors


# ----------------------------------------------------------------------------------------------- OBJ/PLY in


def _read_trimesh(path: Path, up: str) -> SceneMesh:
    import trimesh

    rotation = up_rotation(up)
    if not path.is_file():
        raise InputError(f"{path}: no such file; check the path")
    options = {"split_objects": True} if path.suffix.lower() == ".obj" else {}  # one geometry per `o` name
    try:
        scene = trimesh.load(str(path), force="scene", process=False, **options)
    except Exception as e:  # trimesh raises whatever its loaders meet
        raise InputError(f"{path}: trimesh could not read it ({e}); re-export it or convert it to .glb") from e
    parts, groups = [], {}
    for geom in scene.dump():
        if isinstance(geom, trimesh.Trimesh) and len(geom.faces):
            name = _trimesh_object_name(geom, path)
            parts.append(_trimesh_part(geom, name, groups.setdefault(name, len(groups)) if name else -1))
    # face_group already indexes the file-wide group list, so concat (which shifts by each part's groups) gets none
    mesh = SceneMesh.concat(parts)
    mesh.positions = (mesh.positions @ rotation.T).astype(np.float32)
    mesh.groups = list(groups)
    return mesh


def _trimesh_object_name(geom, path: Path) -> str:
    """The OBJ `o` name of a trimesh geometry, without what trimesh adds: the file name where there is no
    object name, and ``_<material>`` where the file has several materials."""
    name = str(geom.metadata.get("node") or "")
    material = str(getattr(getattr(geom.visual, "material", None), "name", None) or "")
    if name in (path.name, material):
        return ""
    return name.removesuffix(f"_{material}") if material else name


def _trimesh_part(geom, name: str, group: int) -> SceneMesh:
    """One trimesh geometry (already moved to its place by Scene.dump) with its visuals."""
    from trimesh.visual.texture import TextureVisuals

    positions = np.asarray(geom.vertices, np.float32)
    faces = np.asarray(geom.faces, np.int32)
    visual = geom.visual
    material, uv, colors = MeshMaterial(name or "default"), None, None
    if isinstance(visual, TextureVisuals):
        material = _trimesh_material(visual.material, name)
        if visual.uv is not None and len(visual.uv) == len(positions):
            uv = (np.asarray(visual.uv) * [1.0, -1.0] + [0.0, 1.0]).astype(np.float32)  # OpenGL v up -> glTF v down
    elif visual.kind == "vertex":
        colors = np.asarray(visual.vertex_colors, np.float32) / 255.0
    elif visual.kind == "face":  # per-face colours become per-vertex on unshared vertices
        positions = positions[faces].reshape(-1, 3)
        colors = np.repeat(np.asarray(visual.face_colors, np.float32) / 255.0, 3, axis=0)
        faces = np.arange(len(positions), dtype=np.int32).reshape(-1, 3)
    n = len(faces)
    return SceneMesh(
        positions, faces, [material], np.zeros(n, np.int32), uv=uv, colors=colors,
        face_group=np.full(n, group, np.int32),
    )


def _trimesh_material(material, name: str) -> MeshMaterial:
    from trimesh.visual.material import PBRMaterial

    if material is None:
        return MeshMaterial(name or "default")
    pbr = material if isinstance(material, PBRMaterial) else material.to_pbr()
    factor = pbr.baseColorFactor
    base = np.ones(4, np.float32) if factor is None else np.asarray(factor, np.float32) / 255.0
    image = pbr.baseColorTexture
    texture = None if image is None else np.ascontiguousarray(np.asarray(image.convert("RGB"), np.uint8))
    return MeshMaterial(getattr(material, "name", None) or name or "default", base, texture)


# ----------------------------------------------------------------------------------------------- GLB out


def write_glb(mesh: SceneMesh, path: str | Path, up: str = "z", ktx2_encoder=None) -> None:
    """``mesh`` as a binary glTF 2.0 file: one node per group (or one node), one primitive per material.

    ``up="z"`` writes positions as they are (habitat's convention); ``up="y"`` turns them to glTF's Y up.
    ``ktx2_encoder`` (RGB array -> KTX2 bytes, e.g. :func:`pixnav_cli.sim.scan.basis.encode_ktx2`) writes the
    textures as KTX2 under ``KHR_texture_basisu``, as HM3D's ``*.basis.glb`` files have them; PNG otherwise.
    The file appears whole or not at all (written to a temporary name, then renamed).
    """
    path = Path(path)
    if path.suffix.lower() != ".glb":
        raise InputError(f"{path}: write_glb writes binary glTF; give the file a .glb suffix")
    builder = _GlbBuilder(ktx2_encoder)
    positions = (mesh.positions @ up_rotation(up)).astype(np.float32)  # inverse rotation: z up -> file's up
    builder.add_materials(mesh.materials)
    for name, faces in _node_faces(mesh):
        builder.add_node(name, mesh, positions, faces)
    _write_atomically(path, builder.glb_bytes())


def _node_faces(mesh: SceneMesh) -> list[tuple[str | None, np.ndarray]]:
    """(node name, face indices) per node: one per group, "structure" for faces with group -1."""
    if not mesh.groups or mesh.face_group is None:
        return [(None, np.arange(mesh.n_faces))] if mesh.n_faces else []
    keys = np.where(mesh.face_group >= 0, mesh.face_group, len(mesh.groups))
    names = [*mesh.groups, "structure"]
    return [(names[k], faces) for k, faces in _split_by(keys)]


def _split_by(keys: np.ndarray) -> list[tuple[int, np.ndarray]]:
    """(key, indices with that key) for each distinct key, indices in their original order."""
    order = np.argsort(keys, kind="stable")
    values, starts = np.unique(keys[order], return_index=True)
    return list(zip(values.tolist(), np.split(order, starts[1:]), strict=True))


class _GlbBuilder:
    """A glTF document and its one binary buffer, grown accessor by accessor."""

    def __init__(self, ktx2_encoder=None):
        import pygltflib

        self.lib = pygltflib
        self.ktx2_encoder = ktx2_encoder
        self.gltf = pygltflib.GLTF2(
            asset=pygltflib.Asset(generator="pixnav_cli"), scene=0, scenes=[pygltflib.Scene(nodes=[])]
        )
        self.blob = bytearray()

    def add_view(self, data: bytes, target: int | None = None) -> int:
        self.blob += b"\0" * (-len(self.blob) % 4)
        view = self.lib.BufferView(buffer=0, byteOffset=len(self.blob), byteLength=len(data), target=target)
        self.blob += data
        self.gltf.bufferViews.append(view)
        return len(self.gltf.bufferViews) - 1

    def add_accessor(self, array: np.ndarray, kind: str, target: int, bounds: bool = False) -> int:
        array = np.ascontiguousarray(array)
        component = 5125 if array.dtype == np.uint32 else 5126
        view = self.add_view(array.tobytes(), target)
        extra = {"min": array.min(axis=0).tolist(), "max": array.max(axis=0).tolist()} if bounds else {}
        accessor = self.lib.Accessor(bufferView=view, componentType=component, count=len(array), type=kind, **extra)
        self.gltf.accessors.append(accessor)
        return len(self.gltf.accessors) - 1

    def add_materials(self, materials: list[MeshMaterial]) -> None:
        images: dict[int, int] = {}  # id(texture array) -> texture index, so shared textures are written once
        for m in materials:
            info = None
            if m.texture is not None:
                if id(m.texture) not in images:
                    images[id(m.texture)] = self._add_texture(m.texture)
                info = self.lib.TextureInfo(index=images[id(m.texture)])
            pbr = self.lib.PbrMetallicRoughness(
                baseColorFactor=np.asarray(m.base_color, float).tolist(), metallicFactor=0.0, roughnessFactor=1.0,
                baseColorTexture=info,
            )
            self.gltf.materials.append(self.lib.Material(name=m.name, pbrMetallicRoughness=pbr))

    def _add_texture(self, texture: np.ndarray) -> int:
        import cv2

        if not self.gltf.samplers:
            self.gltf.samplers.append(
                self.lib.Sampler(magFilter=_NEAREST, minFilter=_NEAREST, wrapS=_REPEAT, wrapT=_REPEAT)
            )
        if self.ktx2_encoder is not None:
            data = self.ktx2_encoder(np.ascontiguousarray(texture[..., :3]))
            self.gltf.images.append(self.lib.Image(bufferView=self.add_view(data), mimeType="image/ktx2"))
            ext = "KHR_texture_basisu"
            for used in (self.gltf.extensionsUsed, self.gltf.extensionsRequired):
                if ext not in used:
                    used.append(ext)
            self.gltf.textures.append(self.lib.Texture(sampler=0, extensions={ext: {"source": len(self.gltf.images) - 1}}))
            return len(self.gltf.textures) - 1
        ok, png = cv2.imencode(".png", np.ascontiguousarray(texture[..., ::-1]))
        if not ok:
            raise InputError(f"a texture of shape {texture.shape} could not be PNG-encoded; pass (H, W, 3) uint8 RGB")
        self.gltf.images.append(self.lib.Image(bufferView=self.add_view(png.tobytes()), mimeType="image/png"))
        self.gltf.textures.append(self.lib.Texture(sampler=0, source=len(self.gltf.images) - 1))
        return len(self.gltf.textures) - 1

    def add_node(self, name: str | None, mesh: SceneMesh, positions: np.ndarray, faces: np.ndarray) -> None:
        prims = [self._primitive(mesh, positions, faces[idx], m) for m, idx in _split_by(mesh.face_material[faces])]
        self.gltf.meshes.append(self.lib.Mesh(name=name, primitives=prims))
        self.gltf.nodes.append(self.lib.Node(name=name, mesh=len(self.gltf.meshes) - 1))
        self.gltf.scenes[0].nodes.append(len(self.gltf.nodes) - 1)

    def _primitive(self, mesh: SceneMesh, positions: np.ndarray, faces: np.ndarray, material: int):
        used, local = np.unique(mesh.faces[faces], return_inverse=True)  # only this primitive's vertices
        attrs = self.lib.Attributes(POSITION=self.add_accessor(positions[used], "VEC3", _ARRAY_BUFFER, bounds=True))
        if mesh.uv is not None:
            attrs.TEXCOORD_0 = self.add_accessor(mesh.uv[used].astype(np.float32), "VEC2", _ARRAY_BUFFER)
        if mesh.colors is not None:
            attrs.COLOR_0 = self.add_accessor(mesh.colors[used].astype(np.float32), "VEC4", _ARRAY_BUFFER)
        indices = self.add_accessor(local.astype(np.uint32).ravel(), "SCALAR", _ELEMENT_ARRAY_BUFFER)
        return self.lib.Primitive(attributes=attrs, indices=indices, material=material, mode=_TRIANGLES)

    def glb_bytes(self) -> bytes:
        """The GLB container: 12-byte header, a JSON chunk, and a BIN chunk where there is any data."""
        self.blob += b"\0" * (-len(self.blob) % 4)
        self.gltf.buffers = [self.lib.Buffer(byteLength=len(self.blob))] if self.blob else []
        doc = self.gltf.gltf_to_json(separators=(",", ":"), indent=None).encode("utf-8")
        doc += b" " * (-len(doc) % 4)
        chunks = struct.pack("<I4s", len(doc), b"JSON") + doc
        if self.blob:
            chunks += struct.pack("<I4s", len(self.blob), b"BIN\0") + bytes(self.blob)
        return struct.pack("<4sII", b"glTF", 2, 12 + len(chunks)) + chunks


def _write_atomically(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_bytes(data)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
