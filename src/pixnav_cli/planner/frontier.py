"""The frontier planner (`objectnav.planner: frontier`): classical exploration, no model and no priors.

Yamauchi's frontier exploration (1997) as a pixel-goal planner:
1. every panorama's depth goes into one top-down occupancy map of the episode (`OccupancyMap`): floor
   points are free, points at obstacle height are occupied, and each image column is a ray that is free
   from the robot up to its nearest obstacle (a laser scan made from depth);
2. frontiers are free cells next to unknown ones, grouped into connected pieces (`frontiers`);
3. the nearest piece by path length through known free space wins; the pixel goal is the floor pixel of a
   panorama view that lies farthest along the path to it (`FrontierPlanner`). A
   frontier chosen once is given up afterwards (within TRIED_RADIUS_M), so the robot does not return to a
   gap it cannot see through.
The low-level policy walks there like to any plan. When perception sees the target, the planner goes to it
by the `prior` planner's rule for a target in sight, so the two differ only in where they explore.

The map lives in the episode's `PlanMemory` (`memory.occupancy`), in the frame of the panorama poses (the
simulator's, or a robot's odometry). A panorama without depth or without its camera cannot be mapped: the
planner says so.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from pixnav_cli import mapping
from pixnav_cli.config.planner import PlannerConfig
from pixnav_cli.errors import InputError
from pixnav_cli.mapping import CELL_M, FREE, OCCUPIED, UNKNOWN, depth_points, floor_pixels  # noqa: F401  (OCCUPIED: the map's values, re-exported)
from pixnav_cli.planner.planners import PriorPlanner, cluster_by_adjacency, register_planner
from pixnav_cli.planner.priors import mentions
from pixnav_cli.planner.session import LLMSession
from pixnav_cli.planner.types import Decision, Panorama, PixelDecision, PlanMemory, RoomGraph, Summary, View

#: the map spans SIZE_M around the first panorama, metres
SIZE_M = 40.0
#: frontier pieces smaller than this many cells are noise (a gap between two wall points)
MIN_FRONTIER_CELLS = 4
#: frontier cells this close to the robot (path length) are where it already is, metres
MIN_FRONTIER_DISTANCE_M = 0.5
#: a frontier cell this close to one chosen before is given up: what hides behind it (under a table, behind
#: a chair) is not seen from where the robot can stand, metres
TRIED_RADIUS_M = 1.0


def view_points(view: View, camera: Any, pose: list[float]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One view's depth as world points: (x, y, height) per pixel, each (H, W), in the panorama pose's frame."""
    return depth_points(view.depth, camera, pose, view.angle_deg)


def floor_of(view: View, height: np.ndarray, camera: Any) -> np.ndarray:
    """The pixels of a view whose 3-D point lies on the floor plane (`mapping.floor_pixels`)."""
    return floor_pixels(view.depth, height, camera)


def check_mappable(panorama: Panorama) -> None:
    """Refuse a panorama the map cannot use (no depth, camera or pose), with the fix."""
    if panorama.camera is None or panorama.pose is None or any(v.depth is None for v in panorama.views):
        raise InputError("the frontier planner maps depth: it needs panoramas with depth, the camera and the "
                         "robot's pose (the simulator's, or an RGB-D robot's); use --planner prior for images")


class OccupancyMap(mapping.OccupancyMap):
    """The episode's map (`mapping.OccupancyMap`, SIZE_M wide), the panorama it took last, and the frontiers
    chosen so far."""

    def __init__(self, origin: tuple[float, float], cell_m: float = CELL_M, size_m: float = SIZE_M):
        super().__init__(origin, cell_m, size_m)
        self.last_pose: list[float] | None = None  # the pose of the panorama integrated last
        self.tried: list[np.ndarray] = []  # frontier cells chosen before, (x, y)

    def integrate(self, panorama: Panorama) -> None:
        """Add every view of a panorama (its depth, its camera, its pose) to the map. A panorama from the pose
        integrated last is in the map already (the agent asks again with views withheld)."""
        check_mappable(panorama)
        camera, pose = panorama.camera, panorama.pose
        if pose == self.last_pose:
            return
        for view in panorama.views:
            self.integrate_depth(view.depth, camera, pose, view.angle_deg)
        self.free_footprint(pose[0], pose[1])
        self.last_pose = list(pose)

    def frontier_mask(self) -> np.ndarray:
        """Free cells with an unknown 4-neighbour."""
        unknown = self.grid == UNKNOWN
        near = np.zeros_like(unknown)
        near[1:, :] |= unknown[:-1, :]
        near[:-1, :] |= unknown[1:, :]
        near[:, 1:] |= unknown[:, :-1]
        near[:, :-1] |= unknown[:, 1:]
        return (self.grid == FREE) & near


def path_back(steps: np.ndarray, cell: tuple[int, int]) -> list[tuple[int, int]]:
    """The cells from `cell` back to the start of `steps` (each one step nearer), `cell` first."""
    path, (i, j) = [cell], cell
    while steps[i, j] > 0:
        i, j = next((a, b) for a in (i - 1, i, i + 1) for b in (j - 1, j, j + 1)
                    if 0 <= a < steps.shape[0] and 0 <= b < steps.shape[1] and steps[a, b] == steps[i, j] - 1)
        path.append((i, j))
    return path


