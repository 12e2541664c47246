"""`evaluate_objectnav`: run the agent on the ObjectNav episode set, in parallel, and build the report.

The run is an `ObjectNavTask` on the episode harness (`evaluation.harness`). Every slot's episode and
rollout depend only on the slot (and the config), so rows are identical for any worker count. The
agent's behaviour does not depend on the protocol (only the judgement does), so each report scores the
same rollouts under both protocols: `summary` is the configured protocol's, and `protocols` holds both
(the success radius is the only difference).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pixnav_cli.config import PixnavConfig
from pixnav_cli.config.objectnav import PROTOCOL_SUCCESS_M
from pixnav_cli.evaluation.harness import EpisodeTask, EvalProgress, evaluate_task, report_header, run_block
from pixnav_cli.evaluation.metrics import bootstrap_interval, spl, summarize
from pixnav_cli.evaluation.video import VIDEO_SUFFIX
from pixnav_cli.objectnav.agent import ObjectNavAgent, planner_config
from pixnav_cli.objectnav.episodes_file import file_episodes, file_slot
from pixnav_cli.objectnav.goals import HouseCache, sample_slot, slot_house
from pixnav_cli.objectnav.replay import write_objectnav_video
from pixnav_cli.objectnav.rules import ObjectNavProtocol
from pixnav_cli.planner.pipeline import check_endpoints as check_planner_endpoints
from pixnav_cli.sim.scenes import scene_record

REPORT_FORMAT = "pixnav-objectnav-eval"
REPORT_VERSION = 1


@dataclass(frozen=True)
class ObjectNavTask(EpisodeTask):
    """The ObjectNav episodes of `cfg.objectnav` run by the agent (its planner and low-level policy)."""

    cfg_json: str
    policy_name: str

    def slots(self, cfg: PixnavConfig) -> list[int]:
        if cfg.objectnav.episodes_file:
            return list(range(min(cfg.objectnav.episodes, len(file_episodes(cfg)))))
        return list(range(cfg.objectnav.episodes))

    def house(self, cfg: PixnavConfig, k: int) -> int:
        if cfg.objectnav.episodes_file:
            return file_episodes(cfg)[k][0]
        return slot_house(cfg, k, 0)

    def open(self, cfg: PixnavConfig) -> dict:
        return {"worlds": HouseCache(cfg), "agent": ObjectNavAgent(cfg, self.policy_name)}

    def run_slot(self, state: dict, k: int, video_dir: Path | None = None) -> dict:
        """Sample and run episode slot k; returns its report row (and writes its video if asked)."""
        cfg, agent = state["cfg"], state["agent"]
        if cfg.objectnav.episodes_file:
            (world, episode, vp), attempts = file_slot(cfg, k, state["worlds"]), 1
        else:
            world, episode, vp, attempts = sample_slot(cfg, k, state["worlds"])
        row: dict = {"index": k, "sample_attempts": attempts}
        if episode is None:
            return {**row, "sampled": False}
        result, trace = agent.run(world, episode, vp, record_frames=video_dir is not None)
        row.update(sampled=True, target=episode.target, house_index=episode.house_index, geodesic_m=episode.geodesic_m,
                   episode=episode.to_dict(), **result)
        row["trace"] = trace.to_dict()
        if video_dir is not None:
            path = Path(video_dir) / f"objectnav_{k:04d}_{episode.target}{VIDEO_SUFFIX}"
            write_objectnav_video(path, trace, world, episode, vp, row, cfg)
            row["video"] = str(path)
        return row

    def row_order(self, cfg: PixnavConfig) -> Callable[[dict], int]:
        return lambda r: r["index"]

    def describe(self, cfg: PixnavConfig) -> dict:
        check_endpoints(cfg)
        return ObjectNavAgent(cfg, self.policy_name).describe()

    def workers(self, cfg: PixnavConfig) -> int:
        return cfg.objectnav.workers

    def video_slots(self, cfg: PixnavConfig, max_videos: int | None) -> set[int]:
        """The first `max_videos` slots."""
        n_videos = cfg.objectnav.max_videos if max_videos is None else max_videos
        return set(range(min(n_videos, cfg.objectnav.episodes)))

    def report(self, cfg: PixnavConfig, info: dict, rows: list[dict], *, elapsed_s: float, workers: int) -> dict:
        return build_report(cfg, info, rows, elapsed_s=elapsed_s, workers=workers)


def check_endpoints(cfg: PixnavConfig) -> None:
    """Fail before any episode when the run needs a model endpoint that is not configured (the agent's
    panoramas come from the simulator)."""
    check_planner_endpoints(planner_config(cfg), "sim")


def evaluate_objectnav(cfg: PixnavConfig, policy_name: str, *, video_dir: Path | None = None,
                       max_videos: int | None = None, progress: Callable[[EvalProgress], None] | None = None) -> dict:
    """Evaluate the agent (planner `cfg.objectnav.planner`, low-level `policy_name`); returns the report."""
    task = ObjectNavTask(cfg.model_dump_json(), policy_name)
    return evaluate_task(task, cfg, video_dir=video_dir, max_videos=max_videos, progress=progress)


def rejudge(row: dict, protocol: str) -> dict:
    """A row's success and SPL under another protocol (same rollout, other success radius)."""
    dtg = math.inf if row["dtg_m"] is None else float(row["dtg_m"])
    success = bool(row["stopped"]) and dtg < PROTOCOL_SUCCESS_M[protocol]
    return {**row, "success": success, "spl": spl(success, row["geodesic_m"], row["path_m"])}


