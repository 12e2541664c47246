"""The hierarchical ObjectNav agent: panorama -> planner -> pixel goal -> low-level policy -> replan.

One cycle:
1. level the camera (LookUp/LookDown back to the configured pitch; each is an action);
2. capture a panorama by really turning: TurnLeft 30 deg per action, a view kept every
   `planner.view_spacing_deg` (6 views at 0, 60, ..., 300 deg cost 10 turns);
3. plan (perceive -> summarize -> cluster -> plan -> ground) with the memory of visited rooms;
4. turn the shorter way to the chosen view's heading (0-6 turns);
5. hand the pixel goal (in that view's frame) to the low-level policy (`expert`, `heuristic` or a PixNav
   checkpoint, from `policy.registry`) and let it act until it stops or `objectnav.policy_steps` end.
If the planner said the target is in sight and the policy stopped, the agent calls Stop (with
`objectnav.confirm_stop_fraction`, only once its current frame still shows the target; a rejected sighting
is remembered and not approached again); otherwise it replans. The policy's own Stop is not an environment action (as in the public PixNav benchmark). Every
action counts toward `objectnav.max_steps`, and every decision is written to the trace.

`random` is the exploration baseline: the same perception and the same rule of going to a target in
sight, but a uniformly random view's floor when the target is not in sight (no commonsense, no memory).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pixnav_cli.actions import Action
from pixnav_cli.config import PixnavConfig
from pixnav_cli.data.episodes import EpisodeSpec, derive_seed, goal_visibility
from pixnav_cli.errors import InputError, LLMError
from pixnav_cli.evaluation.metrics import path_length, spl
from pixnav_cli.objectnav.goals import ObjectNavEpisode, Viewpoints
from pixnav_cli.objectnav.rules import ObjectNavProtocol
from pixnav_cli.planner.panorama import capture_panorama, view_camera
from pixnav_cli.planner.pipeline import build_session, plan
from pixnav_cli.planner.types import Panorama, PlanMemory, VisitedRoom
from pixnav_cli.policy.interface import depth_kwargs, start_episode
from pixnav_cli.policy.registry import make_policy
from pixnav_cli.sim.camera import AgentPose
from pixnav_cli.sim.pixel_goals import MAX_GOAL_SNAP_M, pixel_goal

#: one letter per action in `AgentTrace.phases`
PHASES = {"level": "L", "panorama": "P", "face": "F", "policy": "N", "stop": "S"}


@dataclass
class AgentTrace:
    """Everything the agent did: one entry per action, one event per decision."""

    actions: list[int] = field(default_factory=list)
    phases: list[str] = field(default_factory=list)  # PHASES letter per action
    cycles: list[int] = field(default_factory=list)  # planning cycle per action
    collided: list[bool] = field(default_factory=list)
    xy: list[tuple[float, float]] = field(default_factory=list)  # positions, start included (len = actions + 1)
    yaw: list[float] = field(default_factory=list)  # headings, start included
    events: list[dict] = field(default_factory=list)
    # video only (record_frames=True): the frame seen before each action and the current goal's pixel in it
    frames: list[np.ndarray] = field(default_factory=list)
    goal_uv: list[tuple[float, float] | None] = field(default_factory=list)

    def to_dict(self) -> dict:
        return {"actions": "".join(str(a) for a in self.actions), "phases": "".join(self.phases),
                "cycles": list(self.cycles), "collided": [bool(c) for c in self.collided],
                "xy": [[round(x, 4), round(y, 4)] for x, y in self.xy], "events": self.events}


class StepLimit(Exception):
    """The episode ran out of actions."""


class EpisodeRunner:
    """One episode's world bookkeeping: every action goes through `act`, which enforces the step limit."""

    def __init__(self, world, protocol: ObjectNavProtocol, cfg: PixnavConfig, record_frames: bool):
        self.world, self.protocol, self.cfg = world, protocol, cfg
        self.record = record_frames
        self.trace = AgentTrace()
        p = world.pose
        self.trace.xy.append((p.x, p.y))
        self.trace.yaw.append(p.yaw)
        self.cycle = 0
        self.goal_point: np.ndarray | None = None
        self.goal_target: np.ndarray | None = None  # the navigable point the policy was sent toward
        self._obs = None

    @property
    def steps(self) -> int:
        return len(self.trace.actions)

    def observation(self, semantic: bool = False):
        """The current frame (rendered once per pose)."""
        if self._obs is None:
            self._obs = self.world.render(semantic=semantic)
        return self._obs

    def act(self, action: Action, phase: str) -> bool:
        """Take one action (raises StepLimit when none are left); returns whether it collided."""
        if self.steps >= self.protocol.max_steps:
            raise StepLimit()
        if self.record:
            obs = self.observation()
            self.trace.frames.append(obs.rgb)
            uv = None
            if self.goal_point is not None:
                g, vis = goal_visibility(self.goal_point, self.world.pose, obs.depth, self.cfg)
                uv = (float(g[0]), float(g[1])) if vis else None
            self.trace.goal_uv.append(uv)
        t = self.trace
        t.actions.append(int(action))
        t.phases.append(PHASES[phase])
        t.cycles.append(self.cycle)
        collided = False
        if action != Action.STOP:
            collided = bool(self.world.step(action).collided)
            self._obs = None
        t.collided.append(collided)
        p = self.world.pose
        t.xy.append((p.x, p.y))
        t.yaw.append(p.yaw)
        return collided


