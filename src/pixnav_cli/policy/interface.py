"""What every pixel-goal policy is: the one interface `pixnav eval`, object navigation and `pixnav drive` run.

A policy sees what a robot would see: at `reset` the first RGB frame and the goal pixel in it, then at
each `act` the new RGB frame, whether its last action collided and, on a robot, which actions it can do.
It answers a :class:`PolicyDecision`; a value it does not predict is None (never nan). A policy that
`uses_depth` (not in the paper) also gets each frame's depth. Only a policy that
declares itself `privileged` (the expert) also gets an :class:`Oracle`: the nav grid, the goal and the
true pose, from the evaluation's episode or from the sim robot; it is a check that episodes are solvable,
not a competitor.

Implementations: `policy.baselines` (expert, random, heuristic, heuristic-depth, heuristic-map, scripted) and `policy.runner`
(`CheckpointPolicy`, a trained PixNav checkpoint); `policy.registry.make_policy` builds one by name.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from pixnav_cli.actions import Action
from pixnav_cli.data.episodes import EpisodeSpec


@dataclass
class PolicyDecision:
    action: Action
    track: tuple[float, float] | None = None  # predicted goal pixel (x, y) in this frame
    distance: float | None = None  # predicted steps to Stop
    note: str | None = None  # why the policy gave up or handed over, if it did (the last one is recorded in the result row)


@dataclass
class EpisodeStart:
    """What every policy gets at the start of an episode."""

    first_rgb: np.ndarray  # (H, W, 3) uint8
    goal_pixel: tuple[float, float]  # (x, y) in first_rgb
    seed: int  # the episode's seed (for stochastic policies)
    first_depth: np.ndarray | None = None  # (H, W) f32 z-depth in metres, for a policy that `uses_depth`


@dataclass
class Oracle:
    """Privileged state, handed only to policies with `privileged = True`."""

    navgrid: Any  # sim.navgrid.NavGrid of the house
    goal_point: np.ndarray  # (3,) the 3-D point under the goal pixel
    goal_target: np.ndarray  # (2,) the navigable point nearest to it (where the agent walks)
    pose: Callable[[], Any]  # the agent's true AgentPose now
    #: the z-depth of the frame the agent sees now, where the caller renders one (the sim robot); given
    #: it, the expert also reports what a learned policy predicts (the goal's pixel, the steps to go)
    frame_depth: Callable[[], np.ndarray | None] | None = None


class EpisodeRules(Protocol):
    """What an episode loop imposes on a policy (`evaluation.protocol.EvalProtocol` is one). Without rules
    (a robot) a checkpoint keeps its own runner options."""

    forbid_ahead_after_collision: bool


@runtime_checkable
class PixelGoalPolicy(Protocol):
    name: str
    privileged: bool
    uses_frames: bool  # False: act() ignores rgb, so the episode loop need not render after the first frame

    def describe(self) -> dict: ...

    def reset(self, start: EpisodeStart, oracle: Oracle | None) -> None: ...

    def act(self, rgb: np.ndarray | None, collided: bool, action_mask: np.ndarray | None = None) -> PolicyDecision:
        """`action_mask[a]` False: the robot cannot do action a (None: every action is possible)."""


def uses_depth(policy) -> bool:
    """Whether `policy` also takes each frame's depth (a checkpoint with model.depth_input, not in the paper):
    then `reset` gets EpisodeStart.first_depth and `act` a `depth=` keyword. Every other policy is RGB only."""
    return bool(getattr(policy, "uses_depth", False))


def depth_kwargs(policy, obs) -> dict:
    """`act`'s keyword arguments for the frame `obs` (an Observation or None): its depth, if `policy` uses depth."""
    return {"depth": obs.depth} if obs is not None and uses_depth(policy) else {}


def start_episode(policy: PixelGoalPolicy, first_rgb: np.ndarray, spec: EpisodeSpec, navgrid,
                  pose: Callable[[], Any], first_depth: np.ndarray | None = None) -> None:
    """Reset `policy` for the pixel-goal episode `spec` whose first frame is `first_rgb` (and, for a policy
    that uses depth, `first_depth`); a privileged policy also gets the episode's Oracle (its goal, `navgrid`,
    and `pose`, the true pose now)."""
    oracle = Oracle(navgrid, np.array(spec.goal_point), np.array(spec.goal_target), pose) if policy.privileged else None
    depth = first_depth if uses_depth(policy) else None
    policy.reset(EpisodeStart(first_rgb, spec.goal_pixel, spec.episode_seed, depth), oracle)
