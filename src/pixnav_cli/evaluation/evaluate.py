"""`evaluate`: run a policy on the evaluation episode set, in parallel, and build the results report.

Work is grouped by the house of each slot's first attempt (a worker rebuilds a house only when it moves
to another one);
every slot's episode and rollout depend only on the slot, so the rows are identical for any worker
count and any scheduling. The parent sorts rows back into report order (level-major, then index).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from itertools import groupby
from pathlib import Path

from pixnav_cli import __version__
from pixnav_cli.config import PixnavConfig
from pixnav_cli.evaluation.episodes import EpisodeSlot, WorldCache, episode_slots, sample_slot, slot_house
from pixnav_cli.evaluation.metrics import summarize
from pixnav_cli.evaluation.parallel import run_groups
from pixnav_cli.evaluation.protocol import EvalProtocol
from pixnav_cli.evaluation.rollout import EpisodeTrace, run_episode
from pixnav_cli.policy.registry import make_policy

REPORT_FORMAT = "pixnav-eval"
REPORT_VERSION = 1


@dataclass
class EvalProgress:
    done: int
    total: int
    successes: int
    elapsed_s: float


def video_slots(cfg: PixnavConfig, max_videos: int) -> set[EpisodeSlot]:
    """The first episodes of each level, `max_videos` in all (spread over the levels)."""
    levels = cfg.eval.levels
    per = -(-max_videos // len(levels)) if max_videos > 0 else 0
    picked = [EpisodeSlot(level, k) for k in range(min(per, cfg.eval.episodes)) for level in levels]
    return set(picked[:max_videos])


# -- worker side -------------------------------------------------------------------------------------
_STATE: dict = {}


def _state(cfg_json: str, policy_name: str):
    key = (cfg_json, policy_name)
    if _STATE.get("key") != key:
        if _STATE.get("worlds") is not None:
            _STATE["worlds"].close()
        cfg = PixnavConfig.model_validate_json(cfg_json)
        protocol = EvalProtocol.from_config(cfg)
        _STATE.update(key=key, cfg=cfg, protocol=protocol, worlds=WorldCache(cfg),
                      policy=make_policy(policy_name, cfg, protocol))
    return _STATE


def run_slot(state: dict, slot: EpisodeSlot, video_dir: Path | None = None) -> dict:
    """Sample and roll out one slot; returns its report row (and writes its video if asked)."""
    cfg, protocol, policy = state["cfg"], state["protocol"], state["policy"]
    world, spec, first, attempts = sample_slot(cfg, slot, state["worlds"])
    row = {"level": slot.level, "index": slot.index, "sample_attempts": attempts}
    if spec is None:
        return {**row, "sampled": False}
    trace = EpisodeTrace() if video_dir is not None else None
    result = run_episode(world, spec, first, policy, protocol, cfg, trace=trace)
    row.update(sampled=True, house_index=spec.house_index, geodesic_m=spec.geodesic_m, spec=spec.to_dict(), **result)
    if trace is not None:
        from pixnav_cli.evaluation.video import VIDEO_SUFFIX, write_episode_video

        path = Path(video_dir) / f"{slot.level}_{slot.index:04d}{VIDEO_SUFFIX}"
        write_episode_video(path, trace, world, spec, row, cfg)
        row["video"] = str(path)
    return row


def _run_group(args: tuple) -> list[dict]:
    cfg_json, policy_name, slots, video_dir, videos = args
    state = _state(cfg_json, policy_name)
    return [run_slot(state, s, video_dir if s in videos else None) for s in slots]


#: most episodes per task sent to a worker (smaller: smoother progress; larger: fewer house rebuilds)
CHUNK_EPISODES = 5


def _groups(cfg: PixnavConfig, slots: list[EpisodeSlot]) -> list[list[EpisodeSlot]]:
    """Slots grouped by the house of their first attempt, in chunks of at most CHUNK_EPISODES."""
    keyed = sorted(slots, key=lambda s: (slot_house(cfg, s, 0), s))
    chunks = []
    for _, group in groupby(keyed, key=lambda s: slot_house(cfg, s, 0)):
        group = list(group)
        chunks += [group[i : i + CHUNK_EPISODES] for i in range(0, len(group), CHUNK_EPISODES)]
    return chunks


def _run_all(cfg: PixnavConfig, policy_name: str, workers: int, video_dir: Path | None, videos: set,
             on_rows: Callable[[list[dict]], None]) -> None:
    cfg_json = cfg.model_dump_json()
    run_groups(_run_group, lambda g: (cfg_json, policy_name, g, video_dir, videos),
               _groups(cfg, episode_slots(cfg)), workers, on_rows, cfg.executor)


# -- parent side -------------------------------------------------------------------------------------
def evaluate(
    cfg: PixnavConfig,
    policy_name: str,
    *,
    video_dir: Path | None = None,
    max_videos: int | None = None,
    progress: Callable[[EvalProgress], None] | None = None,
) -> dict:
    """Evaluate `policy_name` (expert, random, heuristic or a checkpoint) with `cfg.eval`; returns the report."""
    protocol = EvalProtocol.from_config(cfg)
    policy_info = make_policy(policy_name, cfg, protocol).describe()  # fails early on a bad checkpoint
    workers = cfg.eval.workers or (os.cpu_count() or 1)
    if video_dir is not None:
        Path(video_dir).mkdir(parents=True, exist_ok=True)
    videos = video_slots(cfg, cfg.eval.max_videos if max_videos is None else max_videos) if video_dir else set()
    total = len(cfg.eval.levels) * cfg.eval.episodes
    rows: list[dict] = []
    t0 = time.perf_counter()

    def on_rows(new: list[dict]) -> None:
        rows.extend(new)
        if progress is not None:
            progress(EvalProgress(len(rows), total, sum(bool(r.get("success")) for r in rows), time.perf_counter() - t0))

    try:
        _run_all(cfg, policy_name, workers, Path(video_dir) if video_dir else None, videos, on_rows)
    finally:  # the in-process state of a one-worker run: close its pybullet client now
        if _STATE.get("worlds") is not None:
            _STATE["worlds"].close()
        _STATE.clear()
    rank = {level: i for i, level in enumerate(cfg.eval.levels)}
    rows.sort(key=lambda r: (rank[r["level"]], r["index"]))
    return build_report(cfg, protocol, policy_info, rows, elapsed_s=time.perf_counter() - t0, workers=workers)


def build_report(cfg: PixnavConfig, protocol: EvalProtocol, policy_info: dict, rows: list[dict], *,
                 elapsed_s: float, workers: int) -> dict:
    e = cfg.eval
    levels = {}
    for level in e.levels:
        mine = [r for r in rows if r["level"] == level and r.get("sampled")]
        summary = summarize(level, mine).to_dict()
        summary["unsampled"] = sum(1 for r in rows if r["level"] == level and not r.get("sampled"))
        levels[level] = summary
    return {
        "format": REPORT_FORMAT,
        "version": REPORT_VERSION,
        "pixnav_version": __version__,
        "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "policy": policy_info,
        "protocol": {
            **protocol.to_dict(),
            "split": e.split,
            "seed": e.seed,
            "episodes_per_level": e.episodes,
            "levels": list(e.levels),
            "houses": e.houses,
            "camera": cfg.camera.model_dump(mode="json"),
            "actions": cfg.actions.model_dump(mode="json"),
        },
        "levels": levels,
        "episodes": rows,
        "run": {"workers": workers, "executor": cfg.executor.kind, "elapsed_s": elapsed_s,
                "episodes_per_s": len(rows) / elapsed_s if elapsed_s > 0 else None},
        "config": cfg.model_dump(mode="json"),
    }


def write_report(report: dict, path: Path) -> Path:
    """Write a report as JSON atomically (temp file in the same folder, then rename)."""
    import json

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(finite_json(report), indent=1, allow_nan=False, default=_json_default))
    tmp.replace(path)
    return path


def finite_json(obj):
    """NaN and infinities become null (strict JSON)."""
    import math

    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: finite_json(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [finite_json(v) for v in obj]
    return obj


def _json_default(obj):
    import numpy as np

    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")
