"""Dataset generation: attempts in a deterministic order, rendered in parallel, stored in order.

Attempt `i` (0, 1, 2, ...) is a pure function of the config and `i`: it belongs to house block
`i // gen.episodes_per_house` (whose house index is derived from the base seed and the block), and its
random stream is `derive_seed(gen.seed, i)`. An attempt yields an episode or a discard reason. Workers
render whole blocks (one house build per block; at the end of a run the last blocks are cut into smaller
tasks, so the run does not wait on one worker's whole block); the parent writes accepted episodes strictly in attempt
order until `gen.episodes` are stored. The dataset is therefore identical for any worker count, and a
resumed run continues at the attempt after the last committed episode (`meta/episode_index`), so it makes
exactly the dataset an uninterrupted run would have made.
"""

from __future__ import annotations

import os
import time
import warnings
from collections import Counter
from collections.abc import Callable, Iterator
from contextlib import nullcontext
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pixnav_cli.config import PixnavConfig
from pixnav_cli.data.episodes import Discard, derive_seed, rollout_expert, sample_episode
from pixnav_cli.data.location import store_location
from pixnav_cli.data.relabel import LearnerSource, rollout_learner
from pixnav_cli.data.store import EpisodeRecord, TrajectoryStore, creation_interrupted
from pixnav_cli.data.writer import TrajectoryWriter
from pixnav_cli.errors import ConfigError, StoreError, check_resume_force
from pixnav_cli.interrupts import DiskFullError, check_space, keeping, writing
from pixnav_cli.sim.scenes import load_scene, scene_record
from pixnav_cli.sim.world import World
from pixnav_cli.workers import check_executor, open_pool

#: config sections and keys that change what the generator makes (a resume must match them)
_IGNORED_GEN_KEYS = {"episodes", "workers", "flush_frames"}


def generation_fingerprint(cfg: PixnavConfig) -> dict:
    """The part of the config a dataset depends on (everything but the episode count and worker count)."""
    d = cfg.model_dump(mode="json")
    out = {k: d[k] for k in ("camera", "actions", "agent", "scene", "render")}
    out["gen"] = {k: v for k, v in d["gen"].items() if k not in _IGNORED_GEN_KEYS}
    if cfg.scene.source != "procedural":
        out["scenes"] = scene_record(cfg, cfg.scene.split)
    return out


def _diff_keys(a: dict, b: dict, prefix: str = "") -> list[str]:
    keys = []
    for k in sorted(set(a) | set(b)):
        va, vb = a.get(k), b.get(k)
        if isinstance(va, dict) and isinstance(vb, dict):
            keys += _diff_keys(va, vb, f"{prefix}{k}.")
        elif va != vb:
            keys.append(f"{prefix}{k} ({va!r} in the store, {vb!r} now)")
    return keys


#: measured: 12.8 frames per expert episode (12,000 episodes, 153,938 frames) and 8.0 kB per 160x120 frame on disk
FRAMES_PER_EPISODE = 12.8
BYTES_PER_PIXEL = 8000 / (160 * 120)


def store_bytes(cfg: PixnavConfig, episodes: int) -> int:
    """The disk a store of `episodes` more episodes takes, estimated (plus 10 % of slack for metadata)."""
    return int(1.1 * max(0, episodes) * FRAMES_PER_EPISODE * cfg.camera.width * cfg.camera.height * BYTES_PER_PIXEL)


def relabel_attrs(cfg: PixnavConfig, learner: LearnerSource | None) -> dict | None:
    """What a DAgger store records about its learner (None for expert data); a missing checkpoint is
    refused here, before any work."""
    if not cfg.gen.relabel_with:
        return None
    if learner is None:
        raise ConfigError("gen.relabel_with needs a learner source: pass learner=pixnav_cli.policy.dagger.CHECKPOINT_LEARNER "
                          "to generate() (the `pixnav gen --relabel-with` command does)")
    return {"checkpoint": str(cfg.gen.relabel_with), **learner.describe(cfg.gen.relabel_with), "beta": cfg.gen.relabel_beta}


def house_index_for_block(cfg: PixnavConfig, block: int) -> int:
    return derive_seed(cfg.gen.seed, block, 1) % cfg.gen.houses


@dataclass
class AttemptResult:
    index: int
    record: EpisodeRecord | None
    reason: str | None  # discard reason when record is None
    renders: int = 0


