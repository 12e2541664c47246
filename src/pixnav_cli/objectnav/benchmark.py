"""`evaluate_objectnav`: run the agent on the ObjectNav episode set, in parallel, and build the report.

Every slot's episode and rollout depend only on the slot (and the config), so rows are identical for any
worker count. The agent's behaviour does not depend on the protocol (only the judgement does), so each
report scores the same rollouts under both protocols: `summary` is the configured protocol's, and
`protocols` holds both (the success radius is the only difference).
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from itertools import groupby
from pathlib import Path

import numpy as np

from pixnav_cli import __version__
from pixnav_cli.config import PixnavConfig
from pixnav_cli.config.objectnav import PROTOCOL_SUCCESS_M
from pixnav_cli.evaluation.metrics import bootstrap_interval, spl, summarize
from pixnav_cli.evaluation.parallel import run_groups
from pixnav_cli.objectnav.episodes import HouseCache, sample_slot, slot_house
from pixnav_cli.objectnav.protocol import ObjectNavProtocol

REPORT_FORMAT = "pixnav-objectnav-eval"
REPORT_VERSION = 1


@dataclass
class ObjectNavProgress:
    done: int
    total: int
    successes: int
    elapsed_s: float


# -- worker side -------------------------------------------------------------------------------------
_STATE: dict = {}


def _state(cfg_json: str, policy_name: str) -> dict:
    key = (cfg_json, policy_name)
    if _STATE.get("key") != key:
        from pixnav_cli.objectnav.agent import ObjectNavAgent

        if _STATE.get("worlds") is not None:
            _STATE["worlds"].close()
        cfg = PixnavConfig.model_validate_json(cfg_json)
        _STATE.update(key=key, cfg=cfg, worlds=HouseCache(cfg), agent=ObjectNavAgent(cfg, policy_name))
    return _STATE


def run_slot(state: dict, k: int, video_dir: Path | None = None, keep_trace: bool = True) -> dict:
    """Sample and run episode slot k; returns its report row (and writes its video if asked)."""
    cfg, agent = state["cfg"], state["agent"]
    world, episode, vp, attempts = sample_slot(cfg, k, state["worlds"])
    row: dict = {"index": k, "sample_attempts": attempts}
    if episode is None:
        return {**row, "sampled": False}
    result, trace = agent.run(world, episode, vp, record_frames=video_dir is not None)
    row.update(sampled=True, target=episode.target, house_index=episode.house_index, geodesic_m=episode.geodesic_m,
               episode=episode.to_dict(), **result)
    if keep_trace:
        row["trace"] = trace.to_dict()
    if video_dir is not None:
        from pixnav_cli.evaluation.video import VIDEO_SUFFIX
        from pixnav_cli.objectnav.video import write_objectnav_video

        path = Path(video_dir) / f"objectnav_{k:04d}_{episode.target}{VIDEO_SUFFIX}"
        write_objectnav_video(path, trace, world, episode, vp, row, cfg)
        row["video"] = str(path)
    return row


def _run_group(args: tuple) -> list[dict]:
    cfg_json, policy_name, slots, video_dir, videos = args
    state = _state(cfg_json, policy_name)
    return [run_slot(state, k, video_dir if k in videos else None) for k in slots]


def _run_all(cfg: PixnavConfig, policy_name: str, workers: int, video_dir: Path | None, videos: set,
             on_rows: Callable[[list[dict]], None]) -> None:
    cfg_json = cfg.model_dump_json()
    slots = sorted(range(cfg.objectnav.episodes), key=lambda k: (slot_house(cfg, k, 0), k))
    groups = [list(g) for _, g in groupby(slots, key=lambda k: slot_house(cfg, k, 0))]
    run_groups(_run_group, lambda g: (cfg_json, policy_name, g, video_dir, videos), groups, workers, on_rows, cfg.executor)


# -- parent side -------------------------------------------------------------------------------------
def check_endpoints(cfg: PixnavConfig) -> None:
    """Fail before any episode when the run needs a model endpoint that is not configured (the agent's
    panoramas come from the simulator)."""
    from pixnav_cli.objectnav.agent import planner_config
    from pixnav_cli.planner.pipeline import check_endpoints as check_planner_endpoints

    check_planner_endpoints(planner_config(cfg), "sim")


def evaluate_objectnav(
    cfg: PixnavConfig,
    policy_name: str,
    *,
    video_dir: Path | None = None,
    max_videos: int | None = None,
    progress: Callable[[ObjectNavProgress], None] | None = None,
) -> dict:
    """Evaluate the agent (planner `cfg.objectnav.planner`, low-level `policy_name`); returns the report."""
    from pixnav_cli.objectnav.agent import ObjectNavAgent

    check_endpoints(cfg)
    agent_info = ObjectNavAgent(cfg, policy_name).describe()  # fails early on a bad checkpoint
    workers = cfg.objectnav.workers or (os.cpu_count() or 1)
    n_videos = cfg.objectnav.max_videos if max_videos is None else max_videos
    videos = set(range(min(n_videos, cfg.objectnav.episodes))) if video_dir is not None else set()
    if video_dir is not None:
        Path(video_dir).mkdir(parents=True, exist_ok=True)
    rows: list[dict] = []
    t0 = time.perf_counter()

    def on_rows(new: list[dict]) -> None:
        rows.extend(new)
        if progress is not None:
            progress(ObjectNavProgress(len(rows), cfg.objectnav.episodes, sum(bool(r.get("success")) for r in rows),
                                       time.perf_counter() - t0))

    _run_all(cfg, policy_name, workers, Path(video_dir) if video_dir else None, videos, on_rows)
    _STATE.clear()
    rows.sort(key=lambda r: r["index"])
    return build_report(cfg, agent_info, rows, elapsed_s=time.perf_counter() - t0, workers=workers)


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
        "format": REPORT_FORMAT,
        "version": REPORT_VERSION,
        "pixnav_version": __version__,
        "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "agent": agent_info,
        "protocol": {**ObjectNavProtocol.from_config(cfg).to_dict(), "split": o.split, "seed": o.seed,
                     "episodes": o.episodes, "houses": o.houses, "targets": list(o.targets),
                     "planner_views": cfg.planner.num_views, "view_spacing_deg": cfg.planner.view_spacing_deg,
                     "camera": cfg.camera.model_dump(mode="json"), "actions": cfg.actions.model_dump(mode="json")},
        "summary": main["overall"],
        "per_category": main["per_category"],
        "protocols": protocols,
        "unsampled": sum(1 for r in rows if not r.get("sampled")),
        "episodes": rows,
        "run": {"workers": workers, "executor": cfg.executor.kind, "elapsed_s": elapsed_s,
                "episodes_per_s": len(rows) / elapsed_s if elapsed_s > 0 else None},
        "config": cfg.model_dump(mode="json"),
    }
