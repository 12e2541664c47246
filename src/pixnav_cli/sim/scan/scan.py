"""A scanned scene: the same kind of thing as a procedural :class:`~pixnav_cli.sim.house.House` to everything
above ``sim/`` (rooms, objects, bounds, a grid to walk), read from a mesh file and whatever annotations lie
beside it.

One scan is one mesh file and its companions, by name (``<stem>`` is the file name without ``.basis.glb``,
``.glb``, ``.gltf``, ``.obj`` or ``.ply``):

- ``<stem>.semantic.glb`` + ``<stem>.semantic.txt`` (HM3D): instances, free-text categories, regions
  (untyped rooms);
- ``<stem>.house`` (Matterport3D): regions with room labels (typed rooms) and objects with mpcat40 categories;
- neither: node or mesh names (``chair_2``) give categories where the category table knows them.

Heights: the scan keeps its own coordinates; the chosen storey's floor height is ``floor_z_m``, and object
boxes are stored relative to it (so "below 1 m" means what it means in a house). Room types nobody
annotated are ``unknown``.
"""

from __future__ import annotations

import hashlib
import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pixnav_cli.errors import InputError
from pixnav_cli.sim.elements import Room, SceneObject, SceneQueries
from pixnav_cli.sim.navgrid import NavGrid
from pixnav_cli.sim.scan.categories import map_category
from pixnav_cli.sim.scan.gltf import read_mesh
from pixnav_cli.sim.scan.heightfield import GridSettings, MeshGrid, Storey, build_mesh_grid
from pixnav_cli.sim.scan.hm3d import face_instances, read_semantic_txt
from pixnav_cli.sim.scan.mesh import SceneMesh
from pixnav_cli.sim.scan.mp3d import MP3DHouse, read_house
from pixnav_cli.sim.scan.raycast import RayCaster
from pixnav_cli.sim.textures import cache_dir

UNKNOWN_ROOM = "unknown"
MESH_SUFFIXES = (".glb", ".gltf", ".obj", ".ply")
GRID_CACHE_VERSION = 1

#: Matterport3D region names (mp3d.house_regions) -> our room types
MP3D_ROOMS = {
    "bathroom": "bathroom", "toilet": "bathroom", "bedroom": "bedroom", "kitchen": "kitchen",
    "living room": "living_room", "familyroom": "living_room", "lounge": "living_room", "tv": "living_room",
    "dining room": "dining_room", "dining booth": "dining_room", "office": "office", "library": "office",
    "hallway": "corridor", "entryway/foyer/lobby": "corridor", "stairs": "corridor",
}


def scan_stem(path: Path) -> str:
    name = path.name
    for suffix in (".basis.glb",) + MESH_SUFFIXES:
        if name.lower().endswith(suffix):
            return name[: -len(suffix)]
    return path.stem


def is_scan_mesh(path: Path) -> bool:
    n = path.name.lower()
    return n.endswith(MESH_SUFFIXES) and ".semantic." not in n and not n.endswith("_semantic.ply")


@dataclass(frozen=True)
class ScanFiles:
    mesh: Path
    semantic_glb: Path | None = None
    semantic_txt: Path | None = None
    house: Path | None = None

    @classmethod
    def beside(cls, mesh: Path) -> ScanFiles:
        mesh = Path(mesh)
        if not mesh.is_file():
            raise InputError(f"no scan file {mesh}: check the path (a .glb, .gltf, .obj or .ply)")
        stem = scan_stem(mesh)

        def near(suffix: str) -> Path | None:
            p = mesh.with_name(stem + suffix)
            return p if p.is_file() else None

        sem_glb, sem_txt = near(".semantic.glb"), near(".semantic.txt")
        return cls(mesh, sem_glb if sem_txt else None, sem_txt if sem_glb else None, near(".house"))

    def all(self) -> list[Path]:
        return [p for p in (self.mesh, self.semantic_glb, self.semantic_txt, self.house) if p is not None]


_HASHES: dict[str, str] = {}


def _hash_cache_file() -> Path:
    return cache_dir().parent / "scan-hashes.json"


def content_hash(files: ScanFiles) -> str:
    """sha256 over the bytes of the scan's files; remembered (in this process and in the cache folder) per
    path, size and modification time, so a big HM3D split is read once, not at every run."""
    key = json.dumps([(str(p.resolve()), p.stat().st_size, p.stat().st_mtime_ns) for p in files.all()])
    if key in _HASHES:
        return _HASHES[key]
    cache = _hash_cache_file()
    try:
        known = json.loads(cache.read_text())
    except (OSError, ValueError):
        known = {}
    if key not in known:
        h = hashlib.sha256()
        for p in files.all():
            h.update(p.name.encode())
            with open(p, "rb") as f:
                for chunk in iter(lambda: f.read(1 << 20), b""):
                    h.update(chunk)
        known[key] = h.hexdigest()
        _write_json_atomically(cache, known)
    _HASHES[key] = known[key]
    return known[key]


