"""The one place that decides where a scene comes from: ``load_scene(cfg, split, index)``.

``scene.source=procedural`` (the default) generates house `index` of `split` from its seed;
``scene.source=scans`` reads scan ``index mod N`` of the split's N scans (listed by :func:`scan_list`). Either
way the caller gets a scene with rooms, objects, bounds and a grid to walk (:func:`scene_navgrid`), and
:class:`~pixnav_cli.sim.world.World` renders it with the renderer :func:`renderer_for` picks.
"""

from __future__ import annotations

import glob
import json
from functools import lru_cache
from pathlib import Path

from pixnav_cli.config import PixnavConfig
from pixnav_cli.errors import InputError
from pixnav_cli.sim.house import House, generate_house
from pixnav_cli.sim.navgrid import NavGrid
from pixnav_cli.sim.scan.categories import map_sha256
from pixnav_cli.sim.scan.export import hm3d_name
from pixnav_cli.sim.scan.scan import Scan, ScanFiles, content_hash, is_scan_mesh, load_scan

Scene = House | Scan


def load_scene(cfg, split: str | None = None, index: int | None = None) -> Scene:
    """Scene `index` (default ``scene.seed``) of `split` (default ``scene.split``) under the config's source."""
    split = cfg.scene.split if split is None else split
    index = cfg.scene.seed if index is None else int(index)
    if cfg.scene.source == "procedural":
        return generate_house(split, index, cfg.scene)
    scans = scan_list(cfg.scene, split)
    return _load_cached(scans[index % len(scans)], cfg.model_dump_json(include={"scene", "agent"}), split, index)


_LAST: dict = {}


def _load_cached(files: ScanFiles, cfg_json: str, split: str, index: int) -> Scan:
    """The last scan loaded, again (a worker reuses it for every episode of that scan)."""
    key = (files, cfg_json, content_hash(files))
    if _LAST.get("key") != key:
        cfg = PixnavConfig.model_validate(json.loads(cfg_json))
        _LAST.clear()
        _LAST.update(key=key, scan=load_scan(files, cfg, split, index))
    scan: Scan = _LAST["scan"]
    scan.split, scan.index = split, int(index)
    return scan


def scene_navgrid(scene: Scene, cfg) -> NavGrid:
    if isinstance(scene, Scan):
        return scene.navgrid
    return NavGrid.build(scene, cfg.agent.radius_m, cfg.scene.grid_cell_m, cfg.agent.height_m)


def scene_record(cfg, split: str) -> dict:
    """What a store or report records of where its scenes came from: for scans, every scan of the split with
    its content hash (a resumed ``gen`` refuses a scan that changed)."""
    if cfg.scene.source == "procedural":
        return {"source": "procedural"}
    root = Path(cfg.scene.scans).expanduser()
    base = root.parent if root.is_file() else root
    scans = [{"file": str(f.mesh.relative_to(base)) if f.mesh.is_relative_to(base) else str(f.mesh),
              "sha256": content_hash(f)} for f in scan_list(cfg.scene, split)]
    record = {"source": "scans", "root": str(root), "floor": cfg.scene.floor, "scans": scans}
    if cfg.scene.category_map:
        record["category_map_sha256"] = map_sha256(cfg.scene.category_map)
    return record


# ---------------------------------------------------------------------------------------------- listing
def scan_list(scene_cfg, split: str) -> list[ScanFiles]:
    """The scans of `split`, sorted: from ``scene.scan_splits`` where it names the split, else the split's own
    subfolder (HM3D's train/ val/), else every scan under ``scene.scans``."""
    return list(_scan_list(scene_cfg.scans, json.dumps(scene_cfg.scan_splits, sort_keys=True), split))


@lru_cache(maxsize=32)
def _scan_list(root_s: str, splits_json: str, split: str) -> tuple[ScanFiles, ...]:
    root = Path(root_s).expanduser()
    if not root.exists():
        raise InputError(f"scene.scans={root_s}: no such file or folder: give the path of a scan or a folder of scans")
    splits = json.loads(splits_json)
    if root.is_file() and root.name.endswith(".scene_dataset_config.json"):
        base, patterns = root.parent, _dataset_globs(root)
    elif root.is_file():
        return (ScanFiles.beside(root),)
    else:
        base, patterns = root, ["**/*"]
    if split in splits:
        want = splits[split]
        patterns = [want] if isinstance(want, str) else list(want)
    elif any(p.startswith(f"{split}/") for p in patterns):  # a dataset config's per-split globs
        patterns = [p for p in patterns if p.startswith(f"{split}/")]
    elif (base / split).is_dir():
        patterns = [f"{split}/{p}" for p in patterns]
    found = sorted({Path(p) for pat in patterns for p in glob.glob(str(base / pat), recursive=True)})
    meshes = [p for p in found if p.is_file() and is_scan_mesh(p)]
    meshes = _prefer_basis(meshes)
    if not meshes:
        raise InputError(f"no scans for split '{split}' under {root} (looked for {', '.join(patterns)}): "
                         "check scene.scans, or list them per split with --set scene.scan_splits")
    return tuple(ScanFiles.beside(p) for p in meshes)


def _prefer_basis(meshes: list[Path]) -> list[Path]:
    """HM3D ships ``x.basis.glb`` and sometimes ``x.glb`` side by side: one scene, listed once."""
    names = {p.with_name(p.name.replace(".basis.glb", ".glb")) for p in meshes if p.name.endswith(".basis.glb")}
    return [p for p in meshes if p not in names]


def _dataset_globs(config: Path) -> list[str]:
    """The stage globs of a habitat scene_dataset_config.json (``stages.paths[".glb"]``)."""
    try:
        d = json.loads(config.read_text())
        paths = d.get("stages", {}).get("paths", {})
        globs = [g for ext in (".glb", ".gltf", ".obj", ".ply") for g in paths.get(ext, [])]
    except (OSError, ValueError, AttributeError) as e:
        raise InputError(f"cannot read the habitat dataset config {config} ({e}): check the file") from None
    if not globs:
        raise InputError(f"{config} lists no stages (stages.paths['.glb']): point scene.scans at the scans' folder")
    return globs


def untyped_scans(cfg, split: str) -> tuple[int, int]:
    """(scans of `split` with no room types, all scans of it): only an MP3D ``.house`` types rooms."""
    if cfg.scene.source == "procedural":
        return 0, 0
    scans = scan_list(cfg.scene, split)
    return sum(1 for f in scans if f.house is None), len(scans)


def scene_id(cfg, scene: Scene) -> str:
    """The scene id an exported episode gets (habitat's ``scene_id``): a scan's file relative to
    ``scene.scans``, or where ``pixnav scene --export`` and the test data put a house."""
    if isinstance(scene, Scan):
        root = Path(cfg.scene.scans)
        root = root.parent if root.is_file() else root
        return str(scene.path.relative_to(root)) if scene.path.is_relative_to(root) else str(scene.path)
    name = hm3d_name(scene.split, scene.index)
    return f"{scene.split}/{int(scene.index):05d}-{name}/{name}.glb"
