"""`evaluate_planner`: score the cluster stage's room localization and room clustering against the house.

The paper asked people whether the LLM knew which room the robot was in (68.4 %) and how many rooms of
which type were around it (47.1 %). Here the house is the ground truth. For N panoramas (random
navigable poses and headings in houses of `objectnav.split`, deterministic from the seed):

- truth: the robot's room is the room its position lies in; each view belongs to the room most of its
  floor pixels lie in (`planner.panorama.view_truth`'s rule); the rooms around are the distinct rooms
  the views show;
- localization: the type of the graph's `current_room` equals the robot's room type;
- clustering: the multiset of room types of the graph's rooms equals the true one (right number of
  rooms of each type), plus the pairwise view-grouping agreement (Rand index) and the error in the
  number of rooms;
- view types: each summarized view's room type against the truth (100 % by construction with `sim`
  perception; the VLM's accuracy with `vlm`).

Baselines (`objectnav.planner_baselines`): `geometric` groups adjacent views of the same room type
(`planner.planners.cluster_by_adjacency`, the `prior` planner's cluster stage; no model), `llm` asks the
LLM (`cluster` prompt). Both see the same summary from the configured perception.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from itertools import combinations
from pathlib import Path
from typing import Any

import numpy as np

from pixnav_cli.config import PixnavConfig
from pixnav_cli.data.episodes import derive_seed
from pixnav_cli.errors import LLMError
from pixnav_cli.evaluation.harness import EpisodeTask, EvalProgress, evaluate_task, report_header
from pixnav_cli.evaluation.metrics import wilson_interval
from pixnav_cli.objectnav.goals import HouseCache
from pixnav_cli.planner.panorama import capture_panorama
from pixnav_cli.planner.perception import perceive, resolve_perception, summarize
from pixnav_cli.planner.pipeline import build_session
from pixnav_cli.planner.planners import LLMPlanner, PriorPlanner
from pixnav_cli.planner.priors import canonical_room
from pixnav_cli.sim.camera import AgentPose
from pixnav_cli.sim.floor import floor_points

REPORT_FORMAT = "pixnav-planner-eval"
REPORT_VERSION = 1
PLANNER_STREAM = 808


def panorama_pose(cfg: PixnavConfig, k: int) -> tuple[int, int]:
    """(house index, random seed) of panorama k."""
    o = cfg.objectnav
    return derive_seed(o.seed, PLANNER_STREAM, k, 1) % o.houses, derive_seed(o.seed, PLANNER_STREAM, k, 2)


def view_room_ids(house, panorama, camera) -> list[int]:
    """Per view, the id of the room most of its floor pixels lie in (the robot's room without floor)."""
    x, y, yaw0 = panorama.pose
    here = house.room_at(x, y) or house.rooms[0]
    out = []
    for v in panorama.views:
        if v.floor is None or not v.floor.any():
            out.append(here.id)
            continue
        yaw = yaw0 + math.radians(v.angle_deg)
        _, forward, right = floor_points(v.depth, camera, 0.0)
        f, r = forward[v.floor], right[v.floor]
        wx = x + f * math.cos(yaw) + r * math.sin(yaw)
        wy = y + f * math.sin(yaw) - r * math.cos(yaw)
        votes = Counter()
        for room in house.rooms:
            votes[room.id] = int(np.count_nonzero((wx >= room.x0) & (wx <= room.x1) & (wy >= room.y0) & (wy <= room.y1)))
        out.append(votes.most_common(1)[0][0] if votes and max(votes.values()) > 0 else here.id)
    return out


def score_graph(graph, truth_room: str, view_rooms: list[int], room_types: dict[int, str]) -> dict:
    """Localization, clustering and grouping scores of one predicted RoomGraph against the truth."""
    current = next((r for r in graph.rooms if r.id == graph.current_room), None)
    located = current is not None and canonical_room(current.room_type) == truth_room
    true_counts = Counter(room_types[i] for i in set(view_rooms))
    pred_counts = Counter(canonical_room(r.room_type) for r in graph.rooms)
    pred_of = {}
    for r in graph.rooms:
        for v in r.view_ids:
            pred_of[v] = r.id
    pairs = list(combinations(range(len(view_rooms)), 2))
    agree = sum((view_rooms[i] == view_rooms[j]) == (pred_of.get(i, -1) == pred_of.get(j, -2)) for i, j in pairs)
    return {
        "localized": bool(located),
        "predicted_room": current.room_type if current else None,
        "clustered": pred_counts == true_counts,
        "true_rooms": dict(sorted(true_counts.items())),
        "predicted_rooms": dict(sorted(pred_counts.items())),
        "room_count_error": sum(pred_counts.values()) - sum(true_counts.values()),
        "rand_index": agree / len(pairs) if pairs else 1.0,
    }


def _cluster(name: str, summary, pcfg, session):
    if name == "geometric":  # the prior planner's cluster stage: runs of adjacent views of one room type
        return PriorPlanner(pcfg, session).cluster(summary)
    return LLMPlanner(pcfg, session).cluster(summary)


def _score_baseline(name: str, summary, pcfg, session, truth_room: str, view_rooms: list[int],
                    types: dict[int, str]) -> dict:
    """One baseline's cluster stage on one summary, scored, with its model calls, tokens and latency."""
    since = len(session.exchanges)
    try:
        graph = _cluster(name, summary, pcfg, session)
        scored = score_graph(graph, truth_room, view_rooms, types)
    except LLMError as exc:
        scored = {"localized": False, "clustered": False, "rand_index": 0.0, "room_count_error": None,
                  "error": str(exc)}
    new = session.exchanges[since:]
    scored.update(calls=len(new), tokens=sum(e.reply.prompt_tokens + e.reply.completion_tokens
                                             for e in new if not e.reply.cached),
                  latency_s=round(sum(e.reply.latency_s for e in new if not e.reply.cached), 4))
    return scored


def _planner_config(cfg: PixnavConfig, baselines: tuple[str, ...]):
    return cfg.planner.model_copy(update={"type": "llm" if "llm" in baselines else "prior"})


@dataclass(frozen=True)
class PlannerScoreTask(EpisodeTask):
    """Panoramas of `objectnav.planner_panoramas`, each scored by every baseline's cluster stage. It runs in
    one process: the panoramas share one planner session (its reply cache), built at the first."""

    cfg_json: str
    baselines: tuple[str, ...]
    transport: Any = None

    def slots(self, cfg: PixnavConfig) -> list[int]:
        return list(range(cfg.objectnav.planner_panoramas))

    def house(self, cfg: PixnavConfig, k: int) -> int:
        return panorama_pose(cfg, k)[0]

    def open(self, cfg: PixnavConfig) -> dict:
        return {"worlds": HouseCache(cfg), "pcfg": _planner_config(cfg, self.baselines), "session": None}

    def run_slot(self, state: dict, k: int, video_dir: Path | None = None) -> dict:
        """Capture panorama k, perceive and summarize it, and score each baseline on the summary."""
        cfg, pcfg = state["cfg"], state["pcfg"]
        house_index, seed = panorama_pose(cfg, k)
        world = state["worlds"].get(house_index)
        rng = np.random.default_rng(seed)
        xy = world.navgrid.sample(rng)
        world.reset(AgentPose(float(xy[0]), float(xy[1]), float(rng.uniform(-math.pi, math.pi)), 0.0))
        pano = capture_panorama(world, cfg.planner.num_views, cfg.planner.view_spacing_deg)
        if state["session"] is None:
            state["session"] = build_session(pcfg, pano, transport=self.transport)
        session = state["session"]
        house = world.house
        here = house.room_at(float(xy[0]), float(xy[1])) or house.rooms[0]
        view_rooms = view_room_ids(house, pano, cfg.camera)
        types = {r.id: canonical_room(r.type) for r in house.rooms}
        since = len(session.exchanges)
        summary = summarize(perceive(pano, pcfg, session), pano, pcfg, session)
        view_ok = [canonical_room(v.room_type) == types[view_rooms[v.id]] for v in summary.views]
        return {"index": k, "house_index": house_index, "pose": [float(xy[0]), float(xy[1]), pano.pose[2]],
                "robot_room": types[here.id], "view_rooms": view_rooms, "view_type_accuracy": float(np.mean(view_ok)),
                "perception_calls": len(session.exchanges) - since,
                "baselines": {name: _score_baseline(name, summary, pcfg, session, types[here.id], view_rooms, types)
                              for name in self.baselines}}

    def row_order(self, cfg: PixnavConfig) -> Callable[[dict], int]:
        return lambda r: r["index"]

    def executor(self, cfg: PixnavConfig) -> None:
        return None  # one process (the shared session), whatever executor.kind says

    def report(self, cfg: PixnavConfig, info: dict, rows: list[dict], *, elapsed_s: float, workers: int) -> dict:
        # the panoramas come from the simulator
        perception = resolve_perception(_planner_config(cfg, self.baselines), "sim") if rows else cfg.planner.perception
        return build_planner_report(cfg, list(self.baselines), rows, perception, elapsed_s)


def evaluate_planner(cfg: PixnavConfig, baselines: list[str] | None = None, *, transport=None,
                     progress: Callable[[EvalProgress], None] | None = None) -> dict:
    """Score each baseline's cluster stage on `objectnav.planner_panoramas` panoramas; returns the report."""
    task = PlannerScoreTask(cfg.model_dump_json(), tuple(dict.fromkeys(baselines or cfg.objectnav.planner_baselines)),
                            transport)
    return evaluate_task(task, cfg, progress=progress)


def _rate(flags: list[bool]) -> dict:
    k, m = sum(flags), len(flags)
    return {"rate": k / m if m else math.nan, "ci95": list(wilson_interval(k, m)), "n": m}


def build_planner_report(cfg: PixnavConfig, baselines: list[str], rows: list[dict], perception: str, elapsed_s: float) -> dict:
    summary = {}
    for name in baselines:
        scored = [r["baselines"][name] for r in rows]
        errors = [s["room_count_error"] for s in scored if s.get("room_count_error") is not None]
        summary[name] = {
            "localization": _rate([s["localized"] for s in scored]),
            "clustering": _rate([s["clustered"] for s in scored]),
            "rand_index": float(np.mean([s["rand_index"] for s in scored])) if scored else math.nan,
            "mean_abs_room_count_error": float(np.mean(np.abs(errors))) if errors else math.nan,
            "failed_calls": sum(1 for s in scored if "error" in s),
            "mean_calls": float(np.mean([s["calls"] for s in scored])) if scored else 0.0,
            "mean_tokens": float(np.mean([s["tokens"] for s in scored])) if scored else 0.0,
            "mean_latency_s": float(np.mean([s["latency_s"] for s in scored])) if scored else 0.0,
        }
    return {
        **report_header(REPORT_FORMAT, REPORT_VERSION),
        "protocol": {"split": cfg.objectnav.split, "seed": cfg.objectnav.seed, "panoramas": len(rows),
                     "houses": cfg.objectnav.houses, "perception": perception, "views": cfg.planner.num_views,
                     "view_spacing_deg": cfg.planner.view_spacing_deg},
        "view_type_accuracy": float(np.mean([r["view_type_accuracy"] for r in rows])) if rows else math.nan,
        "summary": summary,
        "panoramas": rows,
        "run": {"elapsed_s": elapsed_s},
        "config": cfg.model_dump(mode="json"),
    }
