"""The evaluation episode set: a pure function of (split, seed, level, count, scene and camera config).

Episode `k` of level `L` is drawn by the generator's own sampler (`data.episodes.sample_episode`), in a
house of the evaluation split and with a random stream that depend only on ``(eval.seed, L, k)`` and the
attempt number; nothing depends on the order episodes run in, the worker that runs them, or the policy.
If a house yields no episode in the level's distance range after two random streams, the slot moves on
to another house (also derived from the slot), up to `eval.sample_attempts` attempts.

The goal pixel is drawn in the first rendered frame, so changing the camera (a sweep) keeps the start
poses and houses of the first attempt but draws goal pixels in the new image.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pixnav_cli.config import PixnavConfig
from pixnav_cli.config.eval import LEVELS
from pixnav_cli.data.episodes import derive_seed, sample_episode
from pixnav_cli.evaluation.harness import WorldCache
from pixnav_cli.sim.scan.habitat_episodes import (
    HabitatEpisode,
    HabitatGoal,
    quaternion_from_yaw,
    write_episodes,
    zup_to_yup,
)
from pixnav_cli.sim.scenes import scene_id

#: stable integer ids of the levels (part of every episode's seed)
LEVEL_IDS = {"1-3": 13, "3-5": 35}
#: random streams tried in one house before the slot moves to another house
STREAMS_PER_HOUSE = 2


@dataclass(frozen=True, order=True)
class EpisodeSlot:
    level: str
    index: int

    @property
    def key(self) -> str:
        return f"{self.level}/{self.index}"


def episode_slots(cfg: PixnavConfig) -> list[EpisodeSlot]:
    """Every slot of the run, level-major, in report order."""
    return [EpisodeSlot(level, k) for level in cfg.eval.levels for k in range(cfg.eval.episodes)]


def slot_house(cfg: PixnavConfig, slot: EpisodeSlot, attempt: int = 0) -> int:
    block = attempt // STREAMS_PER_HOUSE
    return derive_seed(cfg.eval.seed, LEVEL_IDS[slot.level], slot.index, block, 1) % cfg.eval.houses


def slot_seed(cfg: PixnavConfig, slot: EpisodeSlot, attempt: int = 0) -> int:
    return derive_seed(cfg.eval.seed, LEVEL_IDS[slot.level], slot.index, attempt, 2)


def sample_slot(cfg: PixnavConfig, slot: EpisodeSlot, worlds: WorldCache):
    """(world, EpisodeSpec, first Observation, attempts used) for a slot; spec None if every attempt failed."""
    lo, hi = LEVELS[slot.level]
    world = None
    for attempt in range(cfg.eval.sample_attempts):
        house_index = slot_house(cfg, slot, attempt)
        world = worlds.get(house_index)
        seed = slot_seed(cfg, slot, attempt)
        sampled = sample_episode(world, np.random.default_rng(seed), cfg, (lo, hi), split=cfg.eval.split,
                                 house_index=house_index, episode_seed=seed)
        if sampled is not None:
            spec, first = sampled
            return world, spec, first, attempt + 1
    return world, None, None, cfg.eval.sample_attempts


def export_pixelnav_episodes(cfg: PixnavConfig, path, worlds: WorldCache) -> int:
    """Sample the pixel-goal episode set of `cfg.eval` (no policy runs) and write it in habitat's PointNav
    layout: the goal position is the target's floor point; ``info`` holds the goal pixel, the 3-D goal point,
    the level and the camera, which a pixel-goal episode needs and PointNav has no field for."""
    episodes = []
    for slot in episode_slots(cfg):
        world, spec, _, _ = sample_slot(cfg, slot, worlds)
        if spec is None:
            continue
        floor = float(getattr(world.house, "floor_z_m", 0.0))
        goal = HabitatGoal(zup_to_yup(np.r_[spec.goal_target[:2], floor]))
        info = {"level": slot.level, "pixel_goal": list(spec.goal_pixel),
                "goal_point": zup_to_yup(np.r_[spec.goal_point[:2], floor + spec.goal_point[2]]).tolist(),
                "start_pitch_rad": spec.start.pitch, "camera": cfg.camera.model_dump(mode="json")}
        episodes.append(HabitatEpisode(f"{slot.level}_{slot.index}", scene_id(cfg, world.house),
                                       zup_to_yup(np.r_[spec.start.x, spec.start.y, floor]),
                                       quaternion_from_yaw(spec.start.yaw), None, [goal],
                                       geodesic_distance=spec.geodesic_m, info=info))
    write_episodes(path, episodes)
    return len(episodes)
