"""load_scan on scans the tests build: categories from node names (and a category_map override), HM3D's
semantic.txt and texture-painted semantic meshes, the grid cache, MP3D folders, and the up axis."""


import numpy as np
import pytest

from pixnav_cli.config import PixnavConfig, with_overrides
from pixnav_cli.errors import InputError
from pixnav_cli.sim.house import generate_house
from pixnav_cli.sim.scan import scan as scan_module
from pixnav_cli.sim.scan.gltf import write_glb
from pixnav_cli.sim.scan.hm3d import SemanticEntry, read_semantic_txt, write_semantic_txt
from pixnav_cli.sim.scan.mesh import MeshMaterial, SceneMesh
from pixnav_cli.sim.scan.scan import ScanFiles, content_hash, load_scan
from pixnav_cli.sim.scan.testdata import write_mp3d
from tests.sim.scan.meshes import box, floor, named

pytestmark = pytest.mark.usefixtures("scan_cache")


def _named_scene() -> SceneMesh:
    """A 5 x 4 m floor with a chair, a thing nobody has a category for, and a plant."""
    return named(floor=floor(0, 0, 5, 4), chair_2=box((1.0, 1.0, 0.0), (1.5, 1.5, 0.9)),
                 Zorblax_1=box((3.0, 1.0, 0.0), (3.5, 1.4, 0.6)), **{"Potted Plant.001": box((3.0, 3.0, 0.0), (3.3, 3.3, 0.7))})


@pytest.fixture
def plain_glb(tmp_path):
    """A plain GLB (Y up, as glTF has it) whose node names give categories."""
    path = tmp_path / "room.glb"
    write_glb(_named_scene(), path, up="y")
    return path


def _load(path, cfg=None, **overrides):
    cfg = with_overrides(cfg or PixnavConfig(), **overrides) if overrides else (cfg or PixnavConfig())
    return load_scan(ScanFiles.beside(path), cfg, "test", 0)


def _faces_of(mesh: SceneMesh, group: str) -> np.ndarray:
    return mesh.face_group == mesh.groups.index(group)


# ------------------------------------------------------------------------------------------ categories
def test_node_names_give_categories(plain_glb):
    scan = _load(plain_glb)
    assert scan.source == "names" and not scan.room_types_known
    assert [(o.id, o.category) for o in scan.objects] == [(1, "chair"), (2, "plant")]
    chair = scan.objects[0]
    np.testing.assert_allclose(chair.bbox_min, [1.0, 1.0, 0.0], atol=1e-4)
    np.testing.assert_allclose(chair.bbox_max, [1.5, 1.5, 0.9], atol=1e-4)
    inst = scan.mesh.face_instance
    assert (inst[_faces_of(scan.mesh, "chair_2")] == 1).all()
    assert (inst[_faces_of(scan.mesh, "Zorblax_1")] == 0).all()  # unknown name: unlabelled
    assert (inst[_faces_of(scan.mesh, "floor")] == 0).all()
    assert [(r.id, r.type) for r in scan.rooms] == [(0, "unknown")]


def test_a_category_map_overrides_one_mapping(plain_glb, tmp_path):
    tsv = tmp_path / "mine.tsv"
    tsv.write_text("# a comment line\nchair\tsofa\nzorblax\tbed\n")
    scan = _load(plain_glb, **{"scene.category_map": str(tsv)})
    assert [o.category for o in scan.objects] == ["sofa", "bed", "plant"]  # the plant still comes from the table


@pytest.mark.parametrize("line, why", [("zorblax bed", "expected '<name> TAB <category>'"),
                                       ("zorblax\tthrone", "unknown category 'throne'")])
def test_a_malformed_category_map_line_names_its_line(plain_glb, tmp_path, line, why):
    tsv = tmp_path / f"bad-{len(line)}.tsv"
    tsv.write_text(f"# header\nchair\tsofa\n{line}\n")
    with pytest.raises(InputError) as e:
        _load(plain_glb, **{"scene.category_map": str(tsv)})
    assert f"{tsv}:3:" in str(e.value) and why in str(e.value)


