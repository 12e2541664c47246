"""The map walk (not in the paper; issue #29): the heuristic's walk to the goal, planned on a map of what it saw.

The heuristic (`odometry.GuessWalker`) walks straight at its goal guess and learns of furniture only by
bumping into it; most of its failures end in a Stop beside the first obstacle. `MapWalker` puts every frame's
depth into an occupancy map around the start (`mapping.OccupancyMap`, in the dead-reckoned frame of its own
actions), grows the obstacles by the robot's radius, and walks the shortest path through what is not known
to be blocked (unknown counts as passable) toward the cells nearest the goal it can stand on. A bump marks
the cell ahead blocked, and the path goes around. The depth is the camera's (a robot with a depth camera) or
an estimator's, from the RGB frame (`model.runner.depth_estimator`: then the walk is RGB only).

It stops within STOP_PATH_M, by the map's shortest path, of the goal region: the passable cells no more than
REGION_SLACK_M farther from the goal than the nearest passable cell (a goal on furniture is reached from beside
it). The path, not the straight line, because success is judged by the path: a goal 0.6 m away across a table
is reached round the table. It also stops at a bump with the goal within NEAR_BUMP_M, or at a spot it bumped
into `bump_stop` times before (the heuristic's rule). Where the grown obstacles close the way it plans again
with them grown one cell less (a doorway the growth closed), and where the map leaves no path at all (a wrong
depth can wall it in) it walks as the heuristic does, with the heuristic's rules. Its rules and constants were
chosen on train houses. Every Stop says in the report's `policy_note` which rule made it.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from pixnav_cli.actions import Action
from pixnav_cli.mapping import CELL_M, OBSTACLE_MIN_M, OCCUPIED, OccupancyMap, distance_field
from pixnav_cli.odometry import BumpSpots, DeadReckoner, GuessWalker

#: the map spans the goal's range plus this on every side of the start, metres
MARGIN_M = 2.5
#: it stops this close to the goal region by the map's shortest path, metres (chosen on train houses, strict, 200
#: per level, seed 11: 0.5 86.0 / 69.0 %, 0.3 89.0 / 72.0, 0.1 89.0 / 72.0 at 1-3 / 3-5 m)
STOP_PATH_M = 0.3
#: the planner's window: the robot, the goal and this much around them, metres
WINDOW_MARGIN_M = 1.5
#: the goal region: passable cells at most this much farther from the goal than the nearest one, metres
REGION_SLACK_M = 0.15
#: the path is followed toward its point this far ahead, metres
LOOKAHEAD_M = 0.5
#: a bump blocks the cells this far ahead of the robot's centre, beyond its radius, metres
BUMP_AHEAD_M = 0.1
#: a bump with the goal this close is arrival (it is the goal's furniture, or what stands at it), metres
NEAR_BUMP_M = 0.8
#: depth beyond this is left out of the map, metres
MAX_RANGE_M = 4.0
#: for an estimated depth (model.runner.depth_estimator): a shorter range, and points below this height block
#: nothing, metres. Its relative error (11-13 % on val) lifts floor points by up to 0.13 x the camera's height,
#: and is larger far away. Chosen on train houses (strict, 100 per level, seed 11, the 5,000-step estimator
#: scripts/map-walk.sh first trained; it now trains 15,000): 4.0 m / 0.1 m 74 / 28 % at 1-3 / 3-5 m,
#: 4.0 / 0.3 76 / 35, 4.0 / 0.45 78 / 39, 2.5 / 0.3 79 / 47, 2.5 / 0.45 77 / 48 (the first three with the
#: estimator at 3,500 of its 5,000 steps)
ESTIMATED_RANGE_M, ESTIMATED_OBSTACLE_MIN_M = 2.5, 0.3


def map_limits(estimated: bool) -> dict:
    """MapWalker's range and lowest blocking height (its keyword arguments): the camera's, or an estimated depth's."""
    if estimated:
        return {"max_range_m": ESTIMATED_RANGE_M, "obstacle_min_m": ESTIMATED_OBSTACLE_MIN_M}
    return {"max_range_m": MAX_RANGE_M, "obstacle_min_m": OBSTACLE_MIN_M}