@dataclass
class GenStats:
    attempts: int = 0
    episodes: int = 0
    frames: int = 0
    discards: Counter = field(default_factory=Counter)
    renders: int = 0
    resumed_from: int = 0  # episodes the store held when this run started (0 for a new store)

    def to_dict(self) -> dict:
        return {
            "attempts": self.attempts,
            "episodes": self.episodes,
            "frames": self.frames,
            "discards": dict(self.discards),
            "renders": self.renders,
        }

    @classmethod
    def from_dict(cls, d: dict) -> GenStats:
        return cls(d.get("attempts", 0), d.get("episodes", 0), d.get("frames", 0), Counter(d.get("discards", {})), d.get("renders", 0))


# -- worker side -------------------------------------------------------------------------------------
_WORLD_CACHE: dict = {}


def _world_for(cfg: PixnavConfig, house_index: int):
    """One World per worker process, rebuilt only when the house changes."""
    key = (house_index, cfg.model_dump_json())
    if _WORLD_CACHE.get("key") != key:
        if _WORLD_CACHE.get("world") is not None:
            _WORLD_CACHE["world"].close()
        house = load_scene(cfg, cfg.scene.split, house_index)
        _WORLD_CACHE["world"] = World(house, cfg)
        _WORLD_CACHE["key"] = key
    return _WORLD_CACHE["world"]


def _learner(source: LearnerSource, checkpoint: str):
    """One learner per worker process for DAgger relabelling, loaded on first use."""
    if _WORLD_CACHE.get("learner_key") != checkpoint:
        _WORLD_CACHE["learner"] = source.load(checkpoint)
        _WORLD_CACHE["learner_key"] = checkpoint
    return _WORLD_CACHE["learner"]


class _CountingWorld:
    """Counts renders so the bench can compare useful frames with all frames rendered."""

    def __init__(self, world) -> None:
        self._w = world
        self.renders = 0

    def render(self, *a, **k):
        self.renders += 1
        return self._w.render(*a, **k)

    def __getattr__(self, name):
        return getattr(self._w, name)


def episode_camera(cfg: PixnavConfig, index: int):
    """Attempt `index`'s camera: `cfg.camera`, with height and FOV drawn from the `gen.*_range` settings.

    The draw has its own random stream (derived from (seed, index, 2)), so turning randomisation on or off
    leaves every other random choice of the attempt as it was."""
    g = cfg.gen
    if g.camera_height_range_m is None and g.camera_hfov_range_deg is None:
        return cfg.camera
    rng = np.random.default_rng(derive_seed(g.seed, index, 2))
    height = rng.uniform(*(g.camera_height_range_m or (cfg.camera.height_m,) * 2))
    hfov = rng.uniform(*(g.camera_hfov_range_deg or (cfg.camera.hfov_deg,) * 2))
    return cfg.camera.model_copy(update={"height_m": round(float(height), 3), "hfov_deg": round(float(hfov), 2)})


def run_attempt(cfg: PixnavConfig, index: int, learner: LearnerSource | None = None) -> AttemptResult:
    """Attempt `index`: sample an episode in its block's house and roll out the expert (with
    `gen.relabel_with`: the learner drives and the expert labels)."""
    block = index // cfg.gen.episodes_per_house
    house_index = house_index_for_block(cfg, block)
    camera = episode_camera(cfg, index)
    base = _world_for(cfg, house_index)
    if base.cfg.camera != camera:
        base.set_camera(camera)
    cfg = cfg if camera == cfg.camera else cfg.model_copy(update={"camera": camera})
    world = _CountingWorld(base)
    episode_seed = derive_seed(cfg.gen.seed, index)
    rng = np.random.default_rng(episode_seed)
    sampled = sample_episode(
        world,
        rng,
        cfg,
        (cfg.gen.min_geodesic_m, cfg.gen.max_geodesic_m),
        split=cfg.scene.split,
        house_index=house_index,
        episode_seed=episode_seed,
    )
    if sampled is None:
        return AttemptResult(index, None, "no_goal", world.renders)
    spec, first = sampled
    try:
        if cfg.gen.relabel_with:
            rng_mix = np.random.default_rng(derive_seed(cfg.gen.seed, index, 3))
            rec = rollout_learner(world, spec, cfg, _learner(learner, cfg.gen.relabel_with), rng_mix, cfg.gen.relabel_beta,
                                  first_obs=first, episode_index=index)
        else:
            rec = rollout_expert(world, spec, cfg, first_obs=first, episode_index=index)
    except Discard as d:
        return AttemptResult(index, None, d.reason, world.renders)
    rec.camera_height_m, rec.camera_hfov_deg = camera.height_m, camera.hfov_deg
    return AttemptResult(index, rec, None, world.renders)


