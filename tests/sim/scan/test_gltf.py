"""glTF/OBJ/PLY readers and the GLB writer, on files the tests build."""

import base64
import sys
import types

import cv2
import numpy as np
import pygltflib
import pytest
import trimesh

from pixnav_cli.errors import InputError
from pixnav_cli.sim.scan.gltf import read_gltf, read_mesh, write_glb
from pixnav_cli.sim.scan.mesh import MeshMaterial, SceneMesh

TRIANGLE = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32)  # counter-clockwise seen from +z


def _texture(h: int = 4, w: int = 3, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 256, (h, w, 3), dtype=np.uint8)


class _Doc:
    """A hand-built glTF: one mesh of one primitive, nodes and images added by the test."""

    def __init__(self, positions=TRIANGLE, indices=None, mode=4, material=None):
        self.gltf = pygltflib.GLTF2(scene=0, scenes=[pygltflib.Scene(nodes=[])])
        self.blob = bytearray()
        attrs = pygltflib.Attributes(POSITION=self.accessor(np.asarray(positions, np.float32), "VEC3", 5126))
        idx = None if indices is None else self.accessor(np.asarray(indices, np.uint16), "SCALAR", 5123)
        prim = pygltflib.Primitive(attributes=attrs, indices=idx, mode=mode, material=material)
        self.gltf.meshes.append(pygltflib.Mesh(name="tri", primitives=[prim]))

    def view(self, data: bytes) -> int:
        self.blob += b"\0" * (-len(self.blob) % 4)
        self.gltf.bufferViews.append(pygltflib.BufferView(buffer=0, byteOffset=len(self.blob), byteLength=len(data)))
        self.blob += data
        return len(self.gltf.bufferViews) - 1

    def accessor(self, array: np.ndarray, kind: str, component: int, normalized: bool = False) -> int:
        view = self.view(array.tobytes())
        self.gltf.accessors.append(pygltflib.Accessor(
            bufferView=view, componentType=component, count=len(array), type=kind, normalized=normalized))
        return len(self.gltf.accessors) - 1

    def node(self, root: bool = True, **kwargs) -> int:
        self.gltf.nodes.append(pygltflib.Node(**kwargs))
        index = len(self.gltf.nodes) - 1
        if root:
            self.gltf.scenes[0].nodes.append(index)
        return index

    def textured_material(self, data: bytes, mime: str, **texture) -> None:
        self.gltf.images.append(pygltflib.Image(bufferView=self.view(data), mimeType=mime))
        self.gltf.textures.append(pygltflib.Texture(**texture))
        pbr = pygltflib.PbrMetallicRoughness(baseColorTexture=pygltflib.TextureInfo(index=0))
        self.gltf.materials.append(pygltflib.Material(name="tex", pbrMetallicRoughness=pbr))
        self.gltf.meshes[0].primitives[0].material = 0

    def save(self, path):
        self.gltf.buffers = [pygltflib.Buffer(byteLength=len(self.blob))]
        self.gltf.set_binary_blob(bytes(self.blob))
        self.gltf.save_binary(str(path))
        return path


def _two_group_mesh() -> SceneMesh:
    """Faces sorted as the writer writes them (by group, "structure" last, then material), so order survives."""
    rng = np.random.default_rng(1)
    positions = rng.normal(size=(8, 3)).astype(np.float32)
    faces = np.array([[0, 1, 2], [2, 1, 3], [4, 5, 6], [5, 7, 6], [0, 4, 7]], np.int32)
    materials = [MeshMaterial("wood", texture=_texture()), MeshMaterial("red", np.array([1, 0, 0, 0.5], np.float32))]
    return SceneMesh(
        positions, faces, materials, np.array([0, 1, 0, 0, 1], np.int32),
        uv=rng.uniform(size=(8, 2)).astype(np.float32), colors=rng.uniform(size=(8, 4)).astype(np.float32),
        groups=["chair_2", "table_1"], face_group=np.array([0, 0, 1, 1, -1], np.int32),
    )


def test_glb_round_trip_keeps_geometry_uv_colours_textures_materials_and_groups(tmp_path):
    mesh = _two_group_mesh()
    write_glb(mesh, tmp_path / "scene.glb")
    got = read_gltf(tmp_path / "scene.glb", up="z")

    assert [p.name for p in tmp_path.iterdir()] == ["scene.glb"]  # no temporary left behind
    for attr in ("positions", "uv", "colors"):  # per face corner, so winding is checked too
        np.testing.assert_allclose(getattr(got, attr)[got.faces], getattr(mesh, attr)[mesh.faces], atol=1e-6)
    assert [got.materials[i].name for i in got.face_material] == [mesh.materials[i].name for i in mesh.face_material]
    np.testing.assert_array_equal(got.materials[0].texture, mesh.materials[0].texture)  # PNG is lossless
    np.testing.assert_allclose(got.materials[1].base_color, [1, 0, 0, 0.5])
    assert got.materials[1].texture is None
    assert [got.groups[g] for g in got.face_group] == ["chair_2", "chair_2", "table_1", "table_1", "structure"]
    np.testing.assert_array_equal(got.face_instance, 0)


