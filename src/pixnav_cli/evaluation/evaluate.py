"""`evaluate`: run a policy on the evaluation episode set, in parallel, and build the results report.

The run is a `PixelGoalTask` on the episode harness (`evaluation.harness`): slots are grouped by the
house of their first attempt, and every slot's episode and rollout depend only on the slot, so the rows
are identical for any worker count and any scheduling. Rows come back in report order (level-major, then
index).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from pixnav_cli.config import PixnavConfig
from pixnav_cli.evaluation.episode_set import EpisodeSlot, episode_slots, sample_slot, slot_house
from pixnav_cli.evaluation.harness import (
    EpisodeTask,
    EvalProgress,
    WorldCache,
    evaluate_task,
    report_header,
    run_block,
)
from pixnav_cli.evaluation.metrics import summarize
from pixnav_cli.evaluation.protocol import EvalProtocol
from pixnav_cli.evaluation.rollout import EpisodeTrace, run_episode
from pixnav_cli.evaluation.video import VIDEO_SUFFIX, write_episode_video
from pixnav_cli.policy.registry import make_policy
from pixnav_cli.sim.scenes import scene_record

REPORT_FORMAT = "pixnav-eval"
REPORT_VERSION = 1


@dataclass(frozen=True)
class PixelGoalTask(EpisodeTask):
    """Pixel-goal episodes of `cfg.eval` run by one policy."""

    cfg_json: str
    policy_name: str
    chunk = 5

    def slots(self, cfg: PixnavConfig) -> list[EpisodeSlot]:
        return episode_slots(cfg)

    def house(self, cfg: PixnavConfig, slot: EpisodeSlot) -> int:
        return slot_house(cfg, slot, 0)

    def open(self, cfg: PixnavConfig) -> dict:
        protocol = EvalProtocol.from_config(cfg)
        return {"protocol": protocol, "worlds": WorldCache(cfg), "policy": make_policy(self.policy_name, cfg, protocol)}

    def run_slot(self, state: dict, slot: EpisodeSlot, video_dir: Path | None = None) -> dict:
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
            path = Path(video_dir) / f"{slot.level}_{slot.index:04d}{VIDEO_SUFFIX}"
            write_episode_video(path, trace, world, spec, row, cfg)
            row["video"] = str(path)
        return row

    def row_order(self, cfg: PixnavConfig) -> Callable[[dict], tuple]:
        rank = {level: i for i, level in enumerate(cfg.eval.levels)}
        return lambda r: (rank[r["level"]], r["index"])

    def describe(self, cfg: PixnavConfig) -> dict:
        return make_policy(self.policy_name, cfg, EvalProtocol.from_config(cfg)).describe()

    def workers(self, cfg: PixnavConfig) -> int:
        return cfg.eval.workers

    def video_slots(self, cfg: PixnavConfig, max_videos: int | None) -> set[EpisodeSlot]:
        """The first episodes of each level, `max_videos` in all (spread over the levels)."""
        max_videos = cfg.eval.max_videos if max_videos is None else max_videos
        levels = cfg.eval.levels
        per = -(-max_videos // len(levels)) if max_videos > 0 else 0
        picked = [EpisodeSlot(level, k) for k in range(min(per, cfg.eval.episodes)) for level in levels]
        return set(picked[:max_videos])

    def report(self, cfg: PixnavConfig, info: dict, rows: list[dict], *, elapsed_s: float, workers: int) -> dict:
        return build_report(cfg, EvalProtocol.from_config(cfg), info, rows, elapsed_s=elapsed_s, workers=workers)


def evaluate(cfg: PixnavConfig, policy_name: str, *, video_dir: Path | None = None, max_videos: int | None = None,
             progress: Callable[[EvalProgress], None] | None = None) -> dict:
    """Evaluate `policy_name` (expert, random, heuristic, heuristic-depth, heuristic-map or a checkpoint) with `cfg.eval`; returns the report."""
    task = PixelGoalTask(cfg.model_dump_json(), policy_name)
    return evaluate_task(task, cfg, video_dir=video_dir, max_videos=max_videos, progress=progress)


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
        **report_header(REPORT_FORMAT, REPORT_VERSION),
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
            "scenes": scene_record(cfg, e.split),
        },
        "levels": levels,
        "episodes": rows,
        "run": run_block(cfg, workers, len(rows), elapsed_s),
        "config": cfg.model_dump(mode="json"),
    }
