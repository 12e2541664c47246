"""Dead reckoning from the goal pixel and one's own actions: no depth, no map, no true pose.

From the camera calibration and the goal pixel in the first frame, `goal_guess` places the goal on the
floor plane (the pixel's ray meets a flat floor; a fixed range for pixels at or above the horizon).
`DeadReckoner` then integrates the executed actions (a MoveAhead that collided is taken not to have
moved) and says where that guess lies from the robot now. The heuristic policy walks by it; with
`model.dead_reckoning` (not in the paper) the learned policy sees the same vector on every token.
"""

from __future__ import annotations

import math

import numpy as np

from pixnav_cli.actions import Action

#: range assumed for a goal pixel at or above the horizon, metres
DEFAULT_RANGE_M = 3.0
#: the farthest floor-plane guess, metres
MAX_RANGE_M = 6.0
#: walked toward a fixed-range guess before one may take it as reached, metres
GUESSED_ARRIVE_WALK_M = 1.0
#: features per step (see DeadReckoner.features) and the metres that scale them to about [-1, 1]
FEATURES = 6
FEATURE_SCALE_M = 5.0


def goal_guess(goal_pixel: tuple[float, float], width: int, height: int, camera_height_m: float,
               hfov_deg: float) -> tuple[np.ndarray, bool]:
    """The goal's (x, y) in the start frame (robot at the origin looking along +x, level camera), and
    whether the range is the fixed guess (pixel at or above the horizon) rather than a floor intersection."""
    f = (width / 2) / math.tan(math.radians(hfov_deg) / 2)
    u, v = goal_pixel
    bearing = math.atan2(-(u - (width - 1) / 2), f)  # left of centre = positive yaw
    below = math.atan2(v - (height - 1) / 2, math.hypot(f, u - (width - 1) / 2))  # angle below the horizon
    guessed = below <= math.radians(1.0)
    rng = DEFAULT_RANGE_M if guessed else min(camera_height_m / math.tan(below), MAX_RANGE_M)
    return rng * np.array([math.cos(bearing), math.sin(bearing)]), guessed


class DeadReckoner:
    """The robot's pose from its executed actions, and the goal guess seen from it."""

    def __init__(self, goal: np.ndarray, guessed: bool, forward_m: float, turn_deg: float):
        self.goal, self.guessed = np.asarray(goal, dtype=np.float64), guessed
        self.forward_m, self.turn = forward_m, math.radians(turn_deg)
        self.xy = np.zeros(2)
        self.yaw = 0.0

    def integrate(self, action: int, collided: bool) -> None:
        """Account for one executed action; `collided` is whether it bumped (then a MoveAhead did not move)."""
        if action == Action.MOVE_AHEAD and not collided:
            self.xy = self.xy + self.forward_m * np.array([math.cos(self.yaw), math.sin(self.yaw)])
        elif action == Action.TURN_LEFT:
            self.yaw += self.turn
        elif action == Action.TURN_RIGHT:
            self.yaw -= self.turn

    def to_goal(self) -> tuple[float, float]:
        """(distance m, bearing rad, left positive) from the robot to the goal guess."""
        d = self.goal - self.xy
        bearing = (math.atan2(d[1], d[0]) - self.yaw + math.pi) % (2 * math.pi) - math.pi
        return float(np.hypot(*d)), bearing

    def features(self) -> np.ndarray:
        """(FEATURES,) float32: the goal in the robot frame (forward, left) and its distance, all / 5 m;
        cos and sin of its bearing; 1 if the range was the fixed guess."""
        dist, bearing = self.to_goal()
        s = FEATURE_SCALE_M
        c, n = math.cos(bearing), math.sin(bearing)
        return np.array([dist * c / s, dist * n / s, dist / s, c, n, float(self.guessed)], np.float32)


def episode_features(goal_pixel, width: int, height: int, camera_height_m: float, hfov_deg: float, forward_m: float,
                     turn_deg: float, executed: np.ndarray, collided: np.ndarray) -> np.ndarray:
    """(T, FEATURES) for one stored episode: row t is what the robot knows before acting at step t.
    `executed[t]` is the action executed at t (-1 for none); `collided[t]` whether the action before t bumped."""
    goal, guessed = goal_guess(tuple(goal_pixel), width, height, camera_height_m, hfov_deg)
    dr = DeadReckoner(goal, guessed, forward_m, turn_deg)
    out = np.empty((len(executed), FEATURES), np.float32)
    for t in range(len(executed)):
        if t:
            dr.integrate(int(executed[t - 1]), bool(collided[t]))
        out[t] = dr.features()
    return out