def test_glb_writes_nearest_repeat_sampler_and_position_bounds(tmp_path):
    write_glb(_two_group_mesh(), tmp_path / "scene.glb")
    doc = pygltflib.GLTF2.load(str(tmp_path / "scene.glb"))
    assert (doc.samplers[0].magFilter, doc.samplers[0].minFilter, doc.samplers[0].wrapS) == (9728, 9728, 10497)
    position = doc.accessors[doc.meshes[0].primitives[0].attributes.POSITION]
    assert len(position.min) == len(position.max) == 3
    assert [n.name for n in doc.nodes] == ["chair_2", "table_1", "structure"]


def test_up_y_is_turned_to_z_up_both_ways(tmp_path):
    doc = _Doc()
    doc.node(mesh=0)
    glb = doc.save(tmp_path / "y.glb")
    got = read_gltf(glb)  # default: glTF's Y up
    np.testing.assert_allclose(got.positions, [[0, 0, 0], [1, 0, 0], [0, 0, 1]], atol=1e-6)  # (x, y, z) -> (x, -z, y)
    np.testing.assert_allclose(got.face_normals()[0], [0, -1, 0], atol=1e-6)  # a proper rotation keeps winding

    write_glb(got, tmp_path / "again.glb", up="y")
    np.testing.assert_allclose(read_gltf(tmp_path / "again.glb", up="y").positions, got.positions, atol=1e-6)
    np.testing.assert_allclose(read_gltf(tmp_path / "again.glb", up="z").positions, TRIANGLE, atol=1e-6)
    with pytest.raises(InputError, match="up='y'"):
        read_gltf(glb, up="x")


def test_node_hierarchy_applies_trs_and_matrix_and_instances_a_shared_mesh(tmp_path):
    doc = _Doc()
    child = doc.node(root=False, name="child", mesh=0, matrix=[1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 3, 1])
    s = np.sqrt(0.5)  # 90 degrees about z: x -> y
    doc.node(name="parent", mesh=0, translation=[1, 0, 0], rotation=[0, 0, s, s], scale=[2, 2, 2], children=[child])
    doc.node(mesh=0)  # no name: the mesh's name
    got = read_gltf(doc.save(tmp_path / "tree.glb"), up="z")

    parent = np.array([[1, 0, 0], [1, 2, 0], [-1, 0, 0]])
    expected = {"parent": parent, "child": parent + [0, 0, 6], "tri": TRIANGLE}  # the child's 3 is in parent units
    assert got.n_faces == 3 and sorted(got.groups) == ["child", "parent", "tri"]
    for f, group in enumerate(got.face_group):
        np.testing.assert_allclose(got.positions[got.faces[f]], expected[got.groups[group]], atol=1e-6)
    np.testing.assert_allclose(got.face_normals(), [[0, 0, 1]] * 3, atol=1e-6)


def test_mirroring_node_keeps_faces_counter_clockwise(tmp_path):
    doc = _Doc()
    doc.node(name="mirrored", mesh=0, scale=[-1, 1, 1])
    got = read_gltf(doc.save(tmp_path / "mirror.glb"), up="z")
    np.testing.assert_allclose(np.sort(got.positions[:, 0]), [-1, 0, 0])
    np.testing.assert_allclose(got.face_normals()[0], [0, 0, 1], atol=1e-6)  # without the swap: -z


def test_strip_and_fan_primitives_become_counter_clockwise_triangles(tmp_path):
    quad = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], np.float32)
    for mode, indices in ((5, [0, 1, 2, 3]), (6, [0, 1, 3, 2])):
        doc = _Doc(quad, indices=indices, mode=mode)
        doc.node(mesh=0)
        got = read_gltf(doc.save(tmp_path / f"mode{mode}.glb"), up="z")
        assert got.n_faces == 2
        np.testing.assert_allclose(got.face_normals(), [[0, 0, 1]] * 2, atol=1e-6)


def test_gltf_with_data_uri_buffer_normalized_colours_and_external_image(tmp_path):
    doc = _Doc()
    colors = np.array([[255, 0, 0], [0, 255, 0], [0, 0, 255]], np.uint8)
    doc.gltf.meshes[0].primitives[0].attributes.COLOR_0 = doc.accessor(colors, "VEC3", 5121, normalized=True)
    uv = np.array([[0, 0], [1, 0], [0, 1]], np.float32)
    doc.gltf.meshes[0].primitives[0].attributes.TEXCOORD_0 = doc.accessor(uv, "VEC2", 5126)
    doc.node(mesh=0)
    texture = _texture(5, 6)
    cv2.imwrite(str(tmp_path / "wall tex.png"), texture[..., ::-1])
    doc.gltf.images.append(pygltflib.Image(uri="wall%20tex.png"))
    doc.gltf.textures.append(pygltflib.Texture(source=0))
    pbr = pygltflib.PbrMetallicRoughness(baseColorTexture=pygltflib.TextureInfo(index=0))
    doc.gltf.materials.append(pygltflib.Material(pbrMetallicRoughness=pbr))
    doc.gltf.meshes[0].primitives[0].material = 0
    uri = "data:application/octet-stream;base64," + base64.b64encode(bytes(doc.blob)).decode()
    doc.gltf.buffers = [pygltflib.Buffer(uri=uri, byteLength=len(doc.blob))]
    doc.gltf.save_json(str(tmp_path / "scene.gltf"))

    got = read_mesh(tmp_path / "scene.gltf", up="z")
    np.testing.assert_allclose(got.colors, [[1, 0, 0, 1], [0, 1, 0, 1], [0, 0, 1, 1]])
    np.testing.assert_allclose(got.uv, uv)
    np.testing.assert_array_equal(got.materials[0].texture, texture)