# -- the stages of one cycle -----------------------------------------------------------------------------
def level_camera(run: EpisodeRunner) -> int:
    """LookUp/LookDown until the pitch is back at camera.pitch_deg; returns the actions taken."""
    tilt = math.radians(run.cfg.actions.tilt_deg)
    want = math.radians(run.cfg.camera.pitch_deg)
    n = 0
    while abs(run.world.pose.pitch - want) > tilt / 2:
        run.act(Action.LOOK_UP if run.world.pose.pitch < want else Action.LOOK_DOWN, "level")
        n += 1
    return n


def turns_per_view(cfg: PixnavConfig) -> int:
    k = cfg.planner.view_spacing_deg / cfg.actions.turn_deg
    if abs(k - round(k)) > 1e-6 or round(k) < 1:
        raise InputError(f"planner.view_spacing_deg ({cfg.planner.view_spacing_deg:g}) must be a whole multiple of "
                         f"actions.turn_deg ({cfg.actions.turn_deg:g}) for a turning panorama: fix --set planner.view_spacing_deg")
    return int(round(k))


def turning_panorama(run: EpisodeRunner):
    """Turn left view by view, keeping `planner.num_views` views; the last view's heading is where it ends."""
    cfg = run.cfg
    per = turns_per_view(cfg)
    start = run.world.pose
    min_px = cfg.planner.grounding.min_pixels if cfg.planner.grounding.type == "sim" else 20
    views = []
    for k in range(cfg.planner.num_views):
        if k > 0:
            for _ in range(per):
                run.act(Action.TURN_LEFT, "panorama")
        view = capture_panorama(run.world, 1, cfg.planner.view_spacing_deg, min_px).views[0]
        views.append(view.model_copy(update={"angle_deg": k * cfg.planner.view_spacing_deg}))
    house = run.world.house
    return Panorama(views=views, source="sim", pose=[float(start.x), float(start.y), float(start.yaw)],
                    camera=view_camera(cfg.camera, start.pitch), meta={"split": house.split, "index": house.index, "seed": house.seed})


def face_view(run: EpisodeRunner, from_angle_deg: float, to_angle_deg: float) -> int:
    """Turn the shorter way from one panorama heading to another; returns the turns taken."""
    turn = run.cfg.actions.turn_deg
    delta = (to_angle_deg - from_angle_deg) % 360.0
    if delta <= 180.0:
        n, action = int(round(delta / turn)), Action.TURN_LEFT
    else:
        n, action = int(round((360.0 - delta) / turn)), Action.TURN_RIGHT
    for _ in range(n):
        run.act(action, "face")
    return n


def planner_config(cfg: PixnavConfig):
    """The planner config the agent plans with: `planner.*` with the type of `objectnav.planner` (the
    `random` planner runs with the `prior` planner's: its stages need no model beyond those)."""
    kind = "prior" if cfg.objectnav.planner == "random" else cfg.objectnav.planner
    return cfg.planner.model_copy(update={"type": kind})


def goal_from_pixel(view, pixel: tuple[int, int], pose: AgentPose, grid, cfg: PixnavConfig) -> tuple[np.ndarray, np.ndarray]:
    """The 3-D point under a pixel of a view (its depth) and the navigable point the expert walks to: the
    nearest within the generator's MAX_GOAL_SNAP_M, else the nearest anywhere, else where the agent stands."""
    point, target = pixel_goal((int(pixel[0]), int(pixel[1])), view.depth, pose, cfg.camera, grid, snap_m=MAX_GOAL_SNAP_M)
    if target is None:
        target = grid.nearest_navigable(point[:2])
    if target is None:
        target = np.array([pose.x, pose.y])
    return np.asarray(point, float), np.asarray(target, float)


