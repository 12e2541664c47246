"""`pixnav scene`: write one house's top-down map, a few first-person views and its ground truth."""

from __future__ import annotations

import json
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pixnav_cli.errors import InputError
from pixnav_cli.interrupts import write_bytes_atomically, write_image
from pixnav_cli.paths import make_out_dir
from pixnav_cli.sim.house import House
from pixnav_cli.sim.scan.export import Exported, export_hm3d, hm3d_name
from pixnav_cli.sim.scenes import load_scene
from pixnav_cli.sim.semantics import OBJECTNAV_CATEGORIES
from pixnav_cli.sim.topdown import draw_topdown
from pixnav_cli.sim.views import colorize_depth, colorize_semantic, contact_sheet, object_view_pose
from pixnav_cli.sim.world import World


@dataclass
class SceneSummary:
    out_dir: str
    split: str
    index: int
    seed: int
    rooms: list[dict] = field(default_factory=list)  # id, type, area_m2, objects
    objects_by_category: dict[str, int] = field(default_factory=dict)
    files: list[str] = field(default_factory=list)
    build_time_s: float = 0.0
    navigable_m2: float = 0.0
    source: str = "procedural"  # or the scan's path

    def to_dict(self) -> dict:
        return dict(self.__dict__)


def _imwrite(path: Path, rgb: np.ndarray) -> None:
    write_image(path, rgb)


def export_scene(cfg, out_dir: Path | str, views: int = 4, seed: int = 0, px_per_m: float = 60) -> SceneSummary:
    """Scene `cfg.scene.seed` of split `cfg.scene.split` (a house, or a scan with scene.source=scans):
    topdown.png, view_k_{rgb,depth,semantic,sheet}.png from navigable poses looking at objects (ObjectNav
    categories first), and house.json (scene.json for a scan)."""
    out = make_out_dir(out_dir)
    house = load_scene(cfg)
    summary = SceneSummary(str(out), house.split, house.index, house.seed)
    summary.source = "procedural" if isinstance(house, House) else str(house.path)
    rng = np.random.default_rng(seed)
    with World(house, cfg) as world:
        summary.build_time_s = round(world.build_time_s, 4)
        grid = world.navgrid
        summary.navigable_m2 = round(float(grid.largest.sum()) * grid.cell_m**2, 2)
        targets = [o for c in OBJECTNAV_CATEGORIES for o in house.objects_of(c)]
        rng.shuffle(targets)
        others = [o for o in house.objects if o.category not in OBJECTNAV_CATEGORIES]
        # one object per category first, so the views show variety
        firsts, seen = [], set()
        for o in targets + others:
            if o.category not in seen:
                firsts.append(o)
                seen.add(o.category)
        poses, names = [], []
        for obj in firsts:
            if len(poses) >= views:
                break
            pose = object_view_pose(house, grid, obj, rng, cfg.camera, cfg.actions)
            if pose is not None:
                poses.append(pose)
                names.append(f"{obj.category} #{obj.id} ({house.rooms[obj.room_id].type.replace('_', ' ')})")
        while len(poses) < views:
            xy = grid.sample(rng)
            poses.append(world.pose.__class__(float(xy[0]), float(xy[1]), float(rng.uniform(-np.pi, np.pi)), 0.0))
            names.append("random pose")
        for k, (pose, name) in enumerate(zip(poses, names, strict=True)):
            obs = world.render(pose=pose)
            files = {
                f"view_{k}_rgb.png": obs.rgb,
                f"view_{k}_depth.png": colorize_depth(obs.depth),
                f"view_{k}_semantic.png": colorize_semantic(obs.semantic),
                f"view_{k}_sheet.png": contact_sheet(obs, title=f"view {k}: {name}"),
            }
            for fname, img in files.items():
                _imwrite(out / fname, img)
                summary.files.append(fname)
        top = draw_topdown(house, grid, agents=poses, px_per_m=px_per_m)
        _imwrite(out / "topdown.png", top)
        summary.files.insert(0, "topdown.png")
    gt = house.to_json()
    gt["views"] = [{"file": f"view_{k}_rgb.png", "pose": {"x": p.x, "y": p.y, "yaw": p.yaw, "pitch": p.pitch}, "target": n}
                   for k, (p, n) in enumerate(zip(poses, names, strict=True))]
    gt_name = "house.json" if isinstance(house, House) else "scene.json"
    write_bytes_atomically(out / gt_name, json.dumps(gt, indent=1))
    summary.files.append(gt_name)
    per_room = Counter(o.room_id for o in house.objects)
    summary.rooms = [{"id": r.id, "type": r.type, "area_m2": round(r.area, 1), "objects": per_room.get(r.id, 0)} for r in house.rooms]
    summary.objects_by_category = dict(sorted(Counter(o.category for o in house.objects).items()))
    return summary


def export_house(cfg, folder: Path | str) -> Exported:
    """House `cfg.scene.seed` of `cfg.scene.split` in HM3D's layout, into `folder`."""
    if cfg.scene.source != "procedural":
        raise InputError("--export writes a procedural house (--seed, --split); a scan is a file already: drop --scan")
    house = load_scene(cfg)
    return export_hm3d(house, Path(folder), hm3d_name(house.split, house.index))