def _write_json_atomically(path: Path, data) -> None:
    import os

    try:
        tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
        tmp.write_text(json.dumps(data))
        os.replace(tmp, path)
    except OSError:
        pass  # a cache: without it the hash is computed again next time


@dataclass(eq=False)
class Scan(SceneQueries):
    """A scan as a scene: what :class:`House` offers, plus its meshes and the chosen storey."""

    path: Path
    split: str
    index: int
    content_hash: str
    mesh: SceneMesh
    semantic_mesh: SceneMesh | None  # None: the visual mesh's faces carry the instances
    rooms: list[Room]
    objects: list[SceneObject]
    grid: MeshGrid
    room_types_known: bool
    source: str  # hm3d, mp3d or names
    floor_z_m: float
    wall_height_m: float
    doors: list = field(default_factory=list)
    walls: list = field(default_factory=list)
    decor: list = field(default_factory=list)
    lighting: Any = None
    _by_category: dict[str, list[SceneObject]] = field(default_factory=dict, repr=False)
    _by_id: dict[int, SceneObject] = field(default_factory=dict, repr=False)

    @property
    def seed(self) -> int:
        """A stable integer of the scan's content (where a house has its seed)."""
        return int(self.content_hash[:8], 16)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        lo, hi = self.mesh.bounds
        return (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))

    @property
    def storeys(self) -> list[Storey]:
        return self.grid.storeys

    @property
    def navgrid(self) -> NavGrid:
        return self.grid.navgrid

    def floor_height_at(self, x: float, y: float) -> float:
        """The floor under (x, y): the storey's height, or the local step or ramp where the grid has one."""
        g = self.grid
        i, j = g.navgrid.to_cell((x, y))
        H, W = g.floor_z.shape
        if 0 <= i < H and 0 <= j < W and not np.isnan(g.floor_z[i, j]):
            return float(g.floor_z[i, j])
        return self.floor_z_m

    @property
    def caster(self) -> RayCaster:
        """Ray queries on the scan's mesh (built on first use)."""
        if "_caster" not in self.__dict__:
            self.__dict__["_caster"] = RayCaster(self.mesh)
        return self.__dict__["_caster"]

    def segment_clear(self, a, b, height_m: float = 1.0) -> bool:
        """Whether a horizontal line `height_m` above this floor, from xy `a` to xy `b`, hits nothing (walls,
        for line-of-sight checks; there are no wall boxes to test against, as in a house)."""
        a, b = np.asarray(a, float)[:2], np.asarray(b, float)[:2]
        d = b - a
        length = float(np.hypot(*d))
        if length < 1e-6:
            return True
        o = np.r_[a, self.floor_z_m + height_m][None]
        _, face, _, _ = self.caster.hits(o, np.r_[d / length, 0.0][None], length)
        return bool(face[0] < 0)

    def object(self, instance_id: int) -> SceneObject:
        if not self._by_id:
            self._by_id.update({o.id: o for o in self.objects})
        return self._by_id[instance_id]

    def to_json(self) -> dict[str, Any]:
        return {
            "scan": str(self.path),
            "content_sha256": self.content_hash,
            "annotations": self.source,
            "split": self.split,
            "index": self.index,
            "bounds": list(self.bounds),
            "triangles": self.mesh.n_faces,
            "floors": [{"height_m": round(s.height_m, 3), "area_m2": round(s.area_m2, 2)} for s in self.storeys],
            "floor": self.grid.storey,
            "room_types_known": self.room_types_known,
            "rooms": [{"id": r.id, "type": r.type, "polygon": r.polygon(), "area_m2": round(r.area, 3)} for r in self.rooms],
            "objects": [
                {"id": o.id, "category": o.category, "room_id": o.room_id, "room_type": self.rooms[o.room_id].type,
                 "bbox_min": [round(float(v), 4) for v in o.bbox_min], "bbox_max": [round(float(v), 4) for v in o.bbox_max]}
                for o in self.objects
            ],
        }


