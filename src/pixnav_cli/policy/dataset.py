"""Episodes from a `TrajectoryStore` as training samples, and a deterministic step-indexed batch order.

Per-step labels (action, track, visibility, distance) of the whole store are small and read once into
memory; frames are read per episode as one contiguous `data/rgb` slice (one or two 64-frame chunks).
The batch order is a pure function of (seed, step), so `pixnav train --resume` sees exactly the batches
an uninterrupted run would have seen.

With `cache_size=(h, w)` every frame is decoded once, resized to the model's input size with the model's own
resize (`resize_frames`), and kept in RAM (h*w*3 bytes a frame; the goal frames stay at camera resolution,
because the goal mask is drawn there). Training then never waits for zstd decoding; the model sees exactly
the pixels it would see from full-size frames.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from pixnav_cli import odometry
from pixnav_cli.actions import START_ACTION, Action
from pixnav_cli.data.location import store_name
from pixnav_cli.data.relabel import executed_actions
from pixnav_cli.data.store import TrajectoryStore


class EpisodeDataset:
    """`ds[i]` -> dict of numpy arrays for episode i, cut to its first `max_steps` steps:
    goal_rgb (H,W,3) u8 (the first frame, camera resolution), rgb (T,H,W,3) u8 ((T,h,w,3) when cached),
    action (T,) i64, track (T,2) f32 normalised to [0,1], track_visible (T,) bool, distance (T,) f32 steps,
    goal_pixel (2,) f32 pixels, prev_action (T,) i64, wrong_stop (T,) bool (the last step of a DAgger episode the
    learner ended with a wrong Stop), odometry (T, odometry.FEATURES) f32 (the dead-reckoned goal
    before each step, from the first frame's goal pixel, the episode's camera and the executed actions)."""

    def __init__(self, path: str | Path, max_steps: int, episodes: int | None = None,
                 cache_size: tuple[int, int] | None = None):
        self.path = store_name(path)  # a directory, or an s3:// URL as given
        self.max_steps = max_steps
        store = TrajectoryStore.open(self.path)  # raises StoreError naming the fix
        self.config = store.config
        self.num_episodes = store.num_episodes if episodes is None else min(episodes, store.num_episodes)
        self.ends = store.episode_ends[: self.num_episodes].copy()
        self.starts = np.concatenate([[0], self.ends[:-1]]).astype(np.int64)
        n = int(self.ends[-1]) if self.num_episodes else 0
        rows = slice(0, n)  # reads raise StoreError on a missing or damaged chunk
        self.action = store.read("data/action", rows).astype(np.int64)
        self.track = store.read("data/track", rows).astype(np.float32)
        self.visible = store.read("data/track_visible", rows).astype(bool)
        self.distance = store.read("data/distance", rows).astype(np.float32)
        self.goal_pixel = store.read("meta/goal_pixel", slice(0, self.num_episodes)).astype(np.float32)
        # DAgger stores label states the learner visited: the executed actions are not the labels
        self.relabelled = bool(store.attrs.get("relabel"))
        self.pose = store.read("data/pose", rows).astype(np.float32)  # executed actions of DAgger stores; metric targets
        self.goal_target = store.read("meta/goal_target", slice(0, self.num_episodes)).astype(np.float32)
        self.collided = store.read("data/collided", rows).astype(bool)
        # a DAgger episode the learner ended with a wrong Stop: truncated before the store's step limit
        short = (self.ends - self.starts) < self.config.gen.max_steps
        self.wrong_stop = self.relabelled & store.meta("truncated")[: self.num_episodes].astype(bool) & short
        # (E, 2) camera height and FOV per episode (a version-1 store's come from its config)
        self.camera = np.stack([store.meta(k)[: self.num_episodes].astype(np.float64) for k in ("camera_height_m", "camera_hfov_deg")], 1)
        self.width, self.height = self.config.camera.width, self.config.camera.height
        self._store = None  # opened lazily in each worker process
        self.depth_log = None  # (frames ds[i] returns, *depth.LABEL_SIZE) f16 log-metres, with `attach_depth`
        self.depth_m = None  # (frames ds[i] returns, h, w) f16 metres, with `attach_depth`
        self._cache = None if cache_size is None else self._load_cache(store, cache_size)

    def _load_cache(self, store, size: tuple[int, int], block: int = 2048) -> dict:
        """All frames resized to `size` (N, h, w, 3) u8 and the goal frames (E, H, W, 3) u8, in RAM."""
        import torch

        from pixnav_cli.policy.model import resize_frames

        n = int(self.ends[-1]) if self.num_episodes else 0
        frames = np.empty((n, *size, 3), np.uint8)
        goals = np.empty((self.num_episodes, self.height, self.width, 3), np.uint8)
        firsts = self.starts
        for s in range(0, n, block):
            e = min(n, s + block)
            raw = store.read("data/rgb", slice(s, e))
            frames[s:e] = resize_frames(torch.from_numpy(raw), size).numpy()
            sel = np.flatnonzero((firsts >= s) & (firsts < e))
            goals[sel] = raw[firsts[sel] - s]
        return {"frames": frames, "goals": goals}

    def attach_depth(self, labels: np.ndarray | None = None, frames: np.ndarray | None = None) -> None:
        """Rendered depth for each episode's first max_steps frames, in order (`policy.depth`): `ds[i]` then
        carries depth_log (T, *LABEL_SIZE) f32, the depth head's labels, and depth_m (T, h, w) f32, the
        depth-input planes."""
        for x in (labels, frames):
            assert x is None or len(x) == int(self.lengths.sum()), "depth for another cut of the store"
        self.depth_log = labels if labels is not None else self.depth_log
        self.depth_m = frames if frames is not None else self.depth_m
        self._depth_start = np.concatenate([[0], np.cumsum(self.lengths)[:-1]]).astype(np.int64)

    def __getstate__(self):
        state = dict(self.__dict__)
        state["_store"] = None
        return state

    def __len__(self) -> int:
        return self.num_episodes

    @property
    def lengths(self) -> np.ndarray:
        return np.minimum(self.ends - self.starts, self.max_steps)

    def first_step_rows(self) -> np.ndarray:
        """Store rows of each episode's first `max_steps` frames: the frames `ds[i]` returns, in order."""
        if not self.num_episodes:
            return np.zeros(0, np.int64)
        return np.concatenate([np.arange(s, s + n) for s, n in zip(self.starts, self.lengths, strict=True)])

    def __getitem__(self, i: int) -> dict:
        s = int(self.starts[i])
        e = min(int(self.ends[i]), s + self.max_steps)
        scale = np.array([self.width - 1, self.height - 1], dtype=np.float32)
        if self._cache is not None:
            rgb, goal = self._cache["frames"][s:e], self._cache["goals"][i]
        else:
            if self._store is None:
                self._store = TrajectoryStore.open(self.path)
            rgb = self._store.read("data/rgb", slice(s, e))
            goal = rgb[0]
        done = self._executed(s, e)
        prev = np.concatenate([[START_ACTION], done[:-1]]).astype(np.int64)
        prev[prev < 0] = START_ACTION
        acts = self.config.actions
        odo = odometry.episode_features(self.goal_pixel[i], self.width, self.height, *self.camera[i], acts.forward_m,
                                        acts.turn_deg, done, self.collided[s:e])
        wrong = np.zeros(e - s, bool)  # the step whose label says "not here" after the learner's Stop
        wrong[-1] = bool(self.wrong_stop[i]) and e == int(self.ends[i]) and self.action[e - 1] != Action.STOP
        extra = {}
        for name in ("depth_log", "depth_m"):
            if getattr(self, name) is not None:
                d0 = int(self._depth_start[i])
                extra[name] = getattr(self, name)[d0:d0 + e - s].astype(np.float32)
        return extra | {
            "prev_action": prev,
            "odometry": odo,
            "goal_rgb": goal,
            "rgb": rgb,
            "action": self.action[s:e],
            "track": self.track[s:e] / scale,
            "track_visible": self.visible[s:e],
            "distance": self.distance[s:e],
            "goal_pixel": self.goal_pixel[i],
            "collided": self.collided[s:e],
            "wrong_stop": wrong,
            **goal_metrics(self.pose[s:e], self.goal_target[i]),
        }


    def _executed(self, s: int, e: int) -> np.ndarray:
        """(T,) the action executed at each step (-1 where it left no trace): the labels, unless relabelled."""
        if self.relabelled:
            return executed_actions(self.pose[s:e], self.collided[s:e])
        return self.action[s:e].copy()