# ------------------------------------------------------------------------------------------------ HM3D
def test_semantic_txt_is_parsed(tmp_path):
    p = tmp_path / "x.semantic.txt"
    p.write_text('HM3D Semantic Annotations\n1,9D7B3F,"chair",3\n2,ffffff,"kitchen counter",0\n\n17,000A0B,"wall",12\n')
    assert read_semantic_txt(p) == [SemanticEntry(1, (0x9D, 0x7B, 0x3F), "chair", 3),
                                    SemanticEntry(2, (255, 255, 255), "kitchen counter", 0),
                                    SemanticEntry(17, (0, 10, 11), "wall", 12)]
    entries = read_semantic_txt(p)
    write_semantic_txt(tmp_path / "y.semantic.txt", entries)
    assert read_semantic_txt(tmp_path / "y.semantic.txt") == entries


@pytest.mark.parametrize("bad", ['3,GGGGGG,"bed",1', '3,00FF00,"bed"', 'three,00FF00,"bed",1'])
def test_a_malformed_semantic_txt_line_names_its_line(tmp_path, bad):
    p = tmp_path / "x.semantic.txt"
    p.write_text(f'HM3D Semantic Annotations\n1,9D7B3F,"chair",3\n2,FFFFFF,"wall",0\n{bad}\n')
    with pytest.raises(InputError, match=r"x\.semantic\.txt:4: expected 'id,HEXCOLOUR"):
        read_semantic_txt(p)


#: the semantic texture: one row of four texels; a face's colour is the texel at its uv, never a blend
TEXELS = np.array([[[10, 20, 30], [200, 0, 0], [0, 0, 200], [0, 200, 0]]], np.uint8)  # (1, 4, 3)
PART_U = {"floor": 0.1, "thing_a": 0.26, "thing_b": 0.74}  # just inside texels 0, 1 and 2


def _textured_semantic(tmp_path):
    """name.glb (plain) + name.semantic.glb (painted by TEXELS) + name.semantic.txt, z up as HM3D's."""
    parts = {"floor": floor(0, 0, 5, 4), "thing_a": box((1, 1, 0), (1.6, 1.6, 0.8)), "thing_b": box((3, 1, 0), (3.5, 2, 0.5))}
    visual = named(**parts)
    uv = np.zeros((len(visual.positions), 2), np.float32)
    for g, name in enumerate(visual.groups):
        verts = np.unique(visual.faces[visual.face_group == g])
        uv[verts] = (PART_U[name], 0.5)
    semantic = SceneMesh(visual.positions, visual.faces, [MeshMaterial("semantic", texture=TEXELS)],
                         np.zeros(visual.n_faces, np.int32), uv=uv, groups=visual.groups, face_group=visual.face_group)
    write_glb(visual, tmp_path / "scene.glb", up="z")
    write_glb(semantic, tmp_path / "scene.semantic.glb", up="z")
    write_semantic_txt(tmp_path / "scene.semantic.txt", [
        SemanticEntry(3, (10, 20, 30), "floor", 0), SemanticEntry(5, (200, 0, 0), "chair", 0),
        SemanticEntry(9, (0, 0, 200), "bed", 0), SemanticEntry(11, (0, 200, 0), "toilet", 0),
    ])
    return tmp_path / "scene.glb"


def test_texture_painted_semantic_mesh_gives_the_instances(tmp_path):
    path = _textured_semantic(tmp_path)
    files = ScanFiles.beside(path)
    assert files.semantic_glb is not None and files.semantic_txt is not None
    scan = load_scan(files, PixnavConfig(), "test", 0)
    assert scan.source == "hm3d"
    # nearest texel: thing_a is the chair (not a floor/chair blend), thing_b the bed (not a bed/toilet blend)
    assert [(o.id, o.category) for o in scan.objects] == [(1, "chair"), (2, "bed")]
    np.testing.assert_allclose(scan.objects[1].bbox_max, [3.5, 2.0, 0.5], atol=1e-4)
    inst, mesh = _instances(scan), scan.mesh
    assert (inst[_faces_of(mesh, "thing_a")] == 1).all()
    assert (inst[_faces_of(mesh, "thing_b")] == 2).all()
    assert (inst[_faces_of(mesh, "floor")] == 0).all()  # 'floor' is annotated but no category of ours


