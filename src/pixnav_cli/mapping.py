"""A top-down occupancy map built from depth frames, and paths through it.

Shared by the frontier planner (`planner.frontier`: every panorama of an episode goes into one map) and the
map walk (`policy.mapwalk`, not in the paper: each frame the pixel-goal walk sees goes into a map around its
start, and it walks the shortest path on it). A depth frame's pixels are 3-D points: floor points are free,
points at obstacle height are occupied, and each image column is a ray that is free from the camera up to
its nearest obstacle (a laser scan made from depth).

Poses are (x, y, yaw) in the map's frame, yaw counter-clockwise from +x; a frame's camera looks along the
pose's yaw plus the frame's own `angle_deg` (a panorama's view), pitched by the camera's pitch.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np

from pixnav_cli.sim.floor import FLOOR_TOL_M, floor_points

UNKNOWN, FREE, OCCUPIED = 0, 1, 2
#: map cell, metres
CELL_M = 0.1
#: heights above the floor that block the robot, metres (below: floor and clutter it can see over the edge
#: of; above: the ceiling and what hangs from it)
OBSTACLE_MIN_M, OBSTACLE_MAX_M = 0.1, 1.5
#: the robot's own footprint is free wherever it stood, metres (radius)
FOOTPRINT_M = 0.25
#: every Nth pixel of a frame goes into the map (the rays use every column)
PIXEL_STRIDE = 2
#: the 8 neighbours of a cell and the step to each, in cells
NEIGHBOURS = [(di, dj, math.hypot(di, dj)) for di in (-1, 0, 1) for dj in (-1, 0, 1) if di or dj]


@dataclass(frozen=True)
class DepthCamera:
    """What the map needs of a camera (a panorama's `ViewCamera` has the same fields)."""

    height_m: float
    hfov_deg: float
    pitch_rad: float = 0.0  # positive looks up
    near_m: float = 0.05
    far_m: float = 20.0

    @classmethod
    def from_config(cls, camera: Any) -> DepthCamera:
        """From a `CameraConfig` (its pitch in degrees)."""
        return cls(camera.height_m, camera.hfov_deg, math.radians(camera.pitch_deg), camera.near_m, camera.far_m)


def depth_points(depth: np.ndarray, camera: Any, pose, angle_deg: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A depth frame's pixels as points: (x, y, height above the floor), each (H, W), in the pose's frame."""
    height, forward, right = floor_points(depth, camera, camera.pitch_rad)
    yaw = pose[2] + math.radians(angle_deg)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return pose[0] + forward * cy + right * sy, pose[1] + forward * sy - right * cy, height


def valid_depth(depth: np.ndarray, camera: Any) -> np.ndarray:
    return (depth > camera.near_m) & (depth < camera.far_m * 0.99)


def floor_pixels(depth: np.ndarray, height: np.ndarray, camera: Any) -> np.ndarray:
    """The pixels whose 3-D point lies on the floor plane: what an RGB-D robot knows of its floor. (Not the
    simulator's floor mask, which keeps only the floor of the view's main room.)"""
    return valid_depth(depth, camera) & (np.abs(height) < FLOOR_TOL_M + 0.01 * depth)


class OccupancyMap:
    """A top-down grid of UNKNOWN / FREE / OCCUPIED cells, `cell_m` square, `size_m` wide, centred on `origin` (x, y)."""

    def __init__(self, origin: tuple[float, float], cell_m: float = CELL_M, size_m: float = 40.0):
        self.cell_m = cell_m
        self.n = int(round(size_m / cell_m))
        self.x0, self.y0 = origin[0] - size_m / 2, origin[1] - size_m / 2
        self.grid = np.full((self.n, self.n), UNKNOWN, np.uint8)  # [row = y, col = x]

    def cells(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(rows, cols, inside) of world points."""
        c = np.floor((np.asarray(x) - self.x0) / self.cell_m).astype(int)
        r = np.floor((np.asarray(y) - self.y0) / self.cell_m).astype(int)
        inside = (r >= 0) & (r < self.n) & (c >= 0) & (c < self.n)
        return r, c, inside

    def centre(self, r: int, c: int) -> np.ndarray:
        return np.array([self.x0 + (c + 0.5) * self.cell_m, self.y0 + (r + 0.5) * self.cell_m])

    def mark(self, x: np.ndarray, y: np.ndarray, value: int, *, keep_occupied: bool = False) -> None:
        r, c, inside = self.cells(x, y)
        r, c = r[inside], c[inside]
        if keep_occupied:
            keep = self.grid[r, c] != OCCUPIED
            r, c = r[keep], c[keep]
        self.grid[r, c] = value

    def integrate_depth(self, depth: np.ndarray, camera: Any, pose, angle_deg: float = 0.0,
                        max_range_m: float | None = None, obstacle_min_m: float = OBSTACLE_MIN_M) -> None:
        """Add one depth frame seen from `pose` (its camera turned `angle_deg` from the pose's yaw). Points
        farther than `max_range_m` (None: any) are left out, and points below `obstacle_min_m` block nothing:
        an estimated depth is unsure far away, and its floor errors lift floor points."""
        x, y, h = depth_points(depth, camera, pose, angle_deg)
        ok = valid_depth(depth, camera)
        if max_range_m is not None:
            ok &= np.hypot(x - pose[0], y - pose[1]) <= max_range_m
        floor = ok & floor_pixels(depth, h, camera)
        blocked = ok & (h > obstacle_min_m) & (h < OBSTACLE_MAX_M)
        self._carve_rays(depth, camera, pose, angle_deg, x, y, floor, blocked)
        s = (slice(None, None, PIXEL_STRIDE), slice(None, None, PIXEL_STRIDE))
        self.mark(x[s][floor[s]], y[s][floor[s]], FREE, keep_occupied=True)
        self.mark(x[blocked], y[blocked], OCCUPIED)

    def free_footprint(self, x: float, y: float) -> None:
        """Where the robot stands is free."""
        self.mark(*self._disk(x, y, FOOTPRINT_M), FREE)

    def _carve_rays(self, depth, camera, pose, angle_deg, x, y, floor, blocked) -> None:
        """Each image column as a ray: free from the robot to the nearest obstacle point in that column (or
        to its farthest floor point when the column shows no obstacle)."""
        dist = np.hypot(x - pose[0], y - pose[1])
        reach = np.where(blocked, dist, np.inf).min(axis=0)  # per column
        floor_far = np.where(floor, dist, 0.0).max(axis=0)
        reach = np.where(np.isfinite(reach), reach - self.cell_m, floor_far)
        w = depth.shape[1]
        f = (w / 2) / math.tan(math.radians(camera.hfov_deg) / 2)
        bearing = pose[2] + math.radians(angle_deg) - np.arctan((np.arange(w) - (w - 1) / 2) / f)
        steps = np.arange(0.0, float(reach.max(initial=0.0)), self.cell_m / 2)
        if steps.size == 0:
            return
        along = steps[None, :] <= reach[:, None]  # (W, S)
        rx = pose[0] + steps[None, :] * np.cos(bearing)[:, None]
        ry = pose[1] + steps[None, :] * np.sin(bearing)[:, None]
        self.mark(rx[along], ry[along], FREE, keep_occupied=True)

    def _disk(self, x: float, y: float, radius: float) -> tuple[np.ndarray, np.ndarray]:
        g = np.arange(-radius, radius + 1e-9, self.cell_m / 2)
        gx, gy = np.meshgrid(g, g)
        inside = np.hypot(gx, gy) <= radius
        return x + gx[inside], y + gy[inside]

    def path_steps(self, start: tuple[float, float]) -> np.ndarray:
        """Steps (8-connected, one per cell) from `start` to every free cell through free cells; -1 where
        there is no such path. Breadth first."""
        r, c, inside = self.cells(np.array([start[0]]), np.array([start[1]]))
        steps = np.full(self.grid.shape, -1, np.int32)
        if not inside[0]:
            return steps
        free = self.grid == FREE
        r0, c0 = int(r[0]), int(c[0])
        free[r0, c0] = True
        steps[r0, c0] = 0
        queue = deque([(r0, c0)])
        while queue:
            i, j = queue.popleft()
            d = steps[i, j] + 1
            for a in (i - 1, i, i + 1):
                for b in (j - 1, j, j + 1):
                    if 0 <= a < self.n and 0 <= b < self.n and free[a, b] and steps[a, b] < 0:
                        steps[a, b] = d
                        queue.append((a, b))
        return steps


def distance_field(passable: np.ndarray, sources: np.ndarray) -> np.ndarray:
    """Path length in cells (8-connected, diagonals sqrt 2) from the `sources` cells to every `passable` cell
    through passable cells; inf where none. Relaxed with whole-array minima until nothing changes, which
    for the few thousand cells of a walk's window is faster than a queue in Python."""
    dist = np.where(sources & passable, 0.0, np.inf)
    big = np.full((dist.shape[0] + 2, dist.shape[1] + 2), np.inf)
    while True:
        big[1:-1, 1:-1] = dist
        best = dist
        for di, dj, step in NEIGHBOURS:
            best = np.minimum(best, big[1 + di:big.shape[0] - 1 + di, 1 + dj:big.shape[1] - 1 + dj] + step)
        best = np.where(passable, best, np.inf)
        if np.array_equal(best, dist):
            return dist
        dist = best
