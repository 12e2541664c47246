"""`ShortestPathExpert`: the oracle that labels pixel-goal episodes with the six discrete actions.

Habitat's `ShortestPathFollower` steers toward the next point of a continuous path and is known to get
stuck in corners and to oscillate between TurnLeft and TurnRight. This expert instead plans on the
*action lattice*: for each of the headings reachable by whole turns it asks where one MoveAhead would
land and scores it as ``turns + 1 + geodesic_after / forward_m`` (a step count), using the exact
geodesic distance field of the goal. Turning toward the best heading is consistent from one step to
the next (the position does not change while turning), so it cannot oscillate; a blocked move is never
chosen, so it cannot bump. Residual failures (no heading makes progress, a repeated state, no progress
for many steps) are detected and reported so the episode can be discarded and counted.

Near the end it uses LookDown/LookUp to keep the goal point in frame, and it stops once the geodesic
distance to the goal target is within the stop distance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pixnav_cli.actions import Action
from pixnav_cli.config import PixnavConfig
from pixnav_cli.sim.camera import AgentPose, project


class ExpertFailure(Exception):
    """The expert cannot make progress: the episode should be discarded (reason in `.reason`)."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


@dataclass
class ExpertSettings:
    stop_distance_m: float  # stop once the geodesic distance to the target is at most this
    near_end_m: float = 2.0  # pitch adjustments only this close to the goal
    max_final_turns: int = 3  # turns allowed after reaching the stop distance (to face the goal)
    stall_steps: int = 16  # steps without geodesic progress before declaring the expert stuck
    view_margin_px: float = 4.0
    # Dijkstra from the goal stops here (None: the whole house). Every value it reaches is exact; the first
    # lookup that lands on a navigable cell beyond it switches to the whole field, so decisions never differ
    field_limit_m: float | None = None