def _run_block(args: tuple[str, int, int, LearnerSource | None]) -> list[AttemptResult]:
    cfg_json, start, stop, learner = args
    cfg = PixnavConfig.model_validate_json(cfg_json)
    return [run_attempt(cfg, i, learner) for i in range(start, stop)]


# -- parent side -------------------------------------------------------------------------------------
#: at the end of a run a block is cut into tasks of at least this many attempts (each task of a house that
#: its worker does not hold builds it: about 0.1 s)
MIN_TASK_ATTEMPTS = 4


def _blocks(cfg: PixnavConfig, first_attempt: int) -> Iterator[tuple[int, int]]:
    per = cfg.gen.episodes_per_house
    start = first_attempt
    while True:
        stop = (start // per + 1) * per
        yield start, stop
        start = stop


def _ordered_results(cfg: PixnavConfig, first_attempt: int, workers: int, wanted: Callable[[], int] | None = None,
                     learner: LearnerSource | None = None, ray_pool=None) -> Iterator[AttemptResult]:
    """Attempt results in attempt order; blocks run ahead in a bounded window of workers (or of Ray tasks
    on `ray_pool`, already joined). `wanted()` is how many episodes are still needed: blocks are not started
    beyond that many attempts in flight (an attempt yields at most one episode), so the end of a run
    computes no attempts it throws away."""
    blocks = _blocks(cfg, first_attempt)
    if workers <= 1 and ray_pool is None:  # in this process, one attempt at a time
        for start, stop in blocks:
            for i in range(start, stop):
                yield run_attempt(cfg, i, learner)
        return
    cfg_json = cfg.model_dump_json()
    with nullcontext(ray_pool) if ray_pool is not None else open_pool(cfg.executor, workers) as pool:
        parallel = cfg.gen.workers or pool.cpus  # on Ray, gen.workers: 0 means the cluster's CPUs
        ahead = 2 * parallel
        window: list[tuple[int, int]] = []  # (task id, attempts in it)
        rest: list[tuple[int, int]] = []  # the second part of a block cut at the end of a run

        def fill() -> None:
            while len(window) < ahead:
                needed = None if wanted is None else wanted() - sum(n for _, n in window)  # attempts not in flight
                if needed is not None and needed <= 0:
                    return
                start, stop = rest.pop() if rest else next(blocks)
                if needed is not None:
                    # the last attempts are shared out, so the run does not end on one worker's whole block
                    share = max(MIN_TASK_ATTEMPTS, -(-needed // parallel))
                    if stop - start > share:
                        rest.append((start + share, stop))
                        stop = start + share
                window.append((pool.submit(_run_block, (cfg_json, start, stop, learner)), stop - start))

        fill()
        while window:
            task, _ = window.pop(0)
            yield from pool.result(task)
            fill()


@dataclass
class GenProgress:
    episodes: int  # stored so far, a resumed store's included
    target: int
    frames: int
    discards: int
    elapsed_s: float  # of this run
    resumed_episodes: int = 0  # what the store held when this run started (rates count this run only)
    resumed_frames: int = 0


def generate(
    cfg: PixnavConfig,
    out: str | Path,
    *,
    resume: bool = False,
    force: bool = False,
    progress: Callable[[GenProgress], None] | None = None,
    learner: LearnerSource | None = None,
    warn: Callable[[str], None] | None = None,
) -> GenStats:
    """Generate `cfg.gen.episodes` expert episodes into the store at `out`, a directory or an s3:// URL
    (see module docstring). Before any work the disk must hold the store's estimated size (`--force`, and
    any `--resume`, only `warn`)."""
    loc = store_location(out)
    target = cfg.gen.episodes
    check_resume_force(resume, force)
    have = TrajectoryStore.open(loc).num_episodes if resume and loc.exists() and not creation_interrupted(loc) else 0
    check_space(out, store_bytes(cfg, target - have), f"{target - have:,} more episodes", force or resume, warn)
    relabel = relabel_attrs(cfg, learner)  # checks the checkpoint before any work starts
    check_executor(cfg.executor)
    # a Ray cluster is joined before the store is touched: a cluster that cannot be joined leaves nothing behind
    with open_pool(cfg.executor, 0) if cfg.executor.kind == "ray" else nullcontext() as ray_pool, \
            keeping(lambda: _resume_note(loc)):
        return _generate(cfg, loc, target, resume=resume, force=force, progress=progress, learner=learner,
                         relabel=relabel, ray_pool=ray_pool)


def _generate(cfg: PixnavConfig, loc, target: int, *, resume: bool, force: bool, progress, learner, relabel,
              ray_pool) -> GenStats:
    out = loc.path
    if resume and loc.exists() and not creation_interrupted(loc):
        store = TrajectoryStore.open(loc)
        stored = generation_fingerprint(store.config)
        now = generation_fingerprint(cfg)
        recorded = store.attrs.get("fingerprint", {}).get("scenes")
        if recorded is not None and recorded != now.get("scenes"):  # the scans as they were when the store began
            stored = {**stored, "scenes": recorded}
        if stored != now:
            diffs = "; ".join(_diff_keys(stored, now)[:4])
            raise StoreError(f"{out} was made with a different config ({diffs}): rerun with the same config, or --force to start over")
        if store.attrs.get("relabel") != relabel:
            raise StoreError(f"{out} was relabelled with another checkpoint ({store.attrs.get('relabel')}): resume it with that "
                             "one, or pass --force to start over")
        writer = TrajectoryWriter.resume(loc, flush_frames=cfg.gen.flush_frames)
        stats = GenStats.from_dict(writer.store.attrs.get("stats", {}))
        done = writer.store.num_episodes
        first = int(writer.store.meta("episode_index")[-1]) + 1 if done else 0
        # counts past the last committed episode belong to a batch that was lost: recount them
        stats.attempts, stats.episodes, stats.frames = first, done, writer.store.num_frames
        stats.discards = Counter(writer.store.attrs.get("stats", {}).get("discards_committed", {}))
        lost = (first - done) - sum(stats.discards.values())  # reasons not recorded before a crash
        if lost > 0:
            stats.discards["unrecorded"] += lost
        stats.resumed_from = done
    else:
        fresh = force or not loc.exists()
        try:
            with writing(f"the new store {out}", None, out):
                writer = TrajectoryWriter.create(loc, cfg, split=cfg.scene.split, overwrite=force, restart_interrupted=resume,
                                                 extra_attrs={"fingerprint": generation_fingerprint(cfg), "relabel": relabel},
                                                 flush_frames=cfg.gen.flush_frames)
        except DiskFullError:
            if fresh:  # nothing half-written: a store the disk could not even create is taken away again
                loc.clear()
            raise
        stats, first, done = GenStats(), 0, 0
    if progress is not None and done:  # a resumed store: the bar starts where it is, not at 0
        progress(GenProgress(done, target, stats.frames, sum(stats.discards.values()), 0.0, done, stats.frames))
    if done >= target:
        writer.close()
        return stats
    workers = cfg.gen.workers or (os.cpu_count() or 1)
    start_frames = stats.frames
    t0 = time.perf_counter()
    committed_discards = Counter(stats.discards)
    pending_discards = Counter()
    try:
        for res in _ordered_results(cfg, first, workers, wanted=lambda: target - stats.episodes, learner=learner,
                                    ray_pool=ray_pool):
            stats.attempts += 1
            stats.renders += res.renders
            if res.record is None:
                pending_discards[res.reason] += 1
            else:
                committed_discards += pending_discards
                pending_discards = Counter()
                writer.append(res.record)
                stats.episodes += 1
                stats.frames += res.record.length
                stats.discards = committed_discards + Counter()
                if writer.buffered == 0:  # just flushed: these counts describe exactly the committed episodes
                    _record_stats(writer, stats)
            if progress is not None:
                progress(GenProgress(stats.episodes, target, stats.frames, sum((committed_discards + pending_discards).values()),
                                     time.perf_counter() - t0, done, start_frames))
            if stats.episodes >= target:
                break
    finally:
        writer.close()
        _record_stats(writer, stats)
    return stats


def _resume_note(loc) -> str:
    """What an interruption keeps: the store's committed episodes (read again, as a resume will)."""
    out = loc.path
    try:
        with warnings.catch_warnings():  # a store cut short in its creation makes zarr warn about its members
            warnings.simplefilter("ignore")
            n = TrajectoryStore.open(loc).num_episodes
    except (StoreError, OSError):
        n = 0
    return (f"rerun the same command with --resume to continue ({n:,} episodes are committed in {out})" if n else
            f"rerun the same command with --resume to start again (no episode was committed in {out} yet)")


def _record_stats(writer: TrajectoryWriter, stats: GenStats) -> None:
    """Stats in attrs, counted through the last *committed* episode so a resume can continue them."""
    committed = writer.store.num_episodes
    if committed == 0:
        return
    d = stats.to_dict()
    d["discards_committed"] = d["discards"]
    d["episodes"] = committed
    d["frames"] = writer.store.num_frames
    writer.set_stats(d)
