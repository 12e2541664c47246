"""The ObjectNav episode set and the goal's viewpoints.

Episode `k` is a pure function of ``(split, seed, k)`` and the scene config: its house index, its random
stream and its target all come from `data.episodes.derive_seed`. The target is drawn uniformly among the
configured categories present (and reachable) in that house; the start is a uniform navigable point of the
house's largest component with a uniform heading, at least `min_start_geodesic_m` from the nearest
viewpoint. A slot that finds no episode after `sample_attempts` tries is reported as unsampled.

Viewpoints (Habitat's definition): the navigable points within `viewpoint_radius_m` of the footprint of
any instance of the target category, with no full-height wall on the straight line to it (a point behind
the wall of the object's room is not a viewpoint). Distances to them are geodesic: one Dijkstra from the query point
(`NavGrid.distance_field`) and the minimum over the viewpoint cells.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pixnav_cli.config import PixnavConfig
from pixnav_cli.data.episodes import derive_seed
from pixnav_cli.evaluation.harness import WorldCache
from pixnav_cli.sim.camera import AgentPose

#: a stable id mixed into every ObjectNav seed (keeps them apart from pixel-goal eval seeds)
OBJECTNAV_STREAM = 707


@dataclass(frozen=True)
class ObjectNavEpisode:
    split: str
    index: int
    house_index: int
    scene_seed: int
    episode_seed: int
    target: str
    start: AgentPose
    geodesic_m: float  # start -> nearest viewpoint

    def to_dict(self) -> dict:
        return {
            "split": self.split,
            "index": self.index,
            "house_index": self.house_index,
            "scene_seed": self.scene_seed,
            "episode_seed": self.episode_seed,
            "target": self.target,
            "start": [self.start.x, self.start.y, self.start.yaw, self.start.pitch],
            "geodesic_m": self.geodesic_m,
        }


class ViewpointRegion:
    """A success region on a nav grid: `mask` (H, W) of cells where stopping counts; geodesic distances to it."""

    mask: np.ndarray
    grid: object

    @property
    def empty(self) -> bool:
        return not self.mask.any()

    def distance(self, xy) -> float:
        """Geodesic distance from xy to the nearest viewpoint, metres (inf if none is reachable)."""
        if self.empty:
            return math.inf
        field = self.grid.distance_field(np.asarray(xy, float))
        return float(field[self.mask].min())

    def points(self) -> np.ndarray:
        """(K, 2) world xy of the viewpoint cells (for maps)."""
        return self.grid.to_world(np.argwhere(self.mask)).reshape(-1, 2)


class Viewpoints(ViewpointRegion):
    """The success region of one target category in one house, on the house's nav grid."""

    def __init__(self, house, grid, category: str, radius_m: float):
        self.category = category
        self.objects = house.objects_of(category)
        H, W = grid.free.shape
        xs = grid.origin[0] + (np.arange(W) + 0.5) * grid.cell_m
        ys = grid.origin[1] + (np.arange(H) + 0.5) * grid.cell_m
        walls = wall_mask(house, xs, ys)
        near = np.zeros((H, W), bool)
        for o in self.objects:
            x0, y0, x1, y1 = o.footprint()
            dx = np.maximum(np.maximum(x0 - xs, 0.0), xs - x1)[None, :]  # (1, W)
            dy = np.maximum(np.maximum(y0 - ys, 0.0), ys - y1)[:, None]  # (H, 1)
            cand = (np.hypot(dx, dy) <= radius_m) & grid.largest & ~near
            ij = np.argwhere(cand)  # (K, 2)
            if len(ij):
                p = np.stack([xs[ij[:, 1]], ys[ij[:, 0]]], 1)  # (K, 2) cell centres
                q = np.stack([np.clip(p[:, 0], x0, x1), np.clip(p[:, 1], y0, y1)], 1)  # nearest footprint points
                seen = ~segments_hit(p, q, walls, grid)
                near[ij[seen, 0], ij[seen, 1]] = True
        self.mask = near  # reachable viewpoint cells with no wall between them and the object (H, W)
        self.grid = grid


