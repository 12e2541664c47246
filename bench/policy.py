"""Policy benchmarks: parameter counts, runner step latency (cached vs full recompute), training
throughput per preset, and DataLoader throughput vs what training consumes.

    .venv/bin/python bench/policy.py [--threads 1] [--data STORE] [--quick]

Without --data it writes a temporary store of random-noise frames (the worst case for compression) whose
64-frame episodes fill whole chunks. Real expert episodes are about 13 frames, so reading one decodes a
whole 64-frame chunk (or two): pass --data on a generated store to see the real loader, and the frame
cache (`train.cache_frames`) that removes it. Numbers are printed, never asserted.

Model timings are CPU time of this process (`time.process_time`): with one torch thread that is the work
done, and it stays meaningful on a shared, overloaded machine where wall time is not. Wall time is printed
next to it. Loader throughput is wall time (the work happens in worker processes too).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from pixnav_cli.config import PixnavConfig, with_overrides
from pixnav_cli.config.policy import ModelConfig
from pixnav_cli.data.store import EpisodeRecord
from pixnav_cli.data.writer import TrajectoryWriter
from pixnav_cli.policy.dataset import EpisodeDataset, StepBatchSampler, collate_episodes
from pixnav_cli.policy.model import PixNavPolicy, PixNavSizes
from pixnav_cli.policy.runner import PolicyRunner
from pixnav_cli.policy.train import make_optimizer, train_step

H, W = 120, 160


def build(preset: str, **kw) -> PixNavPolicy:
    return PixNavPolicy(PixNavSizes.from_section(ModelConfig(preset=preset, **kw)))


def frames(t: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 255, (t, H, W, 3), dtype=np.uint8)


def bench_params() -> None:
    print("## parameters (all trainable parameters: both ResNet-18s, fusion, positions, decoder, heads)")
    for preset in ("paper", "small", "tiny"):
        m = build(preset)
        enc = sum(p.numel() for p in m.goal_encoder.parameters()) + sum(p.numel() for p in m.obs_encoder.parameters())
        dec = sum(p.numel() for p in m.blocks.parameters())
        d = m.cfg
        print(f"{preset:6s} {m.num_params() / 1e6:7.2f}M  (encoders {enc / 1e6:.2f}M, decoder {dec / 1e6:.2f}M; "
              f"width {d.resnet_width}, d_model {d.d_model}, {d.n_layer} layers, input {d.input_width}x{d.input_height})")
    print(f"paper vs 54.5M: {(build('paper').num_params() / 54.5e6 - 1) * 100:+.2f}%")


class Clock:
    """Wall and CPU seconds since construction."""

    def __init__(self):
        self.wall, self.cpu = time.perf_counter(), time.process_time()

    def read(self) -> tuple[float, float]:
        return time.perf_counter() - self.wall, time.process_time() - self.cpu


def bench_runner(preset: str, at=(1, 16, 64), repeats: int = 5) -> None:
    cfg = with_overrides(PixnavConfig(), **{"model.preset": preset})
    model = build(preset).eval()
    seq = frames(max(at), seed=1)
    runner = PolicyRunner(model, cfg)
    cached: dict[int, list[float]] = {t: [] for t in at}
    for _ in range(repeats):
        runner.reset(seq[0], (80.0, 60.0))
        for t in range(1, max(at) + 1):
            clock = Clock()
            runner.step(seq[t - 1])
            if t in cached:
                cached[t].append(clock.read())
    goal = torch.from_numpy(seq[:1])
    gp = torch.tensor([[80.0, 60.0]])
    full = {}
    with torch.inference_mode():
        for t in at:  # the public code's inference: the whole history through both encoders every step
            hist = torch.from_numpy(seq[:t])[None]
            times = []
            for _ in range(repeats):
                clock = Clock()
                model(goal, gp, hist)
                times.append(clock.read())
            full[t] = times
    print(f"## runner step latency, {preset} (median of {repeats}; CPU ms, wall ms in brackets)")
    print("   t          cached      full recompute   full/cached")
    med = {t: (np.median(cached[t], axis=0) * 1e3, np.median(full[t], axis=0) * 1e3) for t in at}
    for t in at:
        (cw, cc), (fw, fc) = med[t]
        print(f"{t:4d} {cc:7.2f} ({cw:6.1f}) {fc:9.2f} ({fw:7.1f}) {fc / cc:9.1f}x")
    print(f"cached t={max(at)} / t=1 (CPU): {med[max(at)][0][1] / med[1][0][1]:.2f}")


def synthetic_store(path: Path, episodes: int, length: int) -> Path:
    rng = np.random.default_rng(0)
    with TrajectoryWriter.create(path, PixnavConfig(), split="train") as w:
        for i in range(episodes):
            t = int(rng.integers(length // 2, length + 1))
            w.append(EpisodeRecord(
                rgb=rng.integers(0, 255, (t, H, W, 3), dtype=np.uint8),
                action=rng.integers(0, 6, t).astype(np.int8),
                track=rng.uniform(0, 100, (t, 2)).astype(np.float32),
                track_visible=rng.random(t) < 0.8,
                distance=np.arange(t - 1, -1, -1, dtype=np.int32),
                pose=np.zeros((t, 4), np.float32), collided=np.zeros(t, bool),
                goal_pixel=np.array([80, 60], np.float32), goal_point=np.zeros(3, np.float32),
                goal_target=np.zeros(2, np.float32), geodesic_m=1.0, scene_seed=0, episode_seed=i, episode_index=i,
            ))
    return path


def bench_train(preset: str, store: Path, batch: int, steps: int) -> float:
    """Training episodes/s (and frames/s) for a preset on `store`, data loaded in-process beforehand."""
    cfg = with_overrides(PixnavConfig(), **{"model.preset": preset, "train.batch_size": batch})
    model = build(preset).train()
    opt, sched = make_optimizer(model, cfg.train)
    ds = EpisodeDataset(store, cfg.model.max_steps)
    sampler = StepBatchSampler(len(ds), batch, 0, 0, steps + 1)
    batches = [collate_episodes([ds[i] for i in idx]) for idx in sampler]
    times, walls, n_frames = [], [], []
    for k, b in enumerate(batches):
        clock = Clock()
        train_step(model, b, opt, sched, cfg.train, W, H)
        if k:  # the first step warms up allocators
            wall, cpu = clock.read()
            times.append(cpu)
            walls.append(wall)
            n_frames.append(int(b["valid"].sum()))
    eps = batch * len(times) / sum(times)
    print(f"train {preset:6s} batch {batch:2d}: {np.mean(times):6.3f} CPU s/step ({np.mean(walls):.3f} wall), "
          f"{eps:6.1f} episodes/s, {sum(n_frames) / sum(times):7.1f} frames/s "
          f"(mean episode {np.mean(n_frames) / batch:.0f} steps)")
    return eps


def chunk_waste(store: Path, episodes: int = 200) -> float:
    """Frames decoded per frame used when an episode is read from the store: a read decodes every
    `data/rgb` chunk the episode touches (64 frames), while expert episodes are about 13 frames long."""
    from pixnav_cli.data.store import TrajectoryStore

    s = TrajectoryStore.open(store)
    chunk = s.root["data/rgb"].chunks[0]
    decoded = used = 0
    for i in range(min(episodes, s.num_episodes)):
        sl = s.episode_slice(i)
        decoded += (((sl.stop - 1) // chunk) - (sl.start // chunk) + 1) * chunk
        used += sl.stop - sl.start
    return decoded / max(1, used)


def bench_loader(store: Path, batch: int, workers: int, steps: int, cache: bool = False) -> float:
    from torch.utils.data import DataLoader

    t0 = time.perf_counter()
    ds = EpisodeDataset(store, 64, cache_size=(48, 64) if cache else None)  # tiny's input size
    if cache:
        print(f"   frame cache: {ds.lengths.sum()} frames loaded in {time.perf_counter() - t0:.1f} s")
    sampler = StepBatchSampler(len(ds), batch, 0, 0, steps)
    loader = DataLoader(ds, batch_sampler=sampler, collate_fn=collate_episodes, num_workers=workers,
                        prefetch_factor=4 if workers else None)
    it = iter(loader)
    next(it)  # worker start-up is not throughput
    t0 = time.perf_counter()
    n = sum(len(b["valid"]) for b in it)
    eps = n / (time.perf_counter() - t0)
    print(f"loader workers={workers}{' cached' if cache else ''}: {eps:7.1f} episodes/s")
    return eps


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--threads", type=int, default=1, help="torch threads (the machine is shared)")
    ap.add_argument("--data", type=Path, default=None, help="a store to read (default: a synthetic one)")
    ap.add_argument("--quick", action="store_true", help="skip the paper preset's runner and training timings")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    print(f"torch {torch.__version__}, {args.threads} thread(s)")
    bench_params()
    bench_runner("tiny")
    if not args.quick:
        bench_runner("paper")
    with tempfile.TemporaryDirectory() as tmp:
        store = args.data or synthetic_store(Path(tmp) / "bench.zarr", 48, 64)
        print("## training throughput (optimizer steps on real batches; loading excluded)")
        tiny_eps = bench_train("tiny", store, 8, 5)
        bench_train("small", store, 8, 3)
        if not args.quick:
            bench_train("paper", store, 2, 2)
        print("## loader throughput vs tiny training consumption (batch 8)")
        print(f"   chunk waste: {chunk_waste(store):.1f} frames decoded per frame used")
        for workers, cache in ((0, False), (1, False), (0, True)):
            eps = bench_loader(store, 8, workers, 12, cache)
            print(f"   loader / tiny training = {eps / tiny_eps:.2f}")


if __name__ == "__main__":
    main()
