"""DAgger relabelling (Ross et al. 2011): the learner drives, the expert labels every state it visits.

Behaviour cloning only ever shows the policy the expert's own states; once the learner drifts off them it
has no data for what to do next. Here a checkpoint walks the episode (with probability `beta` a step
executes the expert's action instead), and every visited state is stored with the labels the expert
would give there: its action (`ShortestPathExpert.label`, as if the episode started at that state), the
goal's true pixel and visibility, and the number of steps the expert still needs to Stop (simulated on
poses only, no rendering). The result is an ordinary trajectory store; `pixnav train --data A --data B`
trains on the aggregate.

Episodes end when the expert's label is Stop (the learner reached the goal: the same ending as an expert
episode), when the executed action is Stop although the expert would go on (stored with `truncated`:
its last label is not Stop, which teaches "not here"), after `gen.max_steps`, or where the expert itself
cannot go on. `data/action` holds labels; the action actually executed at a step follows from the next
pose (`executed_actions`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from pixnav_cli.actions import Action
from pixnav_cli.config import PixnavConfig
from pixnav_cli.data.episodes import Discard, EpisodeSpec, episode_record, expert_settings, goal_visibility
from pixnav_cli.data.expert import ExpertFailure, ShortestPathExpert
from pixnav_cli.data.store import EpisodeRecord


@dataclass(frozen=True)
class LearnerSource:
    """How generation gets the learner that `gen.relabel_with` names. The policy layer provides it
    (`policy.dagger.CHECKPOINT_LEARNER`), so data/ never imports policy/. It travels to worker processes
    and Ray tasks by pickle, so both callables are module-level functions."""

    load: Callable[[str], Any]  # name or path -> a runner (reset / step / executed), loaded once per process
    describe: Callable[[str], dict]  # -> what the store records about it ({"sha256": ...}); raises if it is missing


#: longest simulated expert continuation when counting steps to Stop
MAX_TOGO_STEPS = 256


def steps_to_stop(world, expert: ShortestPathExpert, pose, first: Action) -> int | None:
    """Steps (the Stop included, so 0 when the label is Stop) the expert needs from `pose`, whose label
    `first` the caller already has; poses only. Leaves the world at `pose`. None if the expert cannot finish."""
    steps, a = 0, first
    try:
        while steps < MAX_TOGO_STEPS:
            if steps:
                a = expert.act(world.pose)
            if a == Action.STOP:
                return steps
            world.step(a)
            steps += 1
        return None
    except ExpertFailure:
        return None
    finally:
        world.reset(pose)


def rollout_learner(world, spec: EpisodeSpec, cfg: PixnavConfig, runner, rng: np.random.Generator, beta: float,
                    first_obs=None, episode_index: int = 0) -> EpisodeRecord:
    """Walk `runner` (a PolicyRunner) from the spec's start, labelling each visited state with the expert."""
    world.reset(spec.start)
    expert = ShortestPathExpert(world.navgrid, np.array(spec.goal_target), np.array(spec.goal_point), cfg, expert_settings(cfg))
    depth = getattr(runner, "uses_depth", False)  # a learner with model.depth_input sees each frame's depth
    runner.reset(first_obs.rgb, spec.goal_pixel, camera=cfg.camera, **({"first_depth": first_obs.depth} if depth else {}))
    rows = {k: [] for k in ("rgb", "action", "track", "track_visible", "distance", "pose", "collided")}
    obs, collided, truncated = first_obs, False, False
    while True:
        p = world.pose
        try:
            label = expert.label(p)
        except ExpertFailure as exc:
            if not rows["action"]:
                raise Discard(exc.reason) from None
            truncated = True
            break
        togo = steps_to_stop(world, expert, p, label)
        if togo is None:  # the expert has an action here but cannot finish: stop recording
            if not rows["action"]:
                raise Discard("stuck")
            truncated = True
            break
        uv, vis = goal_visibility(np.array(spec.goal_point), p, obs.depth, cfg)
        for k, v in (("rgb", obs.rgb), ("action", int(label)), ("track", uv), ("track_visible", vis), ("distance", togo),
                     ("pose", (p.x, p.y, p.yaw, p.pitch)), ("collided", collided)):
            rows[k].append(v)
        if label == Action.STOP:
            break
        if len(rows["action"]) >= cfg.gen.max_steps:
            truncated = True
            break
        learner = Action(runner.step(obs.rgb, collided=collided, **({"depth": obs.depth} if depth else {})).action)
        executed = label if rng.random() < beta else learner
        runner.executed(executed)
        if executed == Action.STOP:
            truncated = True
            break
        collided = bool(world.step(executed).collided)
        obs = world.render(semantic=False)
    return episode_record(spec, episode_index, truncated, **rows)


def executed_actions(pose: np.ndarray, collided: np.ndarray) -> np.ndarray:
    """(T,) the action executed at each step of one episode, read off its poses (T, 4) and collision flags:
    a pitch change is a look, a yaw change a turn, a move or a collision on the next step a MoveAhead.
    The last step executed nothing, and a look at the pitch limit leaves no trace: both are -1."""
    t = len(pose)
    out = np.full(t, -1, dtype=np.int64)
    if t < 2:
        return out
    d = np.diff(pose.astype(np.float64), axis=0)  # (T-1, 4)
    dyaw = (d[:, 2] + math.pi) % (2 * math.pi) - math.pi
    moved = np.hypot(d[:, 0], d[:, 1]) > 1e-4
    out[:-1] = np.select(
        [d[:, 3] > 1e-4, d[:, 3] < -1e-4, dyaw > 1e-4, dyaw < -1e-4, moved | collided[1:]],
        [Action.LOOK_UP, Action.LOOK_DOWN, Action.TURN_LEFT, Action.TURN_RIGHT, Action.MOVE_AHEAD],
        default=-1,
    )
    return out