# ------------------------------------------------------------------------------------------------ loading
def load_scan(files: ScanFiles, cfg, split: str, index: int) -> Scan:
    """Read a scan, its annotations and (cached) grid; `cfg` is the whole config (scene, agent)."""
    up = _up_axis(files, cfg.scene.up_axis)
    mesh = read_mesh(files.mesh, up=up)
    digest = content_hash(files)
    caster = RayCaster(mesh)
    grid = _cached_grid(files, digest, caster, GridSettings.from_config(cfg), cfg.scene.floor, up)
    floor_z = grid.storeys[grid.storey].height_m
    top = _storey_top(grid.storeys, grid.storey, float(mesh.bounds[1][2]))
    override = cfg.scene.category_map
    semantic = None
    house = read_house(files.house) if files.house is not None else None
    if files.semantic_glb is not None:
        semantic = read_mesh(files.semantic_glb, up=up)
        entries = read_semantic_txt(files.semantic_txt)
        raw = face_instances(semantic, entries)
        names = {e.instance: e.category for e in entries}
        regions = {e.instance: e.region for e in entries}
        source = "hm3d"
    elif house is not None:
        raw, names, regions = _mp3d_instances(house, mesh, override)
        source = "mp3d"
    else:
        raw, names, regions = _name_instances(mesh)
        source = "names"
    target = semantic if semantic is not None else mesh
    objects, face_inst = _objects(target, raw, names, regions, override, floor_z, top)
    target.face_instance = face_inst
    if semantic is not None and _same_geometry(mesh, semantic):
        mesh.face_instance, semantic = face_inst, None
    rooms, typed = _rooms(house, target, raw, regions, floor_z, top, mesh)
    for o in objects:
        r = _room_of(rooms, o)
        o.room_id = r
    return Scan(files.mesh, split, int(index), digest, mesh, semantic, rooms, objects, grid, typed, source,
                floor_z, top - floor_z)


def _up_axis(files: ScanFiles, setting: str) -> str:
    if setting != "auto":
        return setting
    habitat = files.semantic_glb is not None or files.house is not None or files.mesh.name.endswith(".basis.glb")
    gltf = files.mesh.suffix.lower() in (".glb", ".gltf")
    return "z" if habitat or not gltf else "y"  # habitat's scans are z up; a plain glTF follows its spec (y up)


def _storey_top(storeys: list[Storey], k: int, mesh_top: float) -> float:
    return storeys[k + 1].height_m if k + 1 < len(storeys) else mesh_top


def _same_geometry(a: SceneMesh, b: SceneMesh) -> bool:
    return a.faces.shape == b.faces.shape and a.positions.shape == b.positions.shape and \
        bool(np.array_equal(a.faces, b.faces)) and bool(np.allclose(a.positions, b.positions, atol=1e-5))


def _cached_grid(files: ScanFiles, digest: str, caster: RayCaster, s: GridSettings, storey: int, up: str) -> MeshGrid:
    """The grid, from ``<scan>.pixnav-grid-<key>.npz`` beside the scan (or the cache folder) when it is there."""
    key = hashlib.sha256(json.dumps([GRID_CACHE_VERSION, digest, s.__dict__, storey, up], sort_keys=True).encode()).hexdigest()[:16]
    name = f"{scan_stem(files.mesh)}.pixnav-grid-{key}.npz"
    for folder in (files.mesh.parent, cache_dir().parent / "grids"):
        p = folder / name
        if p.is_file():
            try:
                return _read_grid(p, s, storey)
            except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
                break  # a damaged cache is rebuilt
    grid = build_mesh_grid(caster, s, storey)
    for folder in (files.mesh.parent, cache_dir().parent / "grids"):
        try:
            folder.mkdir(parents=True, exist_ok=True)
            _write_grid(folder / name, grid)
            break
        except OSError:
            continue
    return grid


def _write_grid(path: Path, g: MeshGrid) -> None:
    import os

    tmp = path.with_name(path.name + f".{os.getpid()}.tmp.npz")
    np.savez_compressed(tmp, free=g.navgrid.free, origin=g.navgrid.origin, floor_z=g.floor_z,
                        storeys=np.array([[s.height_m, s.area_m2] for s in g.storeys]), storey=g.storey)
    os.replace(tmp, path)


def _read_grid(path: Path, s: GridSettings, storey: int) -> MeshGrid:
    with np.load(path) as z:
        storeys = [Storey(float(h), float(a)) for h, a in z["storeys"]]
        nav = NavGrid(z["free"].astype(bool), z["origin"], s.cell_m, s.radius_m)
        return MeshGrid(nav, z["floor_z"], storeys, int(z["storey"]))


# --------------------------------------------------------------------------------------------- semantics
def _name_instances(mesh: SceneMesh) -> tuple[np.ndarray, dict[int, str], dict[int, int]]:
    """Each named group is an instance (id = group index + 1); its name is its category text."""
    fg = mesh.face_group if mesh.face_group is not None else np.full(mesh.n_faces, -1)
    return np.where(fg >= 0, fg + 1, 0).astype(np.int32), {g + 1: n for g, n in enumerate(mesh.groups)}, {}