def _reindex(result, remaining: list[int]):
    """A PlanResult on a sub-panorama with its view ids mapped back to the full panorama's."""
    if remaining == list(range(len(remaining))):
        return result
    m = dict(enumerate(remaining))
    summary = result.summary.model_copy(update={"views": [v.model_copy(update={"id": m[v.id]}) for v in result.summary.views]})
    graph = result.graph.model_copy(update={"rooms": [r.model_copy(update={"view_ids": [m[i] for i in r.view_ids]})
                                                      for r in result.graph.rooms]})
    return result.model_copy(update={
        "summary": summary, "graph": graph,
        "decision": result.decision.model_copy(update={"view_id": m[result.decision.view_id]}),
        "goal": result.goal.model_copy(update={"view_id": m[result.goal.view_id]}),
        "captions": [c.model_copy(update={"view_id": m[c.view_id]}) for c in result.captions],
        "scores": {m[k]: v for k, v in result.scores.items()} if result.scores else result.scores,
    })


def usage_delta(exchanges: list, since: int) -> dict:
    """Model calls, cached calls, tokens and latency of the exchanges after index `since`."""
    new = exchanges[since:]
    fresh = [e for e in new if not e.reply.cached]
    return {"calls": len(new), "cached": len(new) - len(fresh),
            "prompt_tokens": sum(e.reply.prompt_tokens for e in fresh),
            "completion_tokens": sum(e.reply.completion_tokens for e in fresh),
            "latency_s": round(sum(e.reply.latency_s for e in fresh), 4)}


