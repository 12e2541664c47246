"""Pixel goals in the world: the 3-D point under a pixel (its depth, the camera pose) and the navigable
point nearest to it, which is where an agent sent to that pixel actually walks.

One place for the geometry that episode sampling (`data.episodes`), the object-navigation agent (a
grounded planner pixel) and the sim robot (a `pixnav drive --pixel`) all use. Pixels are integer
`(x, y)` (the centre of `depth[y, x]`); rounding a clicked or planned pixel is the caller's choice.
"""

from __future__ import annotations

import numpy as np

from pixnav_cli.sim.camera import AgentPose, unproject

#: farthest a goal point may be from its navigable target (the point the agent actually walks to), metres
MAX_GOAL_SNAP_M = 1.0


def in_depth_range(z: np.ndarray, camera_cfg) -> np.ndarray:
    """Which z-depths (N,) hit a surface: beyond the near plane and short of the far plane (the background)."""
    return (z > camera_cfg.near_m) & (z < camera_cfg.far_m * 0.99)


def points_under(pixels, depth: np.ndarray, pose: AgentPose, camera_cfg) -> np.ndarray:
    """World points (N, 3) under integer pixels (N, 2) of a frame with z-depth `depth`, seen from `pose`."""
    pix = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
    z = depth[pix[:, 1].astype(np.intp), pix[:, 0].astype(np.intp)].astype(np.float64)
    return unproject(pix, z, pose, camera_cfg)


def pixel_goal(pixel: tuple[int, int], depth: np.ndarray, pose: AgentPose, camera_cfg, grid,
               snap_m: float | None = None) -> tuple[np.ndarray, np.ndarray | None]:
    """(the 3-D point under `pixel`, the navigable point nearest to it) for a frame with z-depth `depth` seen
    from `pose`; the target is None when no navigable point lies within `snap_m` (None: anywhere)."""
    point = points_under([pixel], depth, pose, camera_cfg)[0]
    target = grid.nearest_navigable(point[:2], max_dist_m=snap_m)
    return point, None if target is None else np.asarray(target, dtype=np.float64)