def _instances(scan) -> np.ndarray:
    """The instance of each visual face (the semantic mesh's, where it is the same geometry)."""
    m = scan.semantic_mesh if scan.semantic_mesh is not None else scan.mesh
    return m.face_instance


# ---------------------------------------------------------------------------------------------- cache
def _grids(folder):
    return sorted(folder.glob("*.pixnav-grid-*.npz"))


def test_the_second_load_reads_the_grid_cache(plain_glb, monkeypatch):
    first = _load(plain_glb)
    assert len(_grids(plain_glb.parent)) == 1

    def no_build(*a, **k):
        raise AssertionError("the grid was built again")

    monkeypatch.setattr(scan_module, "build_mesh_grid", no_build)
    again = _load(plain_glb)
    np.testing.assert_array_equal(again.navgrid.free, first.navgrid.free)
    np.testing.assert_array_equal(again.grid.floor_z, first.grid.floor_z)
    assert again.storeys == first.storeys and again.navgrid.free.sum() > 1000


def _garbage(data: bytes) -> bytes:
    return b"not a zip file at all"


def _truncated(data: bytes) -> bytes:
    return data[: len(data) // 2]


def _flipped(data: bytes) -> bytes:
    b = bytearray(data)
    b[len(b) // 2] ^= 0xFF
    return bytes(b)


@pytest.mark.parametrize("damage", [
    _garbage,
    _truncated,
    _flipped,
])
def test_a_damaged_grid_cache_is_rebuilt(plain_glb, monkeypatch, damage):
    first = _load(plain_glb)
    (npz,) = _grids(plain_glb.parent)
    npz.write_bytes(damage(npz.read_bytes()))
    built = []
    real = scan_module.build_mesh_grid
    monkeypatch.setattr(scan_module, "build_mesh_grid", lambda *a, **k: built.append(1) or real(*a, **k))
    again = _load(plain_glb)
    assert built == [1]
    np.testing.assert_array_equal(again.navgrid.free, first.navgrid.free)
    with np.load(npz) as z:  # and written back whole
        np.testing.assert_array_equal(z["free"], first.navgrid.free)


def test_a_changed_scan_gets_a_new_hash_and_grid(plain_glb):
    before = content_hash(ScanFiles.beside(plain_glb))
    _load(plain_glb)
    write_glb(named(floor=floor(0, 0, 5, 4), chair_2=box((2.0, 1.0, 0.0), (2.5, 1.5, 0.9))), plain_glb, up="y")
    after = content_hash(ScanFiles.beside(plain_glb))
    assert after != before and len(after) == 64
    scan = _load(plain_glb)
    assert scan.content_hash == after and len(_grids(plain_glb.parent)) == 2
    assert [o.category for o in scan.objects] == ["chair"]
    np.testing.assert_allclose(scan.objects[0].bbox_min[:2], [2.0, 1.0], atol=1e-4)


def test_one_appended_byte_changes_the_hash(plain_glb):
    before = content_hash(ScanFiles.beside(plain_glb))
    with open(plain_glb, "ab") as f:
        f.write(b"\0")
    assert content_hash(ScanFiles.beside(plain_glb)) != before


# ------------------------------------------------------------------------------------------------ MP3D
def test_an_mp3d_folder_has_typed_rooms_and_categorised_objects(cfg, tmp_path):
    path = write_mp3d(cfg, tmp_path, "test", 0)
    files = ScanFiles.beside(path)
    assert files.house is not None and files.semantic_glb is None
    scan = load_scan(files, cfg, "test", 0)
    house = generate_house("test", 0, cfg.scene)
    assert scan.source == "mp3d" and scan.room_types_known
    assert [r.type for r in scan.rooms] == [r.type for r in house.rooms]
    assert {"bathroom", "kitchen"} <= {r.type for r in scan.rooms}
    for got, want in zip(scan.rooms, house.rooms, strict=True):
        np.testing.assert_allclose([got.x0, got.y0, got.x1, got.y1], [want.x0, want.y0, want.x1, want.y1], atol=0.01)
    assert sorted(o.category for o in scan.objects) == sorted(o.category for o in house.objects)
    for o in scan.objects:  # each object in the room its box centre is in
        assert scan.rooms[o.room_id].contains(*o.center[:2])
    toilet = next(o for o in scan.objects if o.category == "toilet")
    assert scan.rooms[toilet.room_id].type == "bathroom"


# ------------------------------------------------------------------------------------------- up axis
def test_up_axis_auto_reads_a_plain_glb_as_y_up(plain_glb, tmp_path):
    fresh = tmp_path / "fresh" / "room.glb"  # no grid cache beside it yet
    fresh.parent.mkdir()
    fresh.write_bytes(plain_glb.read_bytes())
    with pytest.raises(InputError, match=r"scene\.up_axis"):  # read as z up, nothing faces up
        _load(fresh, **{"scene.up_axis": "z"})
    scan = _load(plain_glb)
    assert len(scan.storeys) == 1 and scan.storeys[0].height_m == pytest.approx(0.0, abs=1e-3)
    assert scan.floor_z_m == pytest.approx(0.0, abs=1e-3)
    lo, hi = scan.mesh.bounds
    np.testing.assert_allclose([lo[2], hi[2]], [0.0, 0.9], atol=1e-4)  # the chair's top is up


def test_up_axis_auto_reads_a_habitat_layout_as_z_up(cfg, tmp_path):
    path = write_mp3d(cfg, tmp_path, "test", 0)
    scan = load_scan(ScanFiles.beside(path), cfg, "test", 0)
    assert scan.storeys[0].height_m == pytest.approx(0.0, abs=1e-3) and scan.floor_z_m == pytest.approx(0.0, abs=1e-3)
    lo, hi = scan.mesh.bounds
    assert lo[2] == pytest.approx(0.0, abs=1e-3) and hi[2] == pytest.approx(cfg.scene.wall_height_m, abs=0.01)


def test_the_grid_cache_knows_the_up_axis(cfg, tmp_path):
    path = write_mp3d(cfg, tmp_path, "test", 0)
    wrong = load_scan(ScanFiles.beside(path), with_overrides(cfg, **{"scene.up_axis": "y"}), "test", 0)
    assert len(wrong.storeys) > 1  # walls read as floors
    scan = load_scan(ScanFiles.beside(path), cfg, "test", 0)  # auto: z, as a fresh folder gives
    assert len(scan.storeys) == 1 and scan.storeys[0].height_m == pytest.approx(0.0, abs=1e-3)


def test_an_edited_category_map_is_read_again_and_recorded(tmp_path, cfg):
    from pixnav_cli.sim.scan.categories import map_category, map_sha256
    from pixnav_cli.sim.scenes import scene_record

    m = tmp_path / "map.tsv"
    m.write_text("armchair\tsofa\n")
    assert map_category("Armchair_3", str(m)) == "sofa"
    first = map_sha256(str(m))
    m.write_text("armchair\tbed\n# a longer file: another size\n")
    assert map_category("Armchair_3", str(m)) == "bed"
    assert map_sha256(str(m)) != first
    glb = tmp_path / "one" / "a.glb"
    glb.parent.mkdir()
    glb.write_bytes(b"")
    scans = with_overrides(cfg, **{"scene.source": "scans", "scene.scans": str(glb), "scene.category_map": str(m)})
    assert scene_record(scans, "train")["category_map_sha256"] == map_sha256(str(m))
