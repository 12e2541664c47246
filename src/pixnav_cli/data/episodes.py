"""Pixel-goal episodes: sample a start and a goal pixel, then roll out the expert with per-step labels.

The same sampler serves generation (`pixnav gen`) and evaluation (`pixnav eval`), so evaluation
episodes are drawn exactly as training episodes are, only from other houses and seeds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pixnav_cli.actions import Action
from pixnav_cli.config import PixnavConfig
from pixnav_cli.data.expert import ExpertFailure, ExpertSettings, ShortestPathExpert, field_at_many
from pixnav_cli.data.store import EpisodeRecord
from pixnav_cli.sim.camera import AgentPose, project
from pixnav_cli.sim.pixel_goals import MAX_GOAL_SNAP_M, in_depth_range, points_under

#: goal points higher than this above the floor are not sampled (ceilings, tops of walls), metres
MAX_GOAL_HEIGHT_M = 1.8
#: share of goal pixels drawn on objects (the rest: any surface below MAX_GOAL_HEIGHT_M)
OBJECT_PIXEL_SHARE = 0.5
#: the goal's Dijkstra field is computed this far past the episode's distance range (metres); farther
#: lookups fall back to the whole field (ShortestPathExpert), so the margin changes speed, never labels
GOAL_FIELD_MARGIN_M = 1.0


def derive_seed(*parts: int) -> int:
    """A 63-bit seed that depends only on `parts` (stable across runs, platforms and worker counts)."""
    return int(np.random.SeedSequence([int(p) for p in parts]).generate_state(2, dtype=np.uint64)[0] >> np.uint64(1))


@dataclass(frozen=True)
class EpisodeSpec:
    """Everything that defines a pixel-goal episode (the rollout is a function of this and the policy)."""

    split: str
    house_index: int
    scene_seed: int
    episode_seed: int
    start: AgentPose
    goal_pixel: tuple[float, float]
    goal_point: tuple[float, float, float]
    goal_target: tuple[float, float]
    geodesic_m: float

    def to_dict(self) -> dict:
        return {
            "split": self.split,
            "house_index": self.house_index,
            "scene_seed": self.scene_seed,
            "episode_seed": self.episode_seed,
            "start": [self.start.x, self.start.y, self.start.yaw, self.start.pitch],
            "goal_pixel": list(self.goal_pixel),
            "goal_point": list(self.goal_point),
            "goal_target": list(self.goal_target),
            "geodesic_m": self.geodesic_m,
        }


def goal_visibility(goal_point: np.ndarray, pose: AgentPose, depth: np.ndarray, cfg: PixnavConfig) -> tuple[np.ndarray, bool]:
    """Project the goal point into the frame; visible if inside the image and not occluded (from depth)."""
    uv, z = project(np.asarray(goal_point, dtype=np.float64)[None], pose, cfg.camera)
    u, v, z = float(uv[0, 0]), float(uv[0, 1]), float(z[0])
    h, w = depth.shape
    inside = z > cfg.camera.near_m and -0.5 <= u < w - 0.5 and -0.5 <= v < h - 0.5
    visible = False
    if inside:
        x, y = min(max(int(round(u)), 0), w - 1), min(max(int(round(v)), 0), h - 1)
        # occluded if something is clearly nearer than the goal along that ray (5 cm + 3 % slack)
        visible = bool(depth[y, x] >= z - (0.05 + 0.03 * z))
    return np.array([u, v], dtype=np.float32), visible


def _goal_candidates(rng: np.random.Generator, obs, cfg: PixnavConfig, pose: AgentPose, n: int, objects_only: bool):
    """Up to `n` random pixels of the frame whose 3D point is a plausible goal: (pixels (K,2), points (K,3))."""
    h, w = obs.depth.shape
    if objects_only and obs.instance is not None:
        ys, xs = np.nonzero(obs.instance > 0)
    else:
        ys, xs = np.divmod(np.arange(h * w), w)
    if len(xs) == 0:
        return np.zeros((0, 2)), np.zeros((0, 3))
    pick = rng.choice(len(xs), size=min(n, len(xs)), replace=False)
    xs, ys = xs[pick], ys[pick]
    ok = in_depth_range(obs.depth[ys, xs].astype(np.float64), cfg.camera)
    pix = np.stack([xs[ok], ys[ok]], axis=1).astype(np.float64)
    pts = points_under(pix, obs.depth, pose, cfg.camera)
    low = pts[:, 2] <= MAX_GOAL_HEIGHT_M
    return pix[low], pts[low]


def sample_goal(rng: np.random.Generator, obs, cfg: PixnavConfig, pose: AgentPose, grid, geodesic_range, tries: int):
    """Draw a goal pixel in the first frame whose target's geodesic distance lies in `geodesic_range`.

    A wanted distance is drawn uniformly in the range and the candidate pixel closest to it is taken, so
    the dataset covers near and far goals evenly instead of following the (short-heavy) distribution of
    distances in view. Returns (pixel, point, target, geodesic) or None.
    """
    lo, hi = geodesic_range
    wanted = rng.uniform(lo, hi)
    objects_only = rng.random() < OBJECT_PIXEL_SHARE
    pix, pts = _goal_candidates(rng, obs, cfg, pose, 4 * tries, objects_only)
    start = np.array([pose.x, pose.y])
    # one Dijkstra for all candidates (geodesics are symmetric), stopped at the range's end
    from_start = grid.distance_field(start, limit_m=hi)
    snapped, found = grid.nearest_navigable_many(pts[:, :2], max_dist_m=MAX_GOAL_SNAP_M)
    keep = np.flatnonzero(found).tolist()
    if not keep:
        return None
    targets = snapped[found]
    g = field_at_many(grid, from_start, targets)
    ok = np.isfinite(g) & (g >= lo) & (g <= hi)
    if not ok.any():
        return None
    order = np.flatnonzero(ok)
    j = int(order[np.argmin(np.abs(g[order] - wanted))])
    k = keep[j]
    best = ((float(pix[k, 0]), float(pix[k, 1])), pts[k], targets[j], float(g[j]))
    if best is not None:
        # the exact value eval and the metrics use; Dijkstra from the goal stops a little past the range, and
        # the expert that walks this episode reuses that field (expert_settings)
        g = grid.geodesic(start, best[2], limit_m=hi + GOAL_FIELD_MARGIN_M)
        if not (math.isfinite(g) and lo <= g <= hi):
            return None
        best = (*best[:3], float(g))
    return best


def sample_episode(
    world,
    rng: np.random.Generator,
    cfg: PixnavConfig,
    geodesic_range: tuple[float, float],
    *,
    split: str,
    house_index: int,
    episode_seed: int,
    max_starts: int = 10,
):
    """Sample a start pose and a goal pixel whose target's geodesic lies in `geodesic_range`.

    Returns (EpisodeSpec, first Observation) or None if `max_starts` start poses gave no usable pixel.
    """
    grid = world.navgrid
    for _ in range(max_starts):
        xy = grid.sample(rng)
        start = AgentPose(float(xy[0]), float(xy[1]), float(rng.uniform(-math.pi, math.pi)), 0.0)
        world.reset(start)
        obs = world.render(semantic=True)
        goal = sample_goal(rng, obs, cfg, start, grid, geodesic_range, cfg.gen.max_pixel_tries)
        if goal is None:
            continue
        pixel, point, target, g = goal
        spec = EpisodeSpec(
            split=split,
            house_index=house_index,
            scene_seed=int(world.house.seed),
            episode_seed=episode_seed,
            start=start,
            goal_pixel=pixel,
            goal_point=tuple(float(v) for v in point),
            goal_target=(float(target[0]), float(target[1])),
            geodesic_m=g,
        )
        return spec, obs
    return None


class Discard(Exception):
    """An episode that must not be stored; `.reason` is counted in the generation stats."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


