"""A hand-made world for metric tests: a real NavGrid drawn from a string, the World's movement rule,
blank frames. Trajectories on it have lengths and geodesics that can be worked out by hand."""

from __future__ import annotations

import math

import numpy as np

from pixnav_cli.actions import Action
from pixnav_cli.data.episodes import EpisodeSpec
from pixnav_cli.sim.camera import AgentPose
from pixnav_cli.sim.navgrid import NavGrid
from pixnav_cli.sim.world import Observation, StepResult

CELL_M = 0.25

# 12 x 5 cells of 0.25 m (3 m x 1.25 m); '#' blocks. Row 0 is the bottom (y = 0). A wall stands at
# x = 1.5..1.75 m from y = 0.25 m to the top, so going from the top left to the top right detours
# through the gap along the bottom row.
ROOMS = [
    "............",
    "......#.....",
    "......#.....",
    "......#.....",
    "......#.....",
]


class GridWorld:
    def __init__(self, cfg, rows: list[str] = ROOMS) -> None:
        free = np.array([[c != "#" for c in r] for r in rows], dtype=bool)  # row i = y cell i
        self.navgrid = NavGrid(free, np.zeros(2), CELL_M, radius_m=0.0)
        self.cfg = cfg
        self.pose = AgentPose(0.0, 0.0, 0.0)
        self.renders = 0

    def reset(self, pose: AgentPose) -> None:
        self.pose = pose

    def step(self, action) -> StepResult:
        a, p, acts = Action(int(action)), self.pose, self.cfg.actions
        collided = False
        if a == Action.MOVE_AHEAD:
            target = p.xy + acts.forward_m * np.array([math.cos(p.yaw), math.sin(p.yaw)])
            if self.navgrid.segment_free(p.xy, target):
                p = AgentPose(float(target[0]), float(target[1]), p.yaw, p.pitch)
            else:
                collided = True
        elif a in (Action.TURN_LEFT, Action.TURN_RIGHT):
            sign = 1.0 if a == Action.TURN_LEFT else -1.0
            p = p.with_(yaw=p.yaw + sign * math.radians(acts.turn_deg))
        self.pose = p
        return StepResult(collided, p)

    def render(self, semantic: bool = False) -> Observation:
        self.renders += 1
        h, w = self.cfg.camera.height, self.cfg.camera.width
        return Observation(np.zeros((h, w, 3), np.uint8), np.full((h, w), 5.0, np.float32), None, None)


def spec(start_xy, goal_xy, geodesic_m: float, yaw: float = 0.0) -> EpisodeSpec:
    return EpisodeSpec(split="val", house_index=0, scene_seed=0, episode_seed=1, start=AgentPose(*start_xy, yaw),
                       goal_pixel=(80.0, 60.0), goal_point=(*goal_xy, 0.0), goal_target=tuple(goal_xy), geodesic_m=geodesic_m)


class Scripted:
    """Plays a fixed action list, then Stop (or keeps walking if `stop` is False)."""

    privileged = False
    uses_frames = False
    name = "scripted"

    def __init__(self, actions, stop: bool = True) -> None:
        self.actions, self.stop = [Action(a) for a in actions], stop

    def describe(self) -> dict:
        return {"name": self.name}

    def reset(self, start, oracle) -> None:
        self.t = 0

    def act(self, rgb, collided):
        from pixnav_cli.policy.interface import PolicyDecision

        a = self.actions[self.t] if self.t < len(self.actions) else (Action.STOP if self.stop else Action.TURN_LEFT)
        self.t += 1
        return PolicyDecision(a)