def frontiers(occ: OccupancyMap, steps: np.ndarray) -> list[tuple[float, tuple[int, int], int]]:
    """Reachable frontier pieces, nearest first: (path length m, its nearest cell (row, col), cells in it).
    Cells within TRIED_RADIUS_M of a frontier chosen before are not frontiers any more."""
    import cv2

    mask = occ.frontier_mask()
    if occ.tried:
        rows, cols = np.nonzero(mask)
        xy = np.stack([occ.x0 + (cols + 0.5) * occ.cell_m, occ.y0 + (rows + 0.5) * occ.cell_m], axis=1)
        gap = np.min(np.linalg.norm(xy[:, None, :] - np.asarray(occ.tried)[None, :, :], axis=2), axis=1)
        drop = gap < TRIED_RADIUS_M
        mask[rows[drop], cols[drop]] = False
    count, labels = cv2.connectedComponents(mask.astype(np.uint8), connectivity=8)
    out = []
    for k in range(1, count):
        rows, cols = np.nonzero(labels == k)
        if rows.size < MIN_FRONTIER_CELLS:
            continue
        d = steps[rows, cols].astype(float) * occ.cell_m
        d = np.where((steps[rows, cols] < 0) | (d < MIN_FRONTIER_DISTANCE_M), np.inf, d)
        best = int(np.argmin(d))
        if np.isfinite(d[best]):
            out.append((float(d[best]), (int(rows[best]), int(cols[best])), int(rows.size)))
    return sorted(out, key=lambda t: t[0])


def floor_cells(occ: OccupancyMap, panorama: Panorama) -> dict[tuple[int, int], tuple[int, tuple[int, int]]]:
    """Map cells a view sees floor in: cell -> (view index, (x, y) pixel), the first view that sees it."""
    seen: dict[tuple[int, int], tuple[int, tuple[int, int]]] = {}
    for i, view in enumerate(panorama.views):
        x, y, h = view_points(view, panorama.camera, panorama.pose)
        v, u = np.nonzero(floor_of(view, h, panorama.camera))
        r, c, inside = occ.cells(x[v, u], y[v, u])
        for rr, cc, uu, vv in zip(r[inside], c[inside], u[inside], v[inside], strict=True):
            seen.setdefault((int(rr), int(cc)), (i, (int(uu), int(vv))))
    return seen


def farthest_floor(panorama: Panorama) -> tuple[int, tuple[int, int], float]:
    """With no frontier in reach: the view whose floor reaches farthest, and its farthest floor pixel."""
    camera, pose, best = panorama.camera, panorama.pose, (0, (panorama.views[0].size[0] // 2, panorama.views[0].size[1] - 1), 0.0)
    for i, view in enumerate(panorama.views):
        x, y, h = view_points(view, camera, pose)
        dist = np.where(floor_of(view, h, camera), np.hypot(x - pose[0], y - pose[1]), -1.0)
        v, u = np.unravel_index(int(np.argmax(dist)), dist.shape)
        if dist[v, u] > best[2]:
            best = (i, (int(u), int(v)), float(dist[v, u]))
    return best


@register_planner("frontier")
class FrontierPlanner:
    """Nearest reachable frontier of the episode's occupancy map; a target in sight as the `prior` planner."""

    def __init__(self, cfg: PlannerConfig, session: LLMSession, rng: np.random.Generator | None = None):
        self.prior = PriorPlanner(cfg, session)
        self.scores: dict[int, float] | None = None

    def check_panorama(self, panorama: Panorama) -> None:
        """Before any stage runs (a VLM call costs money): can this panorama be mapped?"""
        check_mappable(panorama)

    def cluster(self, summary: Summary) -> RoomGraph:
        return cluster_by_adjacency(summary)

    def decide(self, target: str, summary: Summary, graph: RoomGraph, memory: PlanMemory,
               panorama: Panorama | None = None) -> Decision:
        if panorama is None:
            raise InputError("the frontier planner needs the panorama itself, not only its records")
        if memory.occupancy is None:
            memory.occupancy = OccupancyMap(tuple((panorama.pose or [0.0, 0.0])[:2]))
        occ = memory.occupancy
        occ.integrate(panorama)
        if any(mentions(v.objects, target) for v in summary.views):
            decision = self.prior.decide(target, summary, graph, memory, panorama)
            self.scores = self.prior.scores
            return decision
        pose = panorama.pose
        steps = occ.path_steps((pose[0], pose[1]))
        found = frontiers(occ, steps)
        seen = floor_cells(occ, panorama) if found else {}
        self.scores = None
        for rank, (dist, cell, size) in enumerate(found):
            path = path_back(steps, cell)
            k = next((k for k, p in enumerate(path) if p in seen), None)
            if k is None:  # no floor of these views on its path (the robot's blind spot below the camera)
                continue
            i, pixel = seen[path[k]]
            occ.tried.append(occ.centre(*cell))
            return PixelDecision(
                view_id=summary.views[i].id, goal="floor", target_in_sight=False, pixel=pixel,
                reason=f"no {target} in sight; the nearest reachable frontier with its path in view ({dist:.1f} m by "
                f"known free space, {size} cells; {rank} nearer without): the floor at pixel {pixel} of view "
                f"{summary.views[i].id}, {k * occ.cell_m:.1f} m short of it on the path (explore)")
        i, pixel, reach = farthest_floor(panorama)
        return PixelDecision(
            view_id=summary.views[i].id, goal="floor", target_in_sight=False, pixel=pixel,
            reason=f"no {target} in sight and no reachable frontier in these views ({len(found)} out of view): the "
            f"farthest floor, {reach:.1f} m away in view {summary.views[i].id} (explore)")