def expert_settings(cfg: PixnavConfig, spec: EpisodeSpec | None = None) -> ExpertSettings:
    """The expert's settings; with the episode's `spec`, its goal field is bounded a little past the start's
    distance (the expert walks downhill; a lookup past the bound falls back to the whole field)."""
    limit = None if spec is None else spec.geodesic_m + GOAL_FIELD_MARGIN_M
    return ExpertSettings(stop_distance_m=cfg.gen.success_distance_m - cfg.gen.stop_margin_m, field_limit_m=limit)


def rollout_expert(world, spec: EpisodeSpec, cfg: PixnavConfig, first_obs=None, episode_index: int = 0) -> EpisodeRecord:
    """Walk the expert from the spec's start to Stop, rendering and labelling every step.

    The expert needs only the nav grid, so the walk is planned first and rendered afterwards: an episode
    that is discarded costs no renders. (The world is kinematic and `render(pose=)` draws exactly what
    `render()` draws at that pose, so the frames are those of rendering step by step.)
    Raises Discard('oscillation' | 'stuck' | 'cornered' | 'too_long' | 'collision') for unusable episodes.
    """
    world.reset(spec.start)
    goal_point = np.array(spec.goal_point)
    expert = ShortestPathExpert(world.navgrid, np.array(spec.goal_target), goal_point, cfg, expert_settings(cfg, spec))
    max_steps = cfg.gen.max_steps
    action, pose = [], []
    truncated = False
    while True:
        p = world.pose
        try:
            a = expert.act(p)
        except ExpertFailure as exc:
            raise Discard(exc.reason) from None
        action.append(int(a))
        pose.append(p)
        if a == Action.STOP:
            break
        if len(action) >= max_steps:
            if cfg.gen.too_long == "discard":
                raise Discard("too_long")
            truncated = True
            break
        if world.step(a).collided:
            raise Discard("collision")
    rgb, track, visible = [], [], []
    for i, p in enumerate(pose):
        obs = first_obs if i == 0 and first_obs is not None else world.render(semantic=False, pose=p)
        uv, vis = goal_visibility(goal_point, p, obs.depth, cfg)
        rgb.append(obs.rgb)
        track.append(uv)
        visible.append(vis)
    t = len(action)
    distance = np.arange(t - 1, -1, -1, dtype=np.int32)
    if truncated:
        # distance still counts the steps the expert would need: finish the rollout without rendering
        world.step(Action(action[-1]))
        distance = distance + _remaining_steps(world, expert)
    return episode_record(spec, episode_index, truncated, rgb=rgb, action=action, track=track, track_visible=visible,
                          distance=distance, pose=[(p.x, p.y, p.yaw, p.pitch) for p in pose],
                          collided=[False] * t)


