"""Everything `pixnav eval` can run, behind one interface.

A policy sees what a robot would see: at `reset` the first RGB frame and the goal pixel in it, then at
each `act` the new RGB frame and whether its last action collided. Only a policy that declares itself
`privileged` (the expert) also gets an :class:`Oracle` with the nav grid, the goal and the true pose; it
is a check that episodes are solvable, not a competitor.

    expert      ShortestPathExpert, the generator's own follower (privileged)
    random      uniform over the six actions, seeded by the episode
    heuristic   turn toward the goal pixel's bearing and walk a distance guessed from the pixel (RGB only)
    CKPT        a trained PixNav checkpoint through PolicyRunner (a path, run dir or name for
                `resolve_checkpoint`, e.g. `pretrained`)
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np

from pixnav_cli import odometry
from pixnav_cli.actions import NUM_ACTIONS, Action
from pixnav_cli.config import PixnavConfig
from pixnav_cli.evaluation.protocol import EvalProtocol


@dataclass
class PolicyDecision:
    action: Action
    track: tuple[float, float] | None = None  # predicted goal pixel (x, y) in this frame
    distance: float | None = None  # predicted steps to Stop
    note: str | None = None  # why the policy gave up, if it did (recorded in the result row)


@dataclass
class EpisodeStart:
    """What every policy gets at the start of an episode."""

    first_rgb: np.ndarray  # (H, W, 3) uint8
    goal_pixel: tuple[float, float]  # (x, y) in first_rgb
    seed: int  # the episode's seed (for stochastic policies)


@dataclass
class Oracle:
    """Privileged state, handed only to policies with `privileged = True`."""

    spec: Any  # data.episodes.EpisodeSpec
    navgrid: Any  # sim.navgrid.NavGrid
    pose: Callable[[], Any]  # the agent's true AgentPose now


@runtime_checkable
class EvalPolicy(Protocol):
    name: str
    privileged: bool
    uses_frames: bool  # False: act() ignores rgb, so the episode loop need not render after the first frame

    def describe(self) -> dict: ...

    def reset(self, start: EpisodeStart, oracle: Oracle | None) -> None: ...

    def act(self, rgb: np.ndarray | None, collided: bool) -> PolicyDecision: ...


_REGISTRY: dict[str, type] = {}


def register_policy(name: str):
    def deco(cls: type) -> type:
        cls.name = name
        _REGISTRY[name] = cls
        return cls

    return deco


def baseline_names() -> list[str]:
    return sorted(_REGISTRY)


def check_policy_name(name: str) -> None:
    """Raise the one-line CheckpointError now if `name` is neither a baseline nor a resolvable checkpoint,
    so a command refuses before it builds houses or starts workers."""
    from pixnav_cli.policy.checkpoint import resolve_checkpoint

    if name not in _REGISTRY:
        resolve_checkpoint(name)


def make_policy(name: str, cfg: PixnavConfig, protocol: EvalProtocol) -> EvalPolicy:
    """A baseline by name, else a checkpoint resolved by `policy.checkpoint.resolve_checkpoint`."""
    if name in _REGISTRY:
        return _REGISTRY[name](cfg, protocol)
    return CheckpointPolicy(name, cfg, protocol)


@register_policy("expert")
class ExpertPolicy:
    """The generator's ShortestPathExpert, with the generator's stop distance; privileged."""

    privileged: ClassVar[bool] = True
    uses_frames: ClassVar[bool] = False

    def __init__(self, cfg: PixnavConfig, protocol: EvalProtocol) -> None:
        from pixnav_cli.data.episodes import expert_settings

        self.cfg = cfg
        self.settings = expert_settings(cfg)

    def describe(self) -> dict:
        return {"name": self.name, "kind": "baseline", "privileged": True,
                "stop_distance_m": self.settings.stop_distance_m}

    def reset(self, start: EpisodeStart, oracle: Oracle | None) -> None:
        from pixnav_cli.data.expert import ShortestPathExpert

        assert oracle is not None, "the expert is privileged: run it with an Oracle"
        self.oracle = oracle
        spec = oracle.spec
        self.expert = ShortestPathExpert(oracle.navgrid, np.array(spec.goal_target), np.array(spec.goal_point),
                                         self.cfg, self.settings)
        self.failed: str | None = None

    def act(self, rgb: np.ndarray, collided: bool) -> PolicyDecision:
        from pixnav_cli.data.expert import ExpertFailure

        if self.failed:
            return PolicyDecision(Action.STOP)
        try:
            return PolicyDecision(self.expert.act(self.oracle.pose()))
        except ExpertFailure as exc:  # the follower gave up (oscillation, cornered): it stops where it is
            self.failed = exc.reason
            return PolicyDecision(Action.STOP, note=f"expert failure: {exc.reason}")


@register_policy("random")
class RandomPolicy:
    """Uniform over the six actions; the stream is seeded by the episode, so reruns are identical."""

    privileged: ClassVar[bool] = False
    uses_frames: ClassVar[bool] = False

    def __init__(self, cfg: PixnavConfig, protocol: EvalProtocol) -> None:
        pass

    def describe(self) -> dict:
        return {"name": self.name, "kind": "baseline", "privileged": False, "actions": "uniform over all 6"}

    def reset(self, start: EpisodeStart, oracle: Oracle | None) -> None:
        self.rng = np.random.default_rng([start.seed, 7])

    def act(self, rgb: np.ndarray, collided: bool) -> PolicyDecision:
        return PolicyDecision(Action(int(self.rng.integers(NUM_ACTIONS))))


#: the heuristic stops when its dead-reckoned goal is this close, metres
HEURISTIC_STOP_M = 0.6
#: a collision while facing the goal guess counts as arrival once this share of its range is left
HEURISTIC_ARRIVE_FRACTION = 0.5


@register_policy("heuristic")
class HeuristicPolicy:
    """Bearing-and-range dead reckoning from the goal pixel alone: the no-learning reference.

    From the camera calibration (height, field of view) and the goal pixel it guesses where the goal lies:
    the bearing from the pixel's column; the range from where the pixel's ray meets the floor (a flat
    floor assumption: right for floor pixels, too far for pixels on furniture) or a fixed 3 m for pixels
    at or above the horizon. It then turns toward that point and walks, tracking its own position by
    integrating its commanded actions (a MoveAhead that collided is assumed not to have moved), and stops
    when the point is within 0.6 m, or when it bumps into something while facing the point once half of
    the guessed range is left (or, for the fixed 3 m guess, after walking a metre): goals lie on surfaces,
    and the range guess is too long for goals above the floor. Other bumps make it sidestep: turns toward
    the goal's side (one more after each bump that did not get it free, up to five), then two steps
    ahead. It uses no depth, no map, no true pose, and never looks at the frames after the first. Its
    constants were chosen on train-split houses, not on the evaluation splits.
    """

    privileged: ClassVar[bool] = False
    uses_frames: ClassVar[bool] = False

    def __init__(self, cfg: PixnavConfig, protocol: EvalProtocol) -> None:
        self.cam = cfg.camera
        self.fwd = cfg.actions.forward_m
        self.turn = math.radians(cfg.actions.turn_deg)

    def describe(self) -> dict:
        return {"name": self.name, "kind": "baseline", "privileged": False, "uses": "first RGB frame size + goal pixel + camera calibration + own actions",
                "default_range_m": odometry.DEFAULT_RANGE_M, "stop_m": HEURISTIC_STOP_M}

    def reset(self, start: EpisodeStart, oracle: Oracle | None) -> None:
        h, w = start.first_rgb.shape[:2]
        goal, guessed = odometry.goal_guess(start.goal_pixel, w, h, self.cam.height_m, self.cam.hfov_deg)
        self.reckoner = odometry.DeadReckoner(goal, guessed, self.fwd, math.degrees(self.turn))
        self.range0 = float(np.hypot(*goal))
        self.range_guessed = guessed
        self.bumps, self.free_moves = 0, 0
        self.last: Action | None = None
        self.queue: list[Action] = []

    def act(self, rgb: np.ndarray, collided: bool) -> PolicyDecision:
        if self.last is not None:
            self.reckoner.integrate(self.last, collided)
        dist, bearing = self.reckoner.to_goal()
        bumped = collided and self.last == Action.MOVE_AHEAD
        if self.last == Action.MOVE_AHEAD and not collided:
            self.free_moves += 1
            if self.free_moves >= 3:
                self.bumps = 0
        # goals lie on surfaces: bumping into something while heading for the goal guess means arriving
        # once most of the guessed range is walked (or, for a guessed range, after a metre)
        walked = self.range0 - dist
        near = dist <= HEURISTIC_ARRIVE_FRACTION * self.range0 or (self.range_guessed and walked >= odometry.GUESSED_ARRIVE_WALK_M)
        arrived = bumped and abs(bearing) <= self.turn and near
        if bumped and not arrived:  # sidestep, wider after each bump that did not get it free
            self.bumps, self.free_moves = self.bumps + 1, 0
            side = Action.TURN_LEFT if bearing >= 0 else Action.TURN_RIGHT
            self.queue = [side] * min(1 + self.bumps, 5) + [Action.MOVE_AHEAD, Action.MOVE_AHEAD]
        if dist <= HEURISTIC_STOP_M or arrived:
            action = Action.STOP
        elif self.queue:
            action = self.queue.pop(0)
        elif abs(bearing) > self.turn / 2:
            action = Action.TURN_LEFT if bearing > 0 else Action.TURN_RIGHT
        else:
            action = Action.MOVE_AHEAD
        self.last = action
        return PolicyDecision(action)


class CheckpointPolicy:
    """A trained PixNav checkpoint. The protocol's collision rule goes to the runner; the episode loop,
    not the runner, applies step limits and forced stops (so `max_steps` means the same for every policy)."""

    privileged: ClassVar[bool] = False
    uses_frames: ClassVar[bool] = True

    def __init__(self, name_or_path: str, cfg: PixnavConfig, protocol: EvalProtocol) -> None:
        import torch

        from pixnav_cli.config.policy import STOP_GATES, RunnerOptions
        from pixnav_cli.policy.checkpoint import checkpoint_hash, resolve_checkpoint
        from pixnav_cli.policy.runner import PolicyRunner

        torch.set_num_threads(1)  # one thread per worker: identical numbers for any --workers
        self.path = resolve_checkpoint(name_or_path)
        self.name = str(name_or_path)
        self.runner = PolicyRunner.load(self.path)
        model_max = self.runner.max_steps
        # each Stop gate is the checkpoint's (its config) unless this run's config sets one
        mine, theirs = cfg.model.runner, self.runner.cfg.model.runner
        gates = {k: getattr(theirs if getattr(mine, k) is None else mine, k) for k in STOP_GATES}
        options = RunnerOptions(forbid_ahead_after_collision=protocol.forbid_ahead_after_collision,
                                step_budget=model_max, **gates)
        self.runner.options = options
        self.camera = cfg.camera  # this run's camera (a sweep changes it), not the checkpoint's
        self.hash = checkpoint_hash(self.path)

    def describe(self) -> dict:
        meta = {k: v for k, v in getattr(self.runner, "meta", {}).items() if k != "path"}
        return {"name": self.name, "kind": "checkpoint", "privileged": False, "path": str(self.path),
                "sha256": self.hash, "model_max_steps": self.runner.max_steps,
                "runner_options": self.runner.options.model_dump(), "meta": meta,
                "config": self.runner.cfg.model_dump(mode="json")}

    def reset(self, start: EpisodeStart, oracle: Oracle | None) -> None:
        self.runner.reset(start.first_rgb, start.goal_pixel, camera=self.camera)

    def act(self, rgb: np.ndarray, collided: bool) -> PolicyDecision:
        full = self.runner.t >= self.runner.max_steps  # the model's history is full: it can only Stop
        out = self.runner.step(rgb, collided=collided)
        # the runner's own step budget is not the protocol's: take the model's choice (after masking)
        action = int(Action.STOP) if full else int(np.argmax(out.probs))
        track = None if any(math.isnan(v) for v in out.track) else (float(out.track[0]), float(out.track[1]))
        distance = None if math.isnan(out.distance) else float(out.distance)
        return PolicyDecision(Action(action), track, distance)
