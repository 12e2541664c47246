"""ObjectNav episodes in habitat's dataset format: run a habitat ``{split}.json.gz`` (``objectnav.episodes_file``)
and write our own episode set as one (``pixnav eval --task objectnav --export-episodes FILE``).

Running a file: episode k's scene is the scan of ``objectnav.split`` whose file name matches the episode's
``scene_id`` (folders may differ: habitat's ids start at its data root). Its start comes from
``start_position`` (Y up) and ``start_rotation`` ([x, y, z, w]); its target is ``object_category`` mapped
through the scan category table; success is habitat's rule: Stop within the protocol's success distance
(geodesic) of the nearest of the goals' ``view_points`` (not our own viewpoint region).
"""

from __future__ import annotations

import math
from functools import lru_cache
from pathlib import Path

import numpy as np

from pixnav_cli.config import PixnavConfig
from pixnav_cli.errors import InputError
from pixnav_cli.objectnav.goals import ObjectNavEpisode, ViewpointRegion, sample_slot
from pixnav_cli.sim.camera import AgentPose
from pixnav_cli.sim.scan.categories import map_category
from pixnav_cli.sim.scan.habitat_episodes import (
    HabitatEpisode,
    HabitatGoal,
    quaternion_from_yaw,
    read_episodes,
    write_episodes,
    yaw_from_quaternion,
    yup_to_zup,
    zup_to_yup,
)
from pixnav_cli.sim.scan.scan import scan_stem
from pixnav_cli.sim.scenes import scan_list, scene_id


class FileViewpoints(ViewpointRegion):
    """The success region of an episode from a file: the grid cells of its goals' view points."""

    def __init__(self, house, grid, category: str, points_xy: np.ndarray):
        self.category = category
        self.objects = house.objects_of(category)
        self.grid = grid
        pts = np.asarray(points_xy, float).reshape(-1, 2)
        snapped, found = grid.nearest_navigable_many(pts, max_dist_m=2 * grid.cell_m) if len(pts) else (pts, np.zeros(0, bool))
        self.mask = np.zeros(grid.free.shape, bool)
        if found.any():
            ij = grid.to_cell(snapped[found])
            self.mask[ij[:, 0], ij[:, 1]] = True
        self.unplaced = int((~found).sum())  # view points off this grid's free cells


@lru_cache(maxsize=4)
def _read(path: str) -> tuple[HabitatEpisode, ...]:
    return tuple(read_episodes(path))


def file_episodes(cfg: PixnavConfig) -> list[tuple[int, HabitatEpisode]]:
    """(scan index, episode) for every episode of ``objectnav.episodes_file``, checked before any runs."""
    o = cfg.objectnav
    if cfg.scene.source != "scans":
        raise InputError("objectnav.episodes_file runs habitat episodes in scans: also give the scans with "
                         "--set scene.source=scans --set scene.scans=FOLDER")
    scans = scan_list(cfg.scene, o.split)
    by_name = {scan_stem(f.mesh): i for i, f in enumerate(scans)}
    out = []
    for ep in _read(str(o.episodes_file)):
        name = scan_stem(Path(ep.scene_id))
        if name not in by_name:
            raise InputError(f"episode {ep.episode_id} is in scene {ep.scene_id}, which is not among the "
                             f"{len(scans)} scans of split '{o.split}' under {cfg.scene.scans}: point scene.scans "
                             "at the folder holding it, or pick the split with --split")
        if ep.object_category is None:
            raise InputError(f"{o.episodes_file} holds PointNav episodes (no object_category): it needs an ObjectNav "
                             "dataset")
        if map_category(ep.object_category, cfg.scene.category_map) is None:
            raise InputError(f"episode {ep.episode_id} asks for '{ep.object_category}', which the category table "
                             "does not map: add it with --set scene.category_map=FILE (docs/scans.md)")
        out.append((by_name[name], ep))
    if not out:
        raise InputError(f"{o.episodes_file} holds no episodes")
    return out


def file_slot(cfg: PixnavConfig, k: int, worlds):
    """(world, episode, viewpoints) of episode k of the file."""
    scan_index, ep = file_episodes(cfg)[k]
    world = worlds.get(scan_index)
    target = map_category(ep.object_category, cfg.scene.category_map)
    xyz = yup_to_zup(ep.start_position_yup)
    start = AgentPose(float(xyz[0]), float(xyz[1]), float(yaw_from_quaternion(ep.start_rotation_xyzw)),
                      math.radians(cfg.camera.pitch_deg))
    views = np.array([yup_to_zup(p)[:2] for p in ep.view_points_yup]).reshape(-1, 2)
    vp = FileViewpoints(world.house, world.navgrid, target, views)
    g = vp.distance(start.xy)
    episode = ObjectNavEpisode(cfg.objectnav.split, k, scan_index, int(world.house.seed), 0, target, start, g)
    return world, episode, vp


# ------------------------------------------------------------------------------------------------ export
def export_objectnav_episodes(cfg: PixnavConfig, path: Path, worlds) -> int:
    """Sample the ObjectNav episode set of `cfg.objectnav` (no agent runs) and write it as a habitat dataset."""
    episodes = []
    for k in range(cfg.objectnav.episodes):
        world, ep, vp, _ = sample_slot(cfg, k, worlds)
        if ep is None:
            continue
        floor = float(getattr(world.house, "floor_z_m", 0.0))
        goals = [HabitatGoal(zup_to_yup(np.r_[o.center[:2], floor + o.center[2]]), o.id, vp.category,
                             [zup_to_yup(np.r_[p, floor]) for p in vp.points()]) for o in vp.objects]
        episodes.append(HabitatEpisode(
            str(k), scene_id(cfg, world.house), zup_to_yup(np.r_[ep.start.x, ep.start.y, floor]),
            quaternion_from_yaw(ep.start.yaw), ep.target, goals, geodesic_distance=ep.geodesic_m,
        ))
    write_episodes(path, episodes)
    return len(episodes)
