"""Synthetic trajectory stores with a learnable rule, for policy tests (no simulator needed).

Each frame is dim noise with a bright square at the goal's track pixel. The expert turns toward the
square (TurnLeft if it is in the left third, TurnRight in the right third), otherwise moves ahead; the
square grows as the goal gets closer and the last step is Stop. Labels are consistent with the frames.
"""

from __future__ import annotations

import numpy as np

from pixnav_cli.config import PixnavConfig
from pixnav_cli.data.store import EpisodeRecord
from pixnav_cli.data.writer import TrajectoryWriter


def synthetic_episode(rng: np.random.Generator, width: int = 160, height: int = 120, min_len: int = 4, max_len: int = 12):
    t_len = int(rng.integers(min_len, max_len + 1))
    x, y = float(rng.uniform(10, width - 10)), float(rng.uniform(20, height - 20))
    frames, actions, tracks = [], [], []
    for t in range(t_len):
        remaining = t_len - 1 - t
        half = 3 + 2 * (max_len - remaining) // 3
        img = rng.integers(0, 40, (height, width, 3), dtype=np.uint8)
        xi, yi = int(round(x)), int(round(y))
        img[max(0, yi - half) : yi + half + 1, max(0, xi - half) : xi + half + 1] = (240, 200, 40)
        frames.append(img)
        tracks.append((x, y))
        if remaining == 0:
            a = 0
        elif x < width / 3:
            a = 2
        elif x > 2 * width / 3:
            a = 3
        else:
            a = 1
        actions.append(a)
        x = float(np.clip(x + {2: 30.0, 3: -30.0}.get(a, 0.0), 5, width - 6))
    record = EpisodeRecord(
        rgb=np.stack(frames),
        action=np.asarray(actions, np.int8),
        track=np.asarray(tracks, np.float32),
        track_visible=np.ones(t_len, bool),
        distance=np.arange(t_len - 1, -1, -1, dtype=np.int32),
        pose=np.zeros((t_len, 4), np.float32),
        collided=np.zeros(t_len, bool),
        goal_pixel=np.asarray(tracks[0], np.float32),
        goal_point=np.zeros(3, np.float32),
        goal_target=np.array([0.25 * t_len, 0.5], np.float32),  # metric-head targets that are not all zero
        geodesic_m=1.0,
        scene_seed=0,
        episode_seed=int(rng.integers(1 << 30)),
        episode_index=0,
    )
    return record


def make_store(path, episodes: int, seed: int = 0, cfg: PixnavConfig | None = None, **kw):
    cfg = cfg or PixnavConfig()
    rng = np.random.default_rng(seed)
    with TrajectoryWriter.create(path, cfg, split="train") as w:
        for i in range(episodes):
            rec = synthetic_episode(rng, cfg.camera.width, cfg.camera.height, **kw)
            rec.episode_index = i
            w.append(rec)
    return path