def test_primitive_without_material_is_white(tmp_path):
    doc = _Doc()
    doc.node(mesh=0)
    got = read_gltf(doc.save(tmp_path / "plain.glb"), up="z")
    assert len(got.materials) == 1 and got.materials[0].texture is None
    np.testing.assert_allclose(got.materials[0].base_color, [1, 1, 1, 1])


def test_undecodable_texture_raises_naming_the_file_and_fix(tmp_path):
    doc = _Doc()
    doc.node(mesh=0)
    doc.textured_material(b"not a png", "image/png", source=0)
    with pytest.raises(InputError, match=r"broken\.glb: image 0 could not be decoded.*re-export.*PNG or JPEG"):
        read_gltf(doc.save(tmp_path / "broken.glb"))


def test_basis_texture_goes_to_the_basis_decoder(tmp_path, monkeypatch):
    calls = []
    decoded = _texture(2, 2)

    def decode_texture(data, mime_type):
        calls.append((data, mime_type))
        return decoded

    fake = types.ModuleType("pixnav_cli.sim.scan.basis")
    fake.decode_texture = decode_texture
    monkeypatch.setitem(sys.modules, "pixnav_cli.sim.scan.basis", fake)
    doc = _Doc()
    doc.node(mesh=0)
    doc.textured_material(b"ktx2 payload", "image/ktx2", extensions={"KHR_texture_basisu": {"source": 0}})
    got = read_gltf(doc.save(tmp_path / "scan.basis.glb"), up="z")
    assert calls == [(b"ktx2 payload", "image/ktx2")]
    assert got.materials[0].texture is decoded


def test_obj_with_mtl_texture_flips_v_to_gltf_convention_and_keeps_object_names(tmp_path):
    texture = _texture(4, 4)
    cv2.imwrite(str(tmp_path / "wood.png"), texture[..., ::-1])
    (tmp_path / "room.mtl").write_text("newmtl wood\nKd 1 1 1\nmap_Kd wood.png\nnewmtl paint\nKd 0.5 0.25 1.0\n")
    (tmp_path / "room.obj").write_text(
        "mtllib room.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nvt 0 0\nvt 1 0\nvt 0 1\n"
        "o chair_2\nusemtl wood\nf 1/1 2/2 3/3\no table_1\nusemtl paint\nf 1 2 4\n"
    )
    got = read_mesh(tmp_path / "room.obj", up="z")
    assert got.n_faces == 2 and sorted(got.groups) == ["chair_2", "table_1"]
    by_name = {got.groups[g]: f for f, g in enumerate(got.face_group)}
    chair, table = got.faces[by_name["chair_2"]], got.faces[by_name["table_1"]]
    np.testing.assert_allclose(got.positions[chair], TRIANGLE)
    np.testing.assert_allclose(got.positions[table], [[0, 0, 0], [1, 0, 0], [0, 0, 1]])
    np.testing.assert_allclose(got.uv[chair], [[0, 1], [1, 1], [0, 0]])  # v' = 1 - v
    np.testing.assert_array_equal(got.materials[got.face_material[by_name["chair_2"]]].texture, texture)
    paint = got.materials[got.face_material[by_name["table_1"]]]
    assert paint.texture is None
    np.testing.assert_allclose(paint.base_color[:3], [0.5, 0.25, 1.0], atol=1 / 255)


def test_ply_vertex_colours_and_up_y(tmp_path):
    colors = np.array([[255, 0, 0, 255], [0, 255, 0, 255], [0, 0, 255, 128]], np.uint8)
    trimesh.Trimesh(TRIANGLE, [[0, 1, 2]], vertex_colors=colors, process=False).export(tmp_path / "scan.ply")
    got = read_mesh(tmp_path / "scan.ply", up="y")
    np.testing.assert_allclose(got.colors, colors / 255.0, atol=1e-6)
    np.testing.assert_allclose(got.positions[got.faces[0]], [[0, 0, 0], [1, 0, 0], [0, 0, 1]], atol=1e-6)
    assert got.groups == [] and (got.face_group == -1).all()  # trimesh's file-name fallback is no object name


def test_unknown_suffix_lists_the_supported_ones(tmp_path):
    (tmp_path / "scene.fbx").write_bytes(b"")
    with pytest.raises(InputError, match=r"\.glb, \.gltf, \.obj, \.ply"):
        read_mesh(tmp_path / "scene.fbx")
