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