class MapWalker:
    """Walks to `goal` (x, y in the start frame) on a map of the frames it is shown. Call `see` with each
    frame's depth, `observe` with each executed action, then `decide`."""

    def __init__(self, goal: np.ndarray, guessed: bool, camera: Any, forward_m: float, turn_deg: float,
                 radius_m: float, bump_stop: int | None = None, max_range_m: float = MAX_RANGE_M,
                 obstacle_min_m: float = OBSTACLE_MIN_M):
        self.camera, self.radius_m, self.max_range_m, self.obstacle_min_m = camera, radius_m, max_range_m, obstacle_min_m
        self.reckoner = DeadReckoner(goal, guessed, forward_m, turn_deg)
        self.fallback = GuessWalker(goal, guessed, forward_m, turn_deg, bump_stop=bump_stop)
        self.map = OccupancyMap((0.0, 0.0), CELL_M, 2 * (float(np.hypot(*goal)) + MARGIN_M))
        self.inflate = int(math.ceil(radius_m / CELL_M))
        self.bumps = np.zeros_like(self.map.grid, bool)  # cells a bump blocked: no later frame frees them
        self.bumped = self.stuck = False
        self.spots = BumpSpots(bump_stop)
        self.why: str | None = None  # why it stopped (the report's policy_note)

    def pose(self) -> tuple[float, float, float]:
        return float(self.reckoner.xy[0]), float(self.reckoner.xy[1]), self.reckoner.yaw

    def see(self, depth: np.ndarray) -> None:
        """Add the frame seen from here (z-depth (H, W), metres) to the map."""
        pose = self.pose()
        self.map.integrate_depth(np.asarray(depth, np.float32), self.camera, pose, max_range_m=self.max_range_m,
                                 obstacle_min_m=self.obstacle_min_m)
        self.map.free_footprint(pose[0], pose[1])

    def observe(self, action: int, collided: bool) -> None:
        """Account for the executed `action`; a MoveAhead that bumped blocks the cells just ahead."""
        self.reckoner.integrate(action, collided)
        self.fallback.observe(action, collided)
        self.bumped = action == Action.MOVE_AHEAD and collided
        if self.bumped:
            x, y, yaw = self.pose()
            ahead = self.radius_m + BUMP_AHEAD_M
            side = np.linspace(-self.radius_m, self.radius_m, 5)
            r, c, inside = self.map.cells(x + ahead * math.cos(yaw) - side * math.sin(yaw),
                                          y + ahead * math.sin(yaw) + side * math.cos(yaw))
            self.bumps[r[inside], c[inside]] = True
            self.stuck = self.spots.again(self.reckoner.xy)

    def decide(self) -> Action:
        dist, _ = self.reckoner.to_goal()
        if self.bumped and dist <= NEAR_BUMP_M:
            return self._stop(f"a bump {dist:.2f} m from the goal")
        if self.bumped and self.stuck:
            return self._stop(f"a bump at a spot bumped {self.spots.bump_stop} times before")
        plan = self._plan()
        if plan is None:
            action = self.fallback.decide()
            return self._stop("the heuristic's rules (no path on the map)") if action == Action.STOP else action
        if plan == "arrived":
            return self._stop(f"{STOP_PATH_M} m or less by the map from the goal region, {dist:.2f} m from the goal")
        x, y, yaw = self.pose()
        bearing = (math.atan2(plan[1] - y, plan[0] - x) - yaw + math.pi) % (2 * math.pi) - math.pi
        if abs(bearing) > self.reckoner.turn / 2 or self.bumped:  # never straight back into what it just hit
            return Action.TURN_LEFT if bearing >= 0 else Action.TURN_RIGHT
        return Action.MOVE_AHEAD

    def _stop(self, why: str) -> Action:
        gx, gy = self.reckoner.goal
        self.why = f"stop: {why} (placed at {math.hypot(gx, gy):.2f} m, {math.degrees(math.atan2(gy, gx)):.0f} deg from the start)"
        return Action.STOP

    def _plan(self):
        """The point to head for (x, y), "arrived" near the goal region, or None where the map has no path: with the
        obstacles grown by the robot's radius, and where that closes the way, by one cell less (chosen on train
        houses, strict, 200 per level, seed 11: 89.0 / 72.0 % at 1-3 / 3-5 m without the second try, 89.0 / 79.0
        with it, 88.0 / 76.5 with a third at no growth)."""
        for inflate in sorted({self.inflate, max(self.inflate - 1, 1)}, reverse=True):
            plan = self._plan_with(inflate)
            if plan is not None:
                return plan
        return None

    def _plan_with(self, inflate: int):
        occ, (x, y, _) = self.map, self.pose()
        gx, gy = self.reckoner.goal
        lo = np.array([min(x, gx), min(y, gy)]) - WINDOW_MARGIN_M
        hi = np.array([max(x, gx), max(y, gy)]) + WINDOW_MARGIN_M
        (r0, r1), (c0, c1), _ = occ.cells(np.array([lo[0], hi[0]]), np.array([lo[1], hi[1]]))
        r0, c0 = max(int(r0), 0), max(int(c0), 0)
        r1, c1 = min(int(r1) + 1, occ.n), min(int(c1) + 1, occ.n)
        window = occ.grid[r0:r1, c0:c1]
        blocked = _grow((window == OCCUPIED) | self.bumps[r0:r1, c0:c1], inflate)
        rr, rc, inside = occ.cells(np.array([x]), np.array([y]))
        if not inside[0]:
            return None  # walked off its map (it spans the goal's range and MARGIN_M around the start)
        rr, rc = int(rr[0]) - r0, int(rc[0]) - c0
        rows, cols = np.mgrid[0:window.shape[0], 0:window.shape[1]]
        blocked &= np.hypot(rows - rr, cols - rc) > inflate - 1  # where it stands, it fits
        passable = ~blocked
        cx, cy = occ.x0 + (c0 + cols + 0.5) * CELL_M, occ.y0 + (r0 + rows + 0.5) * CELL_M
        to_goal = np.hypot(cx - gx, cy - gy)
        if not passable.any():
            return None
        nearest = float(to_goal[passable].min())
        region = passable & (to_goal <= nearest + REGION_SLACK_M)
        field = distance_field(passable, region)
        if not math.isfinite(field[rr, rc]):
            return None
        if field[rr, rc] * CELL_M <= STOP_PATH_M:
            return "arrived"
        cost = field + 1e-3 * to_goal  # equal path lengths (there are many on a grid): the one nearer the goal
        i, j = rr, rc
        for _ in range(int(round(LOOKAHEAD_M / CELL_M))):  # down the field toward the region
            if field[i, j] == 0:
                break
            i, j = min(((a, b) for a in (i - 1, i, i + 1) for b in (j - 1, j, j + 1)
                        if 0 <= a < field.shape[0] and 0 <= b < field.shape[1]), key=lambda ab: cost[ab])
        return float(cx[i, j]), float(cy[i, j])


def _grow(mask: np.ndarray, cells: int) -> np.ndarray:
    """`mask` dilated by a disk of `cells` radius."""
    if cells <= 0 or not mask.any():
        return mask.copy()
    import cv2

    k = 2 * cells + 1
    disk = (np.hypot(*np.mgrid[-cells:cells + 1, -cells:cells + 1]) <= cells).astype(np.uint8)
    return cv2.dilate(mask.astype(np.uint8), disk.reshape(k, k)).astype(bool)