def goal_metrics(pose: np.ndarray, goal_xy: np.ndarray) -> dict:
    """Simulator truth for the metric head (model.metric_heads): pose (T, 4) x, y, yaw, pitch and the goal's
    navigable target (2,) -> goal_range (T,) metres on the floor plane and goal_bearing (T, 2) the (sin, cos) of
    its bearing in the robot frame (left of straight ahead = positive, as odometry's)."""
    d = goal_xy[None, :].astype(np.float64) - pose[:, :2]
    bearing = np.arctan2(d[:, 1], d[:, 0]) - pose[:, 2]
    return {"goal_range": np.hypot(d[:, 0], d[:, 1]).astype(np.float32),
            "goal_bearing": np.stack([np.sin(bearing), np.cos(bearing)], 1).astype(np.float32)}


class ConcatEpisodes:
    """Several stores as one dataset (for example expert data plus DAgger rounds): episode i of the
    concatenation is episode i - offset of the store it falls in."""

    def __init__(self, parts: list[EpisodeDataset]):
        self.parts = parts
        self.offsets = np.cumsum([0] + [len(p) for p in parts])

    def __len__(self) -> int:
        return int(self.offsets[-1])

    @property
    def lengths(self) -> np.ndarray:
        return np.concatenate([p.lengths for p in self.parts])

    def __getitem__(self, i: int) -> dict:
        k = int(np.searchsorted(self.offsets, i, side="right") - 1)
        return self.parts[k][i - int(self.offsets[k])]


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
    prev = np.full((B, T), START_ACTION, np.int64)
    odo = np.zeros((B, T, odometry.FEATURES), np.float32)
    goal_range = np.zeros((B, T), np.float32)
    goal_bearing = np.zeros((B, T, 2), np.float32)
    collided = np.zeros((B, T), bool)
    wrong_stop = np.zeros((B, T), bool)
    for b, it in enumerate(items):
        t = len(it["action"])
        rgb[b, :t], action[b, :t], track[b, :t] = it["rgb"], it["action"], it["track"]
        visible[b, :t], distance[b, :t], valid[b, :t] = it["track_visible"], it["distance"], True
        prev[b, :t], odo[b, :t] = it["prev_action"], it["odometry"]
        goal_range[b, :t], goal_bearing[b, :t] = it["goal_range"], it["goal_bearing"]
        collided[b, :t], wrong_stop[b, :t] = it["collided"], it["wrong_stop"]
    batch = dict(rgb=rgb, action=action, track=track, track_visible=visible, distance=distance, valid=valid, prev_action=prev,
                 odometry=odo, goal_range=goal_range, goal_bearing=goal_bearing, collided=collided, wrong_stop=wrong_stop)
    for name, pad in (("depth_log", 0.0), ("depth_m", 1.0)):  # model.depth_head's labels, model.depth_input's planes
        if name in items[0]:
            depth = np.full((B, T, *items[0][name].shape[1:]), pad, np.float32)
            for b, it in enumerate(items):
                depth[b, :len(it[name])] = it[name]
            batch[name] = depth
    batch = {k: torch.from_numpy(v) for k, v in batch.items()}
    batch["goal_rgb"] = torch.from_numpy(np.stack([it["goal_rgb"] for it in items]))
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
