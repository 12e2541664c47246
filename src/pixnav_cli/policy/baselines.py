"""The policies that are not a trained model, behind the one interface (`policy.interface`).

    expert      ShortestPathExpert, the generator's own follower (privileged)
    random      uniform over the six actions, seeded by the episode
    heuristic   turn toward the goal pixel's bearing and walk a distance guessed from the pixel (RGB only)
    heuristic-depth, heuristic-map   the same walk with the goal at its depth, and on a map of every frame's depth
    scripted    a fixed action list, then Stop (dry runs, tests, demos; not in the registry)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import ClassVar

import numpy as np

from pixnav_cli import odometry
from pixnav_cli.actions import NUM_ACTIONS, Action
from pixnav_cli.config import PixnavConfig
from pixnav_cli.data.episodes import expert_settings, goal_visibility
from pixnav_cli.data.expert import ExpertFailure, ShortestPathExpert
from pixnav_cli.errors import InputError
from pixnav_cli.policy.interface import EpisodeRules, EpisodeStart, Oracle, PolicyDecision


class ExpertPolicy:
    """The generator's ShortestPathExpert, with the generator's stop distance; privileged.

    In an evaluation it answers actions only. Where the Oracle gives the current frame's depth (the sim
    robot) it also reports the goal's true pixel and the steps still to go, as a learned policy predicts
    them, and an action the robot cannot do becomes Stop (e.g. a look action on a robot without tilt)."""

    name: ClassVar[str] = "expert"
    privileged: ClassVar[bool] = True
    uses_frames: ClassVar[bool] = False

    def __init__(self, cfg: PixnavConfig, rules: EpisodeRules | None = None) -> None:
        self.cfg = cfg
        self.settings = expert_settings(cfg)

    def describe(self) -> dict:
        return {"name": self.name, "kind": "baseline", "privileged": True,
                "stop_distance_m": self.settings.stop_distance_m}

    def reset(self, start: EpisodeStart, oracle: Oracle | None) -> None:
        assert oracle is not None, "the expert is privileged: run it with an Oracle"
        self.oracle = oracle
        self.expert = ShortestPathExpert(oracle.navgrid, np.asarray(oracle.goal_target), np.asarray(oracle.goal_point),
                                         self.cfg, self.settings)
        self.failed: str | None = None

    def act(self, rgb: np.ndarray | None, collided: bool, action_mask: np.ndarray | None = None) -> PolicyDecision:
        if self.failed:
            return PolicyDecision(Action.STOP)
        reports = self.oracle.frame_depth is not None
        track = self._true_track() if reports else None
        pose = self.oracle.pose()
        try:
            action = self.expert.act(pose)
        except ExpertFailure as exc:  # the follower gave up (oscillation, cornered): it stops where it is
            self.failed = exc.reason
            return PolicyDecision(Action.STOP, track, note=f"expert failure: {exc.reason}")
        if action_mask is not None and not action_mask[int(action)]:
            action = Action.STOP
        steps_left = self.expert.geodesic((pose.x, pose.y)) / self.cfg.actions.forward_m if reports else None
        return PolicyDecision(action, track, steps_left)

    def _true_track(self) -> tuple[float, float] | None:
        depth = self.oracle.frame_depth()
        if depth is None:
            return None
        uv, _visible = goal_visibility(self.oracle.goal_point, self.oracle.pose(), depth, self.cfg)
        return float(uv[0]), float(uv[1])


class RandomPolicy:
    """Uniform over the six actions (over those the robot can do, given a mask); the stream is seeded by the
    episode, so reruns are identical."""

    name: ClassVar[str] = "random"
    privileged: ClassVar[bool] = False
    uses_frames: ClassVar[bool] = False

    def __init__(self, cfg: PixnavConfig, rules: EpisodeRules | None = None) -> None:
        pass

    def describe(self) -> dict:
        return {"name": self.name, "kind": "baseline", "privileged": False, "actions": "uniform over all 6"}

    def reset(self, start: EpisodeStart, oracle: Oracle | None) -> None:
        self.rng = np.random.default_rng([start.seed, 7])

    def act(self, rgb: np.ndarray | None, collided: bool, action_mask: np.ndarray | None = None) -> PolicyDecision:
        choices = np.arange(NUM_ACTIONS) if action_mask is None else np.flatnonzero(action_mask)
        return PolicyDecision(Action(int(choices[self.rng.integers(len(choices))])))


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
    ahead. It also stops at a bump with N earlier bumps within 0.3 m of it (`model.runner.walk_bump_stop`, not
    in the paper: N = 3 unless set, chosen on train houses; 0 turns the rule off). It uses no depth, no map, no true pose, and never looks at the
    frames after the first. Its constants were chosen on train-split houses, not on the evaluation splits.
    It only turns and walks, which every robot can do.
    """

    name: ClassVar[str] = "heuristic"
    privileged: ClassVar[bool] = False
    uses_frames: ClassVar[bool] = False

    def __init__(self, cfg: PixnavConfig, rules: EpisodeRules | None = None) -> None:
        self.cam = cfg.camera
        self.fwd = cfg.actions.forward_m
        self.turn = math.radians(cfg.actions.turn_deg)
        n = cfg.model.runner.walk_bump_stop  # not in the paper; the same option as a model's walk (0 = off)
        self.bump_stop = odometry.HEURISTIC_BUMP_STOP if n is None else (n or None)

    def describe(self) -> dict:
        return {"name": self.name, "kind": "baseline", "privileged": False, "uses": "first RGB frame size + goal pixel + camera calibration + own actions",
                "default_range_m": odometry.DEFAULT_RANGE_M, "stop_m": odometry.ARRIVE_M, "walk_bump_stop": self.bump_stop}

    def reset(self, start: EpisodeStart, oracle: Oracle | None) -> None:
        goal, guessed = self._goal(start)
        self.walker = odometry.GuessWalker(goal, guessed, self.fwd, math.degrees(self.turn), bump_stop=self.bump_stop)
        self.last: Action | None = None

    def _goal(self, start: EpisodeStart) -> tuple[np.ndarray, bool]:
        """Where the walk heads (x, y in the start frame) and whether that is the fixed-range guess."""
        h, w = start.first_rgb.shape[:2]
        return odometry.goal_guess(start.goal_pixel, w, h, self.cam.height_m, self.cam.hfov_deg)

    def act(self, rgb: np.ndarray | None, collided: bool, action_mask: np.ndarray | None = None) -> PolicyDecision:
        if self.last is not None:
            self.walker.observe(self.last, collided)
        self.last = self.walker.decide()
        return PolicyDecision(self.last)


