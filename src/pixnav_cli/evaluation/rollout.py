"""One evaluation episode: a policy acts until it stops or runs out of steps; the protocol judges it."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from pixnav_cli.actions import Action
from pixnav_cli.data.episodes import EpisodeSpec, goal_visibility
from pixnav_cli.evaluation.metrics import spl
from pixnav_cli.evaluation.protocol import EvalProtocol
from pixnav_cli.policy.interface import PixelGoalPolicy, depth_kwargs, start_episode


@dataclass
class EpisodeTrace:
    """Per-step record for videos: the frame the policy saw and what it answered."""

    rgb: list[np.ndarray] = field(default_factory=list)
    goal_uv: list[tuple[float, float] | None] = field(default_factory=list)  # true goal projection, if visible
    track: list[tuple[float, float] | None] = field(default_factory=list)
    distance: list[float | None] = field(default_factory=list)
    action: list[int] = field(default_factory=list)
    pose: list = field(default_factory=list)  # AgentPose at each frame
    xy: list[tuple[float, float]] = field(default_factory=list)  # positions, start included


def run_episode(world, spec: EpisodeSpec, first_obs, policy: PixelGoalPolicy, protocol: EvalProtocol, cfg,
                trace: EpisodeTrace | None = None) -> dict:
    """Roll `policy` out on `spec` in `world` (already holding the spec's house); returns the result row."""
    world.reset(spec.start)
    start_episode(policy, first_obs.rgb, spec, world.navgrid, lambda: world.pose, first_obs.depth)
    obs, collided = first_obs, False
    positions = [(spec.start.x, spec.start.y)]
    collisions, stopped, forced, steps = 0, False, False, 0
    actions: list[int] = []
    note = None
    while steps < protocol.max_steps:
        decision = policy.act(obs.rgb if obs is not None else None, collided, **depth_kwargs(policy, obs))
        action = Action(int(decision.action))
        note = decision.note or note
        steps += 1
        if protocol.forced_stop_step is not None and steps >= protocol.forced_stop_step and action != Action.STOP:
            action, forced = Action.STOP, True
        actions.append(int(action))
        if trace is not None:
            _record(trace, obs, world, spec, cfg, decision, action)
        if action == Action.STOP:
            stopped = not forced
            break
        collided = bool(world.step(action).collided)
        collisions += collided
        p = world.pose
        positions.append((p.x, p.y))
        # frame-blind policies (baselines) skip rendering: same actions, several times faster
        obs = world.render(semantic=False) if (policy.uses_frames or trace is not None) else None
    final = np.array(positions[-1])
    dtg = float(world.navgrid.geodesic(final, np.array(spec.goal_target)))
    success = protocol.success(stopped or forced, dtg)
    walked = float(np.linalg.norm(np.diff(np.asarray(positions), axis=0), axis=1).sum()) if len(positions) > 1 else 0.0
    if trace is not None:
        trace.xy = positions
    p = world.pose
    return {
        "success": bool(success),
        "spl": spl(success, spec.geodesic_m, walked),
        "dtg_m": dtg if math.isfinite(dtg) else None,
        "steps": steps,
        "path_m": walked,
        "collisions": int(collisions),
        "stopped": bool(stopped),
        "forced_stop": bool(forced),
        "final_pose": [p.x, p.y, p.yaw, p.pitch],
        "actions": "".join(str(a) for a in actions),
        "policy_note": note,
    }


def _record(trace: EpisodeTrace, obs, world, spec: EpisodeSpec, cfg, decision, action: Action) -> None:
    uv, visible = goal_visibility(np.array(spec.goal_point), world.pose, obs.depth, cfg)
    trace.rgb.append(obs.rgb)
    trace.goal_uv.append((float(uv[0]), float(uv[1])) if visible else None)
    trace.track.append(decision.track)
    trace.distance.append(decision.distance)
    trace.action.append(int(action))
    trace.pose.append(world.pose)