def field_at_many(grid, field: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Geodesic distances at continuous points (N, 2): each cell's value plus the offset to its centre."""
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    ij = np.floor((xy - grid.origin) / grid.cell_m).astype(np.int64)[:, ::-1]  # (N, 2) row, col
    h, w = field.shape
    inside = (ij[:, 0] >= 0) & (ij[:, 0] < h) & (ij[:, 1] >= 0) & (ij[:, 1] < w)
    out = np.full(len(xy), np.inf)
    r, c = ij[inside, 0], ij[inside, 1]
    centres = grid.origin + (np.stack([c, r], axis=1) + 0.5) * grid.cell_m
    out[inside] = field[r, c] + np.linalg.norm(xy[inside] - centres, axis=1)  # inf stays inf
    return out


class ShortestPathExpert:
    """Greedy action-lattice follower of a goal's geodesic distance field. Call :meth:`act` each step."""

    def __init__(self, grid, goal_target: np.ndarray, goal_point: np.ndarray, cfg: PixnavConfig, settings: ExpertSettings):
        self.grid = grid
        self.goal_target = np.asarray(goal_target, dtype=np.float64)
        self.goal_point = np.asarray(goal_point, dtype=np.float64)
        self.cfg = cfg
        self.s = settings
        self.field = grid.distance_field(self.goal_target, limit_m=settings.field_limit_m)
        self._bounded = settings.field_limit_m is not None
        self._seen: set[tuple] = set()
        self._best = math.inf
        self._since_best = 0
        self._final_turns = 0

    def geodesic(self, xy) -> float:
        """Geodesic distance (m) from a point to the goal target; inf if unreachable."""
        return float(self._field_at(xy)[0])

    def _field_at(self, xy) -> np.ndarray:
        """field_at_many on the goal's field; a bounded field is replaced by the whole one the first time a
        point on a navigable cell reads inf (it may lie beyond the bound rather than be unreachable)."""
        vals = field_at_many(self.grid, self.field, xy)
        if self._bounded:
            far = ~np.isfinite(vals)
            if far.any() and self.grid.is_navigable(np.asarray(xy, dtype=np.float64).reshape(-1, 2)[far]).any():
                self.field = self.grid.distance_field(self.goal_target)
                self._bounded = False
                vals = field_at_many(self.grid, self.field, xy)
        return vals

    # -- the decision --------------------------------------------------------------------------------
    def label(self, pose: AgentPose) -> Action:
        """The expert's action at `pose` as if its episode started there (no memory of earlier states):
        what DAgger asks at a state the learner visited."""
        self._seen, self._best, self._since_best, self._final_turns = set(), math.inf, 0, 0
        return self.act(pose)

    def act(self, pose: AgentPose) -> Action:
        g = self._check_progress(pose)
        if not math.isfinite(g):
            raise ExpertFailure("unreachable")
        if g <= self.s.stop_distance_m:
            return self._final_action(pose)
        look = self._pitch_action(pose, g)
        if look is not None:
            return look
        return self._move_action(pose)

    def _move_action(self, pose: AgentPose) -> Action:
        turn = math.radians(self.cfg.actions.turn_deg)
        fwd = self.cfg.actions.forward_m
        n = max(1, round(2 * math.pi / turn))
        here = np.array([pose.x, pose.y])
        ks = np.arange(-(n // 2) + 1, n // 2 + 1)  # k > 0 turns left (yaw +)
        yaws = pose.yaw + ks * turn
        dests = here + fwd * np.stack([np.cos(yaws), np.sin(yaws)], axis=1)  # (K, 2)
        # one lookup for the destinations and the probes around each (K + K * 24 points)
        probes = (dests[:, None, :] + 0.25 * self._DIRS[None]).reshape(-1, 2)
        vals = self._field_at(np.concatenate([dests, probes]))
        after, around = vals[: len(dests)], vals[len(dests):].reshape(len(dests), -1)  # (K,), (K, 24)
        free = self.grid.segments_free(here, dests) & np.isfinite(after)
        if not free.any():
            raise ExpertFailure("cornered")
        # steps to go: the turns now, this move, then the distance left and the turns still needed there
        # to face downhill (without that last term, walking on while facing away looks cheap)
        cost = np.abs(ks) + 1 + after / fwd + self._turns_needed(after, around, yaws, turn) + 1e-3 * np.abs(ks)
        best_k = int(ks[np.argmin(np.where(free, cost, np.inf))])
        if best_k == 0:
            return Action.MOVE_AHEAD
        return Action.TURN_LEFT if best_k > 0 else Action.TURN_RIGHT

    _DIRS = np.stack([np.cos(np.linspace(0, 2 * np.pi, 24, endpoint=False)), np.sin(np.linspace(0, 2 * np.pi, 24, endpoint=False))], 1)
    _ANGLES = np.linspace(0, 2 * np.pi, 24, endpoint=False)

    def _turns_needed(self, here: np.ndarray, around: np.ndarray, yaw: np.ndarray, turn: float) -> np.ndarray:
        """(K,) whole turns from each `yaw` to the steepest-descent direction of the distance field at K points,
        given the field there (`here`, (K,)) and 0.25 m away in the 24 directions of `_DIRS` (`around`, (K, 24))."""
        best = self._ANGLES[np.argmin(around, axis=1)]
        diff = np.abs((best - yaw + math.pi) % (2 * math.pi) - math.pi)
        turns = np.round(diff / turn)
        turns[~np.isfinite(around).any(axis=1) | (here <= self.s.stop_distance_m)] = 0.0
        return turns

    def _goal_in_image(self, pose: AgentPose) -> tuple[float, float, float]:
        uv, z = project(self.goal_point[None], pose, self.cfg.camera)
        return float(uv[0, 0]), float(uv[0, 1]), float(z[0])

    def _bearing(self, pose: AgentPose) -> float:
        dx, dy = self.goal_point[0] - pose.x, self.goal_point[1] - pose.y
        return (math.atan2(dy, dx) - pose.yaw + math.pi) % (2 * math.pi) - math.pi

    def _pitch_action(self, pose: AgentPose, g: float) -> Action | None:
        """LookDown/LookUp when the goal is within the horizontal view but leaves the frame vertically."""
        if g > self.s.near_end_m:
            return None
        cam, act = self.cfg.camera, self.cfg.actions
        if abs(self._bearing(pose)) > math.radians(cam.hfov_deg) / 2:
            return None
        _, v, z = self._goal_in_image(pose)
        tilt = math.radians(act.tilt_deg)
        m = self.s.view_margin_px
        below = z <= 0 or v > cam.height - 1 - m
        above = z > 0 and v < m
        if below and pose.pitch - tilt >= math.radians(act.min_pitch_deg) - 1e-6:
            return Action.LOOK_DOWN
        if above and pose.pitch + tilt <= math.radians(act.max_pitch_deg) + 1e-6:
            return Action.LOOK_UP
        return None

    def _final_action(self, pose: AgentPose) -> Action:
        """Inside the stop distance: face the goal (a few turns at most), fix the pitch, then Stop."""
        half_fov = math.radians(self.cfg.camera.hfov_deg) / 2
        bearing = self._bearing(pose)
        if abs(bearing) > half_fov * 0.8 and self._final_turns < self.s.max_final_turns:
            self._final_turns += 1
            return Action.TURN_LEFT if bearing > 0 else Action.TURN_RIGHT
        look = self._pitch_action(pose, 0.0)
        if look is not None:
            return look
        return Action.STOP

    def _check_progress(self, pose: AgentPose) -> float:
        """Raise on a repeated state or a stall; returns the geodesic distance at `pose`."""
        cell = self.grid.cell_m
        key = (
            round(pose.x / cell),
            round(pose.y / cell),
            round((pose.yaw % (2 * math.pi)) / math.radians(self.cfg.actions.turn_deg)) % 360,
            round(pose.pitch / math.radians(self.cfg.actions.tilt_deg)),
        )
        if key in self._seen:
            raise ExpertFailure("oscillation")
        self._seen.add(key)
        g = self.geodesic((pose.x, pose.y))
        if g < self._best - 1e-6:
            self._best, self._since_best = g, 0
        else:
            self._since_best += 1
            if self._since_best > self.s.stall_steps:
                raise ExpertFailure("stuck")
        return g