def summarize_rows(name: str, rows: list[dict]) -> dict:
    """SR/SPL/DTG with intervals (evaluation.metrics), plus planner calls, tokens and latency."""
    s = summarize(name, rows).to_dict()
    if not rows:
        return s

    def mean(key: str) -> float:
        return float(np.mean([float(r[key]) for r in rows]))

    s.update(
        mean_plans=mean("plans"),
        mean_planner_calls=float(np.mean([float(r.get("planner_calls", r["plans"])) for r in rows])),
        mean_model_calls=mean("model_calls"),
        mean_prompt_tokens=mean("prompt_tokens"),
        mean_completion_tokens=mean("completion_tokens"),
        mean_model_latency_s=mean("model_latency_s"),
        mean_wall_s=mean("wall_s"),
        steps_ci95=list(bootstrap_interval([float(r["steps"]) for r in rows])),
        ends={e: sum(1 for r in rows if r["end"] == e) for e in sorted({r["end"] for r in rows})},
    )
    return s


def protocol_block(cfg: PixnavConfig, rows: list[dict], protocol: str) -> dict:
    judged = [rejudge(r, protocol) for r in rows]
    per_cat = {c: summarize_rows(c, [r for r in judged if r["target"] == c])
               for c in cfg.objectnav.targets if any(r["target"] == c for r in judged)}
    return {"success_distance_m": PROTOCOL_SUCCESS_M[protocol], "overall": summarize_rows("all", judged),
            "per_category": per_cat}


def build_report(cfg: PixnavConfig, agent_info: dict, rows: list[dict], *, elapsed_s: float, workers: int) -> dict:
    o = cfg.objectnav
    sampled = [r for r in rows if r.get("sampled")]
    protocols = {p: protocol_block(cfg, sampled, p) for p in PROTOCOL_SUCCESS_M}
    main = protocols[o.protocol]
    return {
        **report_header(REPORT_FORMAT, REPORT_VERSION),
        "agent": agent_info,
        "protocol": {**ObjectNavProtocol.from_config(cfg).to_dict(), "split": o.split, "seed": o.seed,
                     "episodes": o.episodes, "houses": o.houses, "targets": list(o.targets),
                     "planner_views": cfg.planner.num_views, "view_spacing_deg": cfg.planner.view_spacing_deg,
                     "camera": cfg.camera.model_dump(mode="json"), "actions": cfg.actions.model_dump(mode="json"),
                     "scenes": scene_record(cfg, o.split), "episodes_file": o.episodes_file,
                     "success_region": "the file's view_points (habitat)" if o.episodes_file else
                     f"navigable points within {o.viewpoint_radius_m} m of a target's footprint, in sight of it"},
        "summary": main["overall"],
        "per_category": main["per_category"],
        "protocols": protocols,
        "unsampled": sum(1 for r in rows if not r.get("sampled")),
        "episodes": rows,
        "run": run_block(cfg, workers, len(rows), elapsed_s),
        "config": cfg.model_dump(mode="json"),
    }