def wall_mask(house, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """(H, W) cells whose centre lies inside a full-height wall (lintels over doorways do not count)."""
    mask = np.zeros((len(ys), len(xs)), bool)
    for w in getattr(house, "walls", []):
        if w.z0 > 0.0:
            continue
        cols = (xs >= w.x0) & (xs <= w.x1)
        rows = (ys >= w.y0) & (ys <= w.y1)
        mask[np.ix_(rows, cols)] = True
    return mask


def segments_hit(p: np.ndarray, q: np.ndarray, walls: np.ndarray, grid) -> np.ndarray:
    """(K,) whether the straight segment p[k] -> q[k] crosses a wall cell (sampled every cell / 2)."""
    length = float(np.max(np.linalg.norm(q - p, axis=1))) if len(p) else 0.0
    n = max(2, int(np.ceil(length / (grid.cell_m / 2))) + 1)
    t = np.linspace(0.0, 1.0, n)[None, :, None]  # (1, S, 1)
    pts = p[:, None, :] + t * (q - p)[:, None, :]  # (K, S, 2)
    ij = grid.to_cell(pts)  # (K, S, 2) rows, cols
    H, W = walls.shape
    ok = (ij[..., 0] >= 0) & (ij[..., 0] < H) & (ij[..., 1] >= 0) & (ij[..., 1] < W)
    hit = np.zeros(ok.shape, bool)
    hit[ok] = walls[ij[..., 0][ok], ij[..., 1][ok]]
    return hit.any(axis=1)


def slot_house(cfg: PixnavConfig, k: int, attempt: int) -> int:
    return derive_seed(cfg.objectnav.seed, OBJECTNAV_STREAM, k, attempt, 1) % cfg.objectnav.houses


def slot_seed(cfg: PixnavConfig, k: int, attempt: int) -> int:
    return derive_seed(cfg.objectnav.seed, OBJECTNAV_STREAM, k, attempt, 2)


def present_targets(house, grid, cfg: PixnavConfig) -> dict[str, Viewpoints]:
    """Configured targets with at least one reachable viewpoint in this house, in config order."""
    out = {}
    for c in cfg.objectnav.targets:
        vp = Viewpoints(house, grid, c, cfg.objectnav.viewpoint_radius_m)
        if not vp.empty:
            out[c] = vp
    return out


def sample_in_house(world, k: int, seed: int, house_index: int, cfg: PixnavConfig, max_starts: int = 10):
    """(episode, viewpoints) for slot k in this world's house, or None."""
    rng = np.random.default_rng(seed)
    present = present_targets(world.house, world.navgrid, cfg)
    if not present:
        return None
    names = list(present)
    target = names[int(rng.integers(len(names)))]
    vp = present[target]
    for _ in range(max_starts):
        xy = world.navgrid.sample(rng)
        yaw = float(rng.uniform(-math.pi, math.pi))
        g = vp.distance(xy)
        if math.isfinite(g) and g >= cfg.objectnav.min_start_geodesic_m:
            start = AgentPose(float(xy[0]), float(xy[1]), yaw, math.radians(cfg.camera.pitch_deg))
            ep = ObjectNavEpisode(cfg.objectnav.split, k, house_index, int(world.house.seed), seed, target, start, g)
            return ep, vp
    return None


def sample_slot(cfg: PixnavConfig, k: int, worlds):
    """(world, episode, viewpoints, attempts used) for slot k; episode None if every attempt failed.

    `worlds` is an `evaluation.harness.WorldCache`-like object whose `get(house_index)` returns a World
    of `cfg.objectnav.split`."""
    world = None
    for attempt in range(cfg.objectnav.sample_attempts):
        house_index = slot_house(cfg, k, attempt)
        world = worlds.get(house_index)
        found = sample_in_house(world, k, slot_seed(cfg, k, attempt), house_index, cfg)
        if found is not None:
            return world, found[0], found[1], attempt + 1
    return world, None, None, cfg.objectnav.sample_attempts


class HouseCache(WorldCache):
    """The evaluation's WorldCache over the objectnav split."""

    def __init__(self, cfg: PixnavConfig) -> None:
        super().__init__(cfg, split=cfg.objectnav.split)
