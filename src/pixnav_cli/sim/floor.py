"""The floor in a depth image: each pixel's height above the floor plane, and the walkable floor mask.

Shared by the panorama (its floor masks), the frontier planner's map and the segmentation labels.
"""

from __future__ import annotations

import math
from typing import Any

#: a structure pixel whose 3-D point is this close to z = 0 is floor, metres (plus 1% of its depth)
FLOOR_TOL_M = 0.03


def floor_points(depth: Any, camera: Any, pitch_rad: float) -> tuple[Any, Any, Any]:
    """Per pixel: height above the floor, forward and rightward offsets from the camera, metres (all (H, W))."""
    import numpy as np

    h, w = depth.shape
    f = (w / 2) / math.tan(math.radians(camera.hfov_deg) / 2)
    u = np.arange(w, dtype=np.float32)[None, :] - (w - 1) / 2
    v = np.arange(h, dtype=np.float32)[:, None] - (h - 1) / 2
    y_down = v * depth / f  # camera frame, y down
    x_right = u * depth / f
    cp, sp = math.cos(pitch_rad), math.sin(pitch_rad)
    height = camera.height_m + depth * sp - y_down * cp
    forward = depth * cp + y_down * sp
    return height, forward, np.broadcast_to(x_right, depth.shape)


def floor_mask(depth: Any, semantic: Any, camera: Any, pitch_rad: float = 0.0) -> Any:
    """Structure pixels (semantic 0) whose 3-D point lies on the floor plane: the walkable region in view."""
    height, _, _ = floor_points(depth, camera, pitch_rad)
    near_far = (depth > camera.near_m) & (depth < camera.far_m * 0.99)
    return (semantic == 0) & near_far & (abs(height) < FLOOR_TOL_M + 0.01 * depth)