def episode_record(spec: EpisodeSpec, episode_index: int, truncated: bool, **steps) -> EpisodeRecord:
    """An EpisodeRecord from per-step lists (rgb, action, track, track_visible, distance, pose, collided)
    and the spec's per-episode metadata: the one place both the expert and DAgger rollouts build it."""
    return EpisodeRecord(
        rgb=np.stack(steps["rgb"]),
        action=np.asarray(steps["action"], dtype=np.int8),
        track=np.stack(steps["track"]).astype(np.float32),
        track_visible=np.asarray(steps["track_visible"], dtype=bool),
        distance=np.asarray(steps["distance"], dtype=np.int32),
        pose=np.asarray(steps["pose"], dtype=np.float32),
        collided=np.asarray(steps["collided"], dtype=bool),
        goal_pixel=np.asarray(spec.goal_pixel, dtype=np.float32),
        goal_point=np.asarray(spec.goal_point, dtype=np.float32),
        goal_target=np.asarray(spec.goal_target, dtype=np.float32),
        geodesic_m=spec.geodesic_m,
        scene_seed=spec.scene_seed,
        episode_seed=spec.episode_seed,
        episode_index=episode_index,
        house_index=spec.house_index,
        truncated=truncated,
    )


def _remaining_steps(world, expert: ShortestPathExpert, limit: int = 512) -> int:
    """Steps the expert still needs after a truncation (no rendering: poses only)."""
    steps = 0
    while steps < limit:
        try:
            a = expert.act(world.pose)
        except ExpertFailure:
            break
        if a == Action.STOP:
            break
        world.step(a)
        steps += 1
    return steps + 1