# -- the agent ----------------------------------------------------------------------------------------------
class ObjectNavAgent:
    """Holds the low-level policy (built once) and runs episodes."""

    def __init__(self, cfg: PixnavConfig, policy_name: str, transport: Any = None):
        self.cfg = cfg
        self.protocol = ObjectNavProtocol.from_config(cfg)
        self.policy = make_policy(policy_name, cfg, self.protocol.policy_protocol(cfg))
        self.planner_name = cfg.objectnav.planner
        self.pcfg = planner_config(cfg)
        self.transport = transport

    def describe(self) -> dict:
        perception = self.cfg.planner.perception
        return {"planner": self.planner_name, "perception": "sim" if perception == "auto" else perception,
                "grounding": self.cfg.planner.grounding.type, "policy": self.policy.describe()}

    def _plan(self, target: str, panorama, memory, session, rng):
        return plan(target, panorama, self.pcfg, memory, session=session, planner=self.planner_name, rng=rng)

    def run(self, world, episode: ObjectNavEpisode, viewpoints: Viewpoints, record_frames: bool = False) -> tuple[dict, AgentTrace]:
        """Run one episode in `world` (holding the episode's house); returns (result row, trace)."""
        cfg = self.cfg
        world.reset(episode.start)
        run = EpisodeRunner(world, self.protocol, cfg, record_frames)
        memory = PlanMemory()
        rng = np.random.default_rng([episode.episode_seed, 11])
        session = None
        stopped, end, t0, plans = False, "step_limit", time.perf_counter(), 0
        visited = [np.array([episode.start.x, episode.start.y])]  # where the robot stood: panoramas, policy ends
        rejected: list[np.ndarray] = []  # the goal targets of sightings the stop check rejected
        try:
            while True:
                run.cycle += 1
                n = level_camera(run)
                if n:
                    run.trace.events.append({"kind": "level", "cycle": run.cycle, "step": run.steps, "actions": n})
                pose0 = world.pose
                visited.append(pose0.xy)
                panorama = turning_panorama(run)
                run.trace.events.append({"kind": "panorama", "cycle": run.cycle, "step": run.steps,
                                         "pose": [pose0.x, pose0.y, pose0.yaw], "views": len(panorama.views),
                                         "rooms_seen": [v.truth.room_type for v in panorama.views]})
                if session is None:
                    session = build_session(self.pcfg, panorama, transport=self.transport)
                memory.step = run.steps
                try:
                    result, view_index = self._plan_with_view_memory(run, episode, panorama, memory, session, rng, visited,
                                                                     rejected)
                except LLMError as exc:
                    run.trace.events.append({"kind": "planner_error", "cycle": run.cycle, "step": run.steps, "error": str(exc)})
                    end = "planner_error"
                    break
                plans += 1
                current = next(r for r in result.graph.rooms if r.id == result.graph.current_room)
                memory.visited_rooms.append(VisitedRoom(room_type=current.room_type, step=run.steps,
                                                        pose=[pose0.x, pose0.y, pose0.yaw]))
                goal = result.goal
                turns = face_view(run, panorama.views[-1].angle_deg, goal.angle_deg)
                run.trace.events.append({"kind": "face", "cycle": run.cycle, "step": run.steps, "turns": turns,
                                         "view_id": view_index})
                found = self._navigate(run, episode, panorama.views[view_index], goal, result.decision)
                visited.append(world.pose.xy)
                if found and not self._confirm_stop(run, episode.target):
                    rejected.append(np.asarray(run.goal_target, float))
                    found = False
                if found:
                    run.act(Action.STOP, "stop")
                    stopped, end = True, "stop"
                    run.trace.events.append({"kind": "stop", "cycle": run.cycle, "step": run.steps})
                    break
                if not result.decision.target_in_sight:
                    room = result.graph.room_of(goal.view_id)
                    memory.tried_goals.append(f"{goal.query} of the {room.room_type if room else 'room'} at heading "
                                              f"{goal.angle_deg:g} deg (step {run.steps})")
        except StepLimit:
            run.trace.events.append({"kind": "step_limit", "cycle": run.cycle, "step": run.steps})
        finally:
            if session is not None and hasattr(session, "close"):
                session.close()
        return self._row(run, episode, viewpoints, stopped, end, plans, session, time.perf_counter() - t0), run.trace

    def _plan_with_view_memory(self, run, episode, panorama, memory, session, rng, visited, rejected=()):
        """Plan; while the plan explores toward a place the robot already stood, or approaches a sighting the
        stop check rejected (within `objectnav.revisit_radius_m`), withhold that view and ask again. When
        every view is withheld, go to the tried goal farthest from where the robot has been. Returns
        (PlanResult, view index)."""
        world, radius = run.world, self.cfg.objectnav.revisit_radius_m
        pts = np.asarray(visited, float)
        remaining = list(range(len(panorama.views)))
        tried: list[tuple[Any, int, float]] = []  # (result, view index, distance to the nearest visited place)
        while True:
            sub = panorama if len(remaining) == len(panorama.views) else panorama.model_copy(
                update={"views": [panorama.views[i] for i in remaining]})
            since, tp = len(session.exchanges), time.perf_counter()
            result = self._plan(episode.target, sub, memory, session, rng)
            index = remaining[result.goal.view_id]
            result = _reindex(result, remaining)
            _, target = goal_from_pixel(panorama.views[index], result.goal.pixel, world.pose, world.navgrid, self.cfg)
            near = float(np.min(np.linalg.norm(pts - target, axis=1)))
            sighting = result.decision.target_in_sight
            refuted = sighting and any(float(np.linalg.norm(r - target)) < radius for r in rejected)
            event = self._plan_event(run, result, memory, session, since, time.perf_counter() - tp)
            withheld = [i for i in range(len(panorama.views)) if i not in remaining]
            event.update(view_index=index, goal_target=[round(float(v), 4) for v in target],
                         nearest_visited_m=round(near, 3), withheld=withheld)
            if withheld:  # the planner saw only the remaining views, numbered 0.. in order
                event["reason_view_ids"] = f"the reason numbers the remaining views {remaining} as 0..{len(remaining) - 1}"
            if refuted:
                event["withheld_because"] = "a sighting the stop check rejected lies there"
            run.trace.events.append(event)
            if (sighting and not refuted) or (not sighting and near >= radius):
                return result, index
            tried.append((result, index, near))
            remaining.remove(index)
            if not remaining:
                result, index, near = max(tried, key=lambda t: (t[2], -t[1]))
                run.trace.events.append({"kind": "view_memory_fallback", "cycle": run.cycle, "step": run.steps,
                                         "view_index": index, "nearest_visited_m": round(near, 3),
                                         "reason": "every view leads back to a visited place: the farthest one is taken"})
                return result, index

    def _plan_event(self, run, result, memory, session, since, wall_s) -> dict:
        d, g = result.decision, result.goal
        return {"kind": "plan", "cycle": run.cycle, "step": run.steps, "planner": result.planner,
                "current_room": next(r.room_type for r in result.graph.rooms if r.id == result.graph.current_room),
                "rooms": [{"id": r.id, "type": r.room_type, "views": r.view_ids} for r in result.graph.rooms],
                "views": [{"id": v.id, "room": v.room_type, "objects": v.objects} for v in result.summary.views],
                "memory": memory.model_dump(mode="json"),
                "decision": d.model_dump(mode="json"),
                "goal": {"view_id": g.view_id, "angle_deg": g.angle_deg, "pixel": list(g.pixel), "query": g.query,
                         "source": g.source, "backend": g.backend},
                "scores": {str(k): v for k, v in (result.scores or {}).items()},
                "usage": usage_delta(session.exchanges, since), "wall_s": round(wall_s, 4)}

    def _confirm_stop(self, run: EpisodeRunner, target: str) -> bool:
        """`objectnav.confirm_stop_fraction`: does the current frame still show `target` over that fraction of
        the image, by the episode's perception? (True when the check is off or the perception is a VLM.)"""
        need = self.cfg.objectnav.confirm_stop_fraction
        perception = self.describe()["perception"]
        if need <= 0 or perception not in ("sim", "learned"):
            return True
        from pixnav_cli.sim.semantics import category_id

        if perception == "learned":
            from pixnav_cli.segmentation.model import load_segmenter

            label = load_segmenter(self.cfg.planner.segmenter).labels(run.observation().rgb)
        else:
            label = run.world.render(semantic=True).semantic
        fraction = float(np.mean(label == category_id(target)))
        ok = fraction >= need
        run.trace.events.append({"kind": "stop_check", "cycle": run.cycle, "step": run.steps, "target_fraction":
                                 round(fraction, 4), "need": need, "confirmed": ok})
        return ok

    def _navigate(self, run: EpisodeRunner, episode: ObjectNavEpisode, view, goal, decision) -> bool:
        """Hand the pixel goal to the low-level policy; True when it stopped at a target in sight."""
        world, cfg = run.world, self.cfg
        pose = world.pose
        point, target = goal_from_pixel(view, goal.pixel, pose, world.navgrid, cfg)
        run.goal_point, run.goal_target = point, target
        seed = derive_seed(episode.episode_seed, run.cycle, 3)
        spec = EpisodeSpec(split=episode.split, house_index=episode.house_index, scene_seed=episode.scene_seed,
                           episode_seed=seed, start=pose, goal_pixel=(float(goal.pixel[0]), float(goal.pixel[1])),
                           goal_point=tuple(float(v) for v in point), goal_target=(float(target[0]), float(target[1])),
                           geodesic_m=float(world.navgrid.geodesic(pose.xy, target)))
        policy = self.policy
        start_episode(policy, view.rgb, spec, world.navgrid, lambda: world.pose, view.depth)
        first, collided, stopped, note, taken = True, False, False, None, 0
        event = {"kind": "policy", "cycle": run.cycle, "step": run.steps, "pixel": list(goal.pixel),
                 "goal_point": [round(float(v), 4) for v in point], "goal_target": [round(float(v), 4) for v in target],
                 "target_in_sight": decision.target_in_sight}
        run.trace.events.append(event)
        try:
            while taken < self.protocol.policy_steps:
                obs = view if first else (run.observation() if policy.uses_frames else None)
                d = policy.act(None if obs is None else obs.rgb, collided, **depth_kwargs(policy, obs))
                first = False
                note = d.note or note
                if d.action == Action.STOP:
                    stopped = True
                    break
                collided = run.act(d.action, "policy")
                taken += 1
        finally:
            event.update(actions=taken, stopped=stopped, note=note, end_step=run.steps)
        # Stop only at the target itself: a target 'in sight' that grounding could not find became a floor goal
        return stopped and decision.target_in_sight and goal.query != "floor"

    def _row(self, run: EpisodeRunner, episode: ObjectNavEpisode, vp: Viewpoints, stopped: bool, end: str,
             plans: int, session, wall_s: float) -> dict:
        t = run.trace
        final = np.array(t.xy[-1])
        dtg = vp.distance(final)
        success = self.protocol.success(stopped, dtg)
        walked = path_length(np.asarray(t.xy))
        usage = usage_delta(session.exchanges, 0) if session is not None else usage_delta([], 0)
        return {
            "success": success,
            "spl": spl(success, episode.geodesic_m, walked),
            "dtg_m": dtg if math.isfinite(dtg) else None,
            "steps": run.steps,
            "path_m": walked,
            "collisions": int(sum(t.collided)),
            "stopped": bool(stopped),
            "end": end,
            "plans": plans,  # cycles that planned
            "planner_calls": sum(1 for e in t.events if e["kind"] == "plan"),  # plan() runs, view-memory re-asks included
            "model_calls": usage["calls"],
            "cached_calls": usage["cached"],
            "prompt_tokens": usage["prompt_tokens"],
            "completion_tokens": usage["completion_tokens"],
            "model_latency_s": usage["latency_s"],
            "wall_s": round(wall_s, 3),
            "steps_by_phase": {name: t.phases.count(letter) for name, letter in PHASES.items()},
            "final_pose": [run.world.pose.x, run.world.pose.y, run.world.pose.yaw, run.world.pose.pitch],
        }
