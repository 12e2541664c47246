"""What integrity costs when reading a store: episodes through `TrajectoryStore.read` (chunk presence
checks, crc32c verified by zarr) against plain zarr slicing of the same rows, in the same run.

    .venv/bin/python bench/store.py [--data STORE] [--episodes 300]

Without --data it writes a temporary store of random-noise frames (the worst case for compression) with
this version's codecs (blosc zstd + crc32c). CPU time of this process is reported (`time.process_time`),
so the ratio stays meaningful on a shared machine. Numbers are printed, never asserted.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from pixnav_cli.config import PixnavConfig
from pixnav_cli.data.store import DATA_FIELDS, EpisodeRecord, TrajectoryStore
from pixnav_cli.data.writer import TrajectoryWriter


def synthetic_store(path: Path, episodes: int, length: int = 13) -> Path:
    rng = np.random.default_rng(0)
    with TrajectoryWriter.create(path, PixnavConfig(), split="train") as w:
        for i in range(episodes):
            w.append(EpisodeRecord(
                rgb=rng.integers(0, 255, (length, 120, 160, 3), dtype=np.uint8),
                action=np.r_[np.ones(length - 1), 0].astype(np.int8), track=rng.uniform(0, 100, (length, 2)).astype(np.float32),
                track_visible=np.ones(length, bool), distance=np.arange(length - 1, -1, -1, dtype=np.int32),
                pose=rng.normal(size=(length, 4)).astype(np.float32), collided=np.zeros(length, bool),
                goal_pixel=np.array([80, 60], np.float32), goal_point=np.zeros(3, np.float32), goal_target=np.zeros(2, np.float32),
                geodesic_m=2.0, scene_seed=0, episode_seed=i, episode_index=i))
    return path


def time_reads(read, n: int, repeats: int = 3) -> float:
    """Best-of-`repeats` CPU seconds to read episodes 0..n-1 with `read(i)`."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.process_time()
        for i in range(n):
            read(i)
        best = min(best, time.process_time() - t0)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=None, help="a store to read (default: a synthetic one)")
    ap.add_argument("--episodes", type=int, default=300)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = args.data or synthetic_store(Path(tmp) / "s.zarr", args.episodes)
        store = TrajectoryStore.open(path)
        n = min(args.episodes, store.num_episodes)
        root = store.root
        ends = store.episode_ends

        def plain(i: int) -> None:
            s = int(ends[i - 1]) if i else 0
            for k in DATA_FIELDS:
                np.asarray(root[f"data/{k}"][s:int(ends[i])])

        def checked(i: int) -> None:
            sl = store.episode_slice(i)
            for k in DATA_FIELDS:
                store.read(f"data/{k}", sl)

        t_plain = time_reads(plain, n)
        t_checked = time_reads(checked, n)
        print(f"store: {path} ({n} episodes, checksums: {store.integrity.get('checksums', 'none')})")
        print(f"plain zarr slicing      : {n / t_plain:8.1f} episodes/CPU-s")
        print(f"TrajectoryStore.read    : {n / t_checked:8.1f} episodes/CPU-s")
        print(f"ratio checked / plain   : {t_plain / t_checked:.2f} (1.00 = free; the crc32c itself is in both)")


if __name__ == "__main__":
    main()
