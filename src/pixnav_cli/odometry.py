"""Dead reckoning from the goal pixel and one's own actions: no depth, no map, no true pose.

From the camera calibration and the goal pixel in the first frame, `goal_guess` places the goal on the
floor plane (the pixel's ray meets a flat floor; a fixed range for pixels at or above the horizon).
`DeadReckoner` then integrates the executed actions (a MoveAhead that collided is taken not to have
moved) and says where that guess lies from the robot now. `GuessWalker` walks to it: the heuristic policy,
and what a learned model hands over to when it is lost (`model.runner.handover_after`, not in the paper);
with `model.dead_reckoning` (not in the paper) the learned policy sees the same vector on every token.
"""

from __future__ import annotations

import math

import numpy as np

from pixnav_cli.actions import Action
from pixnav_cli.errors import InputError

#: range assumed for a goal pixel at or above the horizon, metres
DEFAULT_RANGE_M = 3.0
#: the farthest floor-plane guess, metres
MAX_RANGE_M = 6.0
#: the goal guess counts as reached this close, metres (the heuristic's Stop)
ARRIVE_M = 0.6
#: a bump while facing the goal guess counts as arrival once this share of its range is left
ARRIVE_FRACTION = 0.5
#: most turns of one sidestep after a bump
SIDESTEP_MAX_TURNS = 5
#: walked toward a fixed-range guess before one may take it as reached, metres
GUESSED_ARRIVE_WALK_M = 1.0
#: bumps this close to each other (dead-reckoned) count as the same spot for GuessWalker's bump_stop, metres
SAME_SPOT_M = 0.3
#: the heuristic policy's bump_stop when model.runner.walk_bump_stop is unset: chosen on train-split houses
#: (strict, 100 episodes per level: off 60 / 37 %, 2: 79 / 37 %, 3: 78 / 38 %, 4: 75 / 38 % at 1-3 / 3-5 m)
HEURISTIC_BUMP_STOP = 3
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


def goal_from_depth(goal_pixel: tuple[float, float], depth_m: np.ndarray, hfov_deg: float) -> np.ndarray:
    """The goal's (x, y) in the start frame (as `goal_guess`) from the first frame's z-depth (H, W) in metres:
    the goal pixel's ray at its measured depth (the median of the 3x3 pixels around it, so one pixel on an
    edge does not throw the range), not a floor intersection. Not in the paper: for a robot with a depth
    camera (the `heuristic-depth` baseline)."""
    h, w = depth_m.shape
    f = (w / 2) / math.tan(math.radians(hfov_deg) / 2)
    u, v = goal_pixel
    c, r = min(max(int(round(u)), 0), w - 1), min(max(int(round(v)), 0), h - 1)
    z = float(np.median(depth_m[max(r - 1, 0):r + 2, max(c - 1, 0):c + 2]))
    if not math.isfinite(z) or z <= 0:
        raise InputError(f"no depth at the goal pixel ({u:.0f}, {v:.0f}): got {z}; give a depth frame with a valid "
                         "range there, or use the RGB heuristic")
    return np.array([z, -(u - (w - 1) / 2) / f * z])  # forward, left (a level camera: z-depth is the forward distance)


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


class BumpSpots:
    """The dead-reckoned spots of the bumps so far, for a walk's `bump_stop` N (not in the paper): a bump with N
    earlier ones within SAME_SPOT_M of it means the walk keeps coming back to the same obstacle."""

    def __init__(self, bump_stop: int | None):
        self.bump_stop = bump_stop or None  # 0 = off, as None
        self.spots: list[np.ndarray] = []

    def again(self, here: np.ndarray) -> bool:
        """Record a bump at `here`; whether it is the one that makes N at the same spot (False with no bump_stop)."""
        here = np.asarray(here, np.float64).copy()
        earlier = sum(float(np.hypot(*(here - p))) <= SAME_SPOT_M for p in self.spots)
        self.spots.append(here)
        return bool(self.bump_stop) and earlier >= self.bump_stop


class GuessWalker:
    """Walks to the goal guess by dead reckoning alone: the heuristic policy's decisions, which a learned
    model's runner can also hand over to (`model.runner.handover_after`).

    It turns toward the guess and walks; it stops when the guess is within ARRIVE_M, or on a bump while
    facing the guess with at most ARRIVE_FRACTION of its range left (for a fixed-range guess: after walking
    GUESSED_ARRIVE_WALK_M), because goals lie on surfaces. Other bumps make it sidestep: turns toward the
    guess's side, one more for each bump that did not get it free (up to SIDESTEP_MAX_TURNS), then two
    steps ahead. Three free steps ahead in a row reset the bump count. With `bump_stop` N (not in the
    paper) it also stops at a bump with N earlier bumps within SAME_SPOT_M of it: the sidestep has led it
    back to the same obstacle, which for a goal on furniture is the goal's own (the floor-plane range is
    too long there, so the guess is never reached). Call `observe` with each executed action, then
    `decide`."""

    FREE_MOVES_RESET = 3

    def __init__(self, goal: np.ndarray, guessed: bool, forward_m: float, turn_deg: float, bump_stop: int | None = None):
        self.reckoner = DeadReckoner(goal, guessed, forward_m, turn_deg)
        self.range0 = float(np.hypot(*goal))
        self.bumps, self.free_moves = 0, 0
        self.arrived = False
        self.queue: list[Action] = []
        self.spots = BumpSpots(bump_stop)

    @property
    def bump_stop(self) -> int | None:
        return self.spots.bump_stop

    def observe(self, action: int, collided: bool) -> None:
        """Account for the executed `action` and whether it collided."""
        self.reckoner.integrate(action, collided)
        self.arrived = False
        if action != Action.MOVE_AHEAD:
            return
        if not collided:
            self.free_moves += 1
            if self.free_moves >= self.FREE_MOVES_RESET:
                self.bumps = 0
            return
        dist, bearing = self.reckoner.to_goal()
        near = dist <= ARRIVE_FRACTION * self.range0 or (self.reckoner.guessed and self.range0 - dist >= GUESSED_ARRIVE_WALK_M)
        self.arrived = abs(bearing) <= self.reckoner.turn and near
        if not self.arrived and self.bump_stop:
            self.arrived = self.spots.again(self.reckoner.xy)
        if not self.arrived:  # sidestep, wider after each bump that did not get it free
            self.bumps, self.free_moves = self.bumps + 1, 0
            side = Action.TURN_LEFT if bearing >= 0 else Action.TURN_RIGHT
            self.queue = [side] * min(1 + self.bumps, SIDESTEP_MAX_TURNS) + [Action.MOVE_AHEAD, Action.MOVE_AHEAD]

    def decide(self) -> Action:
        dist, bearing = self.reckoner.to_goal()
        if dist <= ARRIVE_M or self.arrived:
            return Action.STOP
        if self.queue:
            return self.queue.pop(0)
        if abs(bearing) > self.reckoner.turn / 2:
            return Action.TURN_LEFT if bearing > 0 else Action.TURN_RIGHT
        return Action.MOVE_AHEAD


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