class HeuristicDepthPolicy(HeuristicPolicy):
    """The heuristic with a depth camera (not in the paper; issue #29's like-for-like baseline for the RGB-D
    skill, `model.depth_input`): the same walk and rules, but the goal is placed at the goal pixel's measured
    depth in the first frame (`odometry.goal_from_depth`) instead of where its ray meets the floor, so a goal
    on furniture or above the horizon gets its true range. Later frames and their depth are not used.
    With `model.runner.depth_estimator` (issue #29's frozen-features lever) that depth is estimated from the first
    RGB frame instead (`policy.monodepth`): the policy is then RGB only."""

    name: ClassVar[str] = "heuristic-depth"
    uses_depth: bool = True

    def __init__(self, cfg: PixnavConfig, rules: EpisodeRules | None = None) -> None:
        super().__init__(cfg, rules)
        self.estimator = None
        if cfg.model.runner.depth_estimator:  # refused here, before any episode, when the file is not one
            from pixnav_cli.policy.monodepth import load_estimated_depth

            self.estimator = load_estimated_depth(cfg.model.runner.depth_estimator)
            self.uses_depth = False

    def describe(self) -> dict:
        source = "estimated from the first RGB frame" if self.estimator is not None else "measured"
        out = {**super().describe(), "uses": f"first frame's depth at the goal pixel ({source}) + goal pixel + camera "
                                             "calibration + own actions"}
        if self.estimator is not None:
            from pixnav_cli.policy.monodepth import file_hash

            out |= {"depth_estimator": str(self.estimator.path), "depth_estimator_sha256": file_hash(self.estimator.path)}
        return out

    #: the depth it reads, for the refusal when there is none
    needs: ClassVar[str] = "the first frame's depth (EpisodeStart.first_depth)"

    def _goal(self, start: EpisodeStart) -> tuple[np.ndarray, bool]:
        return odometry.goal_from_depth(start.goal_pixel, self._depth(start.first_rgb, start.first_depth), self.cam.hfov_deg), False

    def _depth(self, rgb: np.ndarray | None, depth: np.ndarray | None) -> np.ndarray:
        """A frame's depth (H, W) in metres: estimated from `rgb` with model.runner.depth_estimator, else `depth`."""
        if self.estimator is not None:
            import torch

            frame = torch.from_numpy(np.ascontiguousarray(rgb))[None]
            return self.estimator.full(frame, (self.cam.height_m, self.cam.hfov_deg))
        if depth is None:
            raise InputError(f"{self.name} needs {self.needs}: run it where depth is rendered or streamed, set "
                             "model.runner.depth_estimator to estimate it from RGB, or use --policy heuristic")
        return np.asarray(depth, np.float32)

    def act(self, rgb: np.ndarray | None, collided: bool, action_mask: np.ndarray | None = None,
            depth: np.ndarray | None = None) -> PolicyDecision:
        return super().act(rgb, collided, action_mask)


