"""Batches for the training loop: DataLoaders over episode stores, and a background prefetch thread.

`train_and_val_loaders` builds what `train_policy` iterates; `make_loader` is shared with the learnability
ladder (`policy/ladder.py`), so both see batches made the same way.
"""

from __future__ import annotations

import os

from pixnav_cli.config import PixnavConfig
from pixnav_cli.errors import StoreError
from pixnav_cli.policy.dataset import (
    ConcatEpisodes,
    EpisodeDataset,
    SequentialBatches,
    StepBatchSampler,
    collate_episodes,
)
from pixnav_cli.policy.depth import depth_frames, depth_labels
from pixnav_cli.policy.model import PixNavSizes


def make_loader(dataset, sampler, tcfg, device: str, seed: int):
    """A DataLoader of collated episode batches in `sampler` order (its shuffling RNG seeded apart)."""
    import torch
    from torch.utils.data import DataLoader

    return DataLoader(
        dataset,
        batch_sampler=sampler,
        collate_fn=collate_episodes,
        num_workers=tcfg.num_workers,
        pin_memory=device == "cuda",
        persistent_workers=False,
        prefetch_factor=4 if tcfg.num_workers else None,
        generator=torch.Generator().manual_seed(seed),  # keeps the global RNG (dropout) untouched
    )


def use_prefetch(tcfg) -> bool:
    """train.prefetch: a background thread only helps when a core is free for it. Measured on the 2-core
    machine with 2 torch threads, the thread cut tiny training from 620 to 455 frames/s (four busy threads on
    two cores); with one torch thread it took `data_wait_frac` from 0.20 to 0.002-0.02."""
    import torch

    if tcfg.num_workers or tcfg.prefetch == "off":
        return False
    return tcfg.prefetch == "on" or torch.get_num_threads() < (os.cpu_count() or 1)


def prefetch(iterable, depth: int = 2):
    """Yield from `iterable`, computed `depth` items ahead in a background thread.

    With `train.num_workers=0` collating and augmenting the next batch then overlaps the current
    optimizer step (torch and numpy release the GIL for the heavy parts) instead of adding to it.
    Exceptions are re-raised in the caller; the thread stops when the caller stops iterating."""
    import queue
    import threading

    q: queue.Queue = queue.Queue(maxsize=depth)
    done, stop = object(), threading.Event()

    def work():
        try:
            for item in iterable:
                while not stop.is_set():
                    try:
                        q.put(item, timeout=0.1)
                        break
                    except queue.Full:
                        continue
                if stop.is_set():
                    return
            q.put(done)
        except BaseException as exc:  # handed to the consumer
            q.put(exc)

    thread = threading.Thread(target=work, daemon=True, name="pixnav-prefetch")
    thread.start()
    try:
        while (item := q.get()) is not done:
            if isinstance(item, BaseException):
                raise item
            yield item
    finally:
        stop.set()


def train_and_val_loaders(cfg: PixnavConfig, datas: list, val, start: int, dist, device: str, depth_cache=None,
                          log=None) -> tuple:
    """-> (train loader from step `start`, val dataset or None, val loader or None: rank 0 validates).
    With model.depth_head every dataset gets its depth labels, with model.depth_input its depth planes (each
    rendered once, kept in `depth_cache`)."""
    tcfg = cfg.train
    size = tuple(PixNavSizes.from_section(cfg.model).to_dict()[k] for k in ("input_height", "input_width"))
    cache = size if tcfg.cache_frames else None
    parts = [EpisodeDataset(p, cfg.model.max_steps, episodes=tcfg.episodes if i == 0 else None, cache_size=cache)
             for i, p in enumerate(datas)]
    for p in parts:
        _attach_depth(p, cfg, size, depth_cache, log)
    ds = parts[0] if len(parts) == 1 else ConcatEpisodes(parts)
    if len(ds) == 0:
        raise StoreError(f"{datas[0]} holds no episodes: generate some with `pixnav gen --out {datas[0]}`")
    sampler = StepBatchSampler(len(ds), tcfg.batch_size, tcfg.seed, start, tcfg.steps, dist.rank, dist.world)
    loader = make_loader(ds, sampler, tcfg, device, tcfg.seed)
    if not (val and dist.main):
        return loader, None, None
    vds = EpisodeDataset(val, cfg.model.max_steps, episodes=tcfg.val_episodes, cache_size=cache)
    _attach_depth(vds, cfg, size, depth_cache, log)
    return loader, vds, make_loader(vds, SequentialBatches(len(vds), tcfg.batch_size), tcfg, device, 0)


def _attach_depth(ds: EpisodeDataset, cfg: PixnavConfig, size: tuple[int, int], cache, log) -> None:
    """The rendered depth a model with model.depth_head or model.depth_input trains on (`policy.depth`); with
    model.runner.depth_estimator, the depth-input planes are that estimator's, run on the frames (`policy.monodepth`)."""
    planes = None
    if cfg.model.depth_input and cfg.model.runner.depth_estimator:
        from pixnav_cli.policy.monodepth import estimated_depth_frames

        planes = estimated_depth_frames(ds, cfg.model.runner.depth_estimator, size, cache, log)
    elif cfg.model.depth_input:
        planes = depth_frames(ds, size, cache, log)
    ds.attach_depth(depth_labels(ds, cache, log) if cfg.model.depth_head else None, planes)