def _mp3d_instances(h: MP3DHouse, mesh: SceneMesh, override) -> tuple[np.ndarray, dict[int, str], dict[int, int]]:
    """(instance per face, name per instance, region per instance): a face belongs to the smallest object box
    that holds all three of its corners (a .house file has boxes, not faces; habitat's per-face segmentation
    PLY is not read); an object's name is its raw category where the table knows it, else its mpcat40 one."""
    v = mesh.positions[mesh.faces]  # (F, 3, 3)
    out = np.zeros(mesh.n_faces, np.int32)
    best = np.full(mesh.n_faces, np.inf)
    for o in h.objects:
        lo, hi = np.asarray(o.bbox_lo) - 1e-3, np.asarray(o.bbox_hi) + 1e-3
        inside = np.all((v >= lo) & (v <= hi), axis=(1, 2))
        vol = float(np.prod(hi - lo))
        take = inside & (vol < best)
        out[take] = o.index + 1
        best[take] = vol
    names = {o.index + 1: (o.raw_name if map_category(o.raw_name, override) else o.mpcat40_name) for o in h.objects}
    return out, names, {o.index + 1: o.region_index for o in h.objects}


def _objects(mesh: SceneMesh, raw: np.ndarray, names: dict[int, str], regions: dict[int, int], override,
             floor_z: float, top: float) -> tuple[list[SceneObject], np.ndarray]:
    """Objects of known categories on the chosen storey, numbered 1..N; (F,) our instance id per face."""
    ids = np.unique(raw[raw > 0])
    lut = np.zeros(int(raw.max()) + 1 if len(raw) else 1, np.int32)
    objects: list[SceneObject] = []
    pts = mesh.positions[mesh.faces]  # (F, 3, 3)
    order = np.argsort(raw, kind="stable")
    starts = np.searchsorted(raw[order], ids)
    ends = np.searchsorted(raw[order], ids, side="right")
    for iid, a, b in zip(ids, starts, ends, strict=True):
        category = map_category(names.get(int(iid), ""), override)
        if category is None:
            continue
        p = pts[order[a:b]].reshape(-1, 3)
        lo, hi = p.min(axis=0), p.max(axis=0)
        if hi[2] < floor_z - 0.1 or lo[2] > top - 0.1:
            continue  # another storey
        lo, hi = lo - [0, 0, floor_z], hi - [0, 0, floor_z]
        oid = len(objects) + 1
        objects.append(SceneObject(oid, category, int(regions.get(int(iid), 0)), lo.astype(float), hi.astype(float), 0.0, []))
        lut[iid] = oid
    return objects, lut[raw]


def _rooms(h: MP3DHouse | None, mesh: SceneMesh, raw: np.ndarray, regions: dict[int, int], floor_z: float,
           top: float, visual: SceneMesh) -> tuple[list[Room], bool]:
    """Typed rooms from an MP3D .house; untyped ones from HM3D regions (their faces' extent on this storey);
    else one untyped room over the whole scan."""
    if h is not None:
        rooms = []
        for reg in h.regions:
            lo, hi = np.asarray(reg.bbox_lo), np.asarray(reg.bbox_hi)
            if hi[2] < floor_z + 0.3 or lo[2] > top - 0.3:
                continue
            rooms.append(Room(len(rooms), MP3D_ROOMS.get(reg.room_type, UNKNOWN_ROOM), float(lo[0]), float(lo[1]),
                              float(hi[0]), float(hi[1])))
        if rooms:
            return rooms, True
    if regions:
        v = mesh.positions[mesh.faces]  # (F, 3, 3)
        c = v.mean(axis=1)
        on = (c[:, 2] > floor_z - 0.05) & (c[:, 2] < top - 0.05)
        reg = np.array([regions.get(int(i), -1) for i in raw]) if len(raw) else np.zeros(0, int)
        rooms = []
        for rid in sorted(set(reg[on & (reg >= 0)].tolist())):
            p = v[on & (reg == rid)].reshape(-1, 3)
            lo, hi = p.min(axis=0), p.max(axis=0)
            rooms.append(Room(len(rooms), UNKNOWN_ROOM, float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])))
        if rooms:
            return rooms, False
    lo, hi = visual.bounds
    return [Room(0, UNKNOWN_ROOM, float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))], False


def _room_of(rooms: list[Room], o: SceneObject) -> int:
    cx, cy = o.center[:2]
    inside = [r for r in rooms if r.contains(cx, cy)]
    if inside:
        return min(inside, key=lambda r: r.area).id
    return int(np.argmin([np.hypot(*(r.center - (cx, cy))) for r in rooms]))