class HeuristicMapPolicy(HeuristicDepthPolicy):
    """The heuristic with a map (not in the paper; issue #29): `heuristic-depth`'s goal, walked to on a map of
    every frame's depth (`policy.mapwalk.MapWalker`) instead of straight at it. The depth is the camera's, or,
    with `model.runner.depth_estimator`, estimated from each RGB frame: the policy is then RGB only."""

    name: ClassVar[str] = "heuristic-map"
    uses_frames: ClassVar[bool] = True
    needs: ClassVar[str] = "each frame's depth"

    def __init__(self, cfg: PixnavConfig, rules: EpisodeRules | None = None) -> None:
        super().__init__(cfg, rules)
        self.radius_m = cfg.agent.radius_m

    def _map_limits(self) -> dict:
        """The map's range and lowest blocking height: MapWalker's own, or an estimated depth's."""
        from pixnav_cli.policy import mapwalk

        return mapwalk.map_limits(estimated=self.estimator is not None)

    def describe(self) -> dict:
        from pixnav_cli.policy import mapwalk

        source = "estimated from each RGB frame" if self.estimator is not None else "measured"
        limits = self._map_limits()
        return {**super().describe(), "uses": f"each frame's depth ({source}) + goal pixel + camera calibration + own "
                                              "actions", "map_cell_m": mapwalk.CELL_M,
                "map_range_m": limits["max_range_m"], "map_obstacle_min_m": limits["obstacle_min_m"]}

    def reset(self, start: EpisodeStart, oracle: Oracle | None) -> None:
        from pixnav_cli.mapping import DepthCamera
        from pixnav_cli.policy.mapwalk import MapWalker

        depth = self._depth(start.first_rgb, start.first_depth)  # once: the goal and the map's first frame
        goal = odometry.goal_from_depth(start.goal_pixel, depth, self.cam.hfov_deg)
        self.walker = MapWalker(goal, False, DepthCamera.from_config(self.cam), self.fwd, math.degrees(self.turn),
                                self.radius_m, bump_stop=self.bump_stop, **self._map_limits())
        self.walker.see(depth)
        self.last = None

    def act(self, rgb: np.ndarray | None, collided: bool, action_mask: np.ndarray | None = None,
            depth: np.ndarray | None = None) -> PolicyDecision:
        if self.last is not None:
            self.walker.observe(self.last, collided)
            self.walker.see(self._depth(rgb, depth))
        self.last = self.walker.decide()
        return PolicyDecision(self.last, note=self.walker.why if self.last == Action.STOP else None)


class ScriptedPolicy:
    """Plays `actions` in order, then Stop (it ignores the action mask: a robot's drive loop refuses an
    action it cannot do)."""

    name: ClassVar[str] = "scripted"
    privileged: ClassVar[bool] = False
    uses_frames: ClassVar[bool] = False

    def __init__(self, actions: Sequence[int | Action]) -> None:
        self.actions = [Action(a) for a in actions]
        self.t = 0

    def describe(self) -> dict:
        return {"name": self.name, "kind": "scripted", "privileged": False, "actions": [int(a) for a in self.actions]}

    def reset(self, start: EpisodeStart, oracle: Oracle | None) -> None:
        self.t = 0

    def act(self, rgb: np.ndarray | None, collided: bool, action_mask: np.ndarray | None = None) -> PolicyDecision:
        a = self.actions[self.t] if self.t < len(self.actions) else Action.STOP
        self.t += 1
        return PolicyDecision(a)
