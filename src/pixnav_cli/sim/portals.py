"""Portal culling in 2-D: which rooms the camera can see through chains of doorways inside its view cone.

Walls are full height, so a room is visible only through doorways; the world hides every other room's
shapes before a render (``render.portal_culling``).
"""

from __future__ import annotations

import math

import numpy as np

from pixnav_cli.sim.camera import AgentPose, Intrinsics
from pixnav_cli.sim.house import House


def _half_fov_xy(pose: AgentPose, camera_cfg) -> float:
    """Half-angle of the view frustum projected on the floor plane, around the yaw direction (radians)."""
    K = Intrinsics.from_config(camera_cfg)
    tx, ty = (K.width / 2) / K.fx, (K.height / 2) / K.fy
    cp, sp = math.cos(pose.pitch), math.sin(pose.pitch)
    half = 0.0
    for y in (-ty, ty):
        fwd = cp - sp * y  # horizontal forward component of the corner ray (camera y is down)
        if fwd <= 1e-3:
            return math.pi
        half = max(half, math.atan2(tx, fwd))
    return min(math.pi, half + math.radians(2.0))


def visible_rooms(house: House, pose: AgentPose, camera_cfg, doors_of: dict[int, list] | None = None) -> set[int]:
    """Rooms the camera can see: 2-D portal culling through doorways, narrowing the view cone at each one.

    Walls are full height, so a room is visible only through a chain of doorways inside the view cone."""
    if doors_of is None:
        doors_of = {r.id: [d for d in house.doors if r.id in (d.room_a, d.room_b)] for r in house.rooms}
    cam = np.array([pose.x, pose.y])
    half = _half_fov_xy(pose, camera_cfg)
    start = [r.id for r in house.rooms if r.contains(pose.x, pose.y, margin=-0.3)]
    seen = set(start)
    if half >= math.pi - 1e-9:
        lo0, hi0 = -math.pi, math.pi
    else:
        lo0, hi0 = -half, half
    stack = [(rid, lo0, hi0, None, 0) for rid in start]
    while stack:
        rid, lo, hi, via, depth = stack.pop()
        if depth > 8:
            continue
        for d in doors_of[rid]:
            if d.id == via:
                continue
            other = d.room_b if d.room_a == rid else d.room_a
            a = [wrap_angle(math.atan2(py - cam[1], px - cam[0]) - pose.yaw) for px, py in ((d.x0, d.y0), (d.x1, d.y1))]
            if abs(a[0] - a[1]) > math.pi or np.linalg.norm(d.center - cam) < 0.35:  # the doorway surrounds us
                dlo, dhi = -math.pi, math.pi
            else:
                dlo, dhi = min(a), max(a)
            nlo, nhi = max(lo, dlo), min(hi, dhi)
            if nlo < nhi:
                seen.add(other)
                stack.append((other, nlo, nhi, d.id, depth + 1))
    return seen


def wrap_angle(a: float) -> float:
    """Angle to (-pi, pi]."""
    return float(math.atan2(math.sin(a), math.cos(a)))
