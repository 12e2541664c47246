"""Episodes from a `TrajectoryStore` as training samples, and a deterministic step-indexed batch order.

Per-step labels (action, track, visibility, distance) of the whole store are small and read once into
memory; frames are read per episode as one contiguous `data/rgb` slice (one or two 64-frame chunks).
The batch order is a pure function of (seed, step), so `pixnav train --resume` sees exactly the batches
an uninterrupted run would have seen.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from pixnav_cli.data.store import TrajectoryStore


class EpisodeDataset:
    """`ds[i]` -> dict of numpy arrays for episode i, cut to its first `max_steps` steps:
    rgb (T,H,W,3) u8, action (T,) i64, track (T,2) f32 normalised to [0,1], track_visible (T,) bool,
    distance (T,) f32 steps, goal_pixel (2,) f32 pixels. The goal image is rgb[0]."""

    def __init__(self, path: str | Path, max_steps: int, episodes: int | None = None):
        self.path = Path(path)
        self.max_steps = max_steps
        store = TrajectoryStore.open(self.path)  # raises StoreError naming the fix
        self.config = store.config
        self.num_episodes = store.num_episodes if episodes is None else min(episodes, store.num_episodes)
        self.ends = store.episode_ends[: self.num_episodes].copy()
        self.starts = np.concatenate([[0], self.ends[:-1]]).astype(np.int64)
        n = int(self.ends[-1]) if self.num_episodes else 0
        r = store.root
        self.action = np.asarray(r["data/action"][:n], dtype=np.int64)
        self.track = np.asarray(r["data/track"][:n], dtype=np.float32)
        self.visible = np.asarray(r["data/track_visible"][:n], dtype=bool)
        self.distance = np.asarray(r["data/distance"][:n], dtype=np.float32)
        self.goal_pixel = np.asarray(r["meta/goal_pixel"][: self.num_episodes], dtype=np.float32)
        self.width, self.height = self.config.camera.width, self.config.camera.height
        self._rgb = None  # opened lazily in each worker process

    def __getstate__(self):
        state = dict(self.__dict__)
        state["_rgb"] = None
        return state

    def __len__(self) -> int:
        return self.num_episodes

    @property
    def lengths(self) -> np.ndarray:
        return np.minimum(self.ends - self.starts, self.max_steps)

    def __getitem__(self, i: int) -> dict:
        if self._rgb is None:
            self._rgb = TrajectoryStore.open(self.path).root["data/rgb"]
        s = int(self.starts[i])
        e = min(int(self.ends[i]), s + self.max_steps)
        scale = np.array([self.width - 1, self.height - 1], dtype=np.float32)
        return {
            "rgb": np.asarray(self._rgb[s:e]),
            "action": self.action[s:e],
            "track": self.track[s:e] / scale,
            "track_visible": self.visible[s:e],
            "distance": self.distance[s:e],
            "goal_pixel": self.goal_pixel[i],
        }


def collate_episodes(items: list[dict]) -> dict:
    """Pad episodes to the longest in the batch (right padding) -> torch tensors plus `valid` (B,T) bool."""
    import torch

    B, T = len(items), max(len(it["action"]) for it in items)
    H, W = items[0]["rgb"].shape[1:3]
    rgb = np.zeros((B, T, H, W, 3), np.uint8)
    action = np.zeros((B, T), np.int64)
    track = np.zeros((B, T, 2), np.float32)
    visible = np.zeros((B, T), bool)
    distance = np.zeros((B, T), np.float32)
    valid = np.zeros((B, T), bool)
    for b, it in enumerate(items):
        t = len(it["action"])
        rgb[b, :t], action[b, :t], track[b, :t] = it["rgb"], it["action"], it["track"]
        visible[b, :t], distance[b, :t], valid[b, :t] = it["track_visible"], it["distance"], True
    batch = dict(rgb=rgb, action=action, track=track, track_visible=visible, distance=distance, valid=valid)
    batch = {k: torch.from_numpy(v) for k, v in batch.items()}
    batch["goal_rgb"] = batch["rgb"][:, 0].clone()
    batch["goal_pixel"] = torch.from_numpy(np.stack([it["goal_pixel"] for it in items]))
    return batch


class StepBatchSampler:
    """Batches of episode indices for steps start..end-1: step s takes slice s of a per-epoch permutation
    seeded by (seed, epoch); under DDP each rank takes its own slice of a world-size-times larger batch."""

    def __init__(self, n: int, batch_size: int, seed: int, start: int, end: int, rank: int = 0, world: int = 1):
        self.n, self.batch_size, self.seed = n, batch_size, seed
        self.start, self.end, self.rank, self.world = start, end, rank, world
        self.global_batch = max(1, min(batch_size * world, n))
        self.per_epoch = max(1, n // self.global_batch)

    def indices(self, step: int) -> list[int]:
        epoch, pos = divmod(step, self.per_epoch)
        perm = np.random.default_rng([self.seed, epoch]).permutation(self.n)
        batch = perm[pos * self.global_batch : (pos + 1) * self.global_batch]
        per_rank = max(1, len(batch) // self.world)
        return batch[self.rank * per_rank : (self.rank + 1) * per_rank].tolist()

    def __iter__(self):
        for step in range(self.start, self.end):
            yield self.indices(step)

    def __len__(self) -> int:
        return max(0, self.end - self.start)


class SequentialBatches:
    """Batches 0..n-1 in order (validation)."""

    def __init__(self, n: int, batch_size: int):
        self.n, self.batch_size = n, batch_size

    def __iter__(self):
        for s in range(0, self.n, self.batch_size):
            yield list(range(s, min(self.n, s + self.batch_size)))

    def __len__(self) -> int:
        return math.ceil(self.n / self.batch_size)
