"""Agent pose, pinhole intrinsics and the camera maths shared by rendering, data generation and evaluation.

Conventions (docs/architecture.md): world z up; yaw counter-clockwise about +z from +x; pitch positive looks
up; fx = fy = (W / 2) / tan(hfov / 2), cx = (W - 1) / 2, cy = (H - 1) / 2; integer pixel (x, y) is the
centre of ``rgb[y, x]``; depth is z-depth along the optical axis.

The camera frame is OpenCV's: x right, y down, z forward. ``camera_pose`` returns ``(position, R)`` with
``p_world = R @ p_cam + position``. The OpenGL matrices given to pybullet (:func:`view_matrix`,
:func:`projection_matrix`) are built from the same numbers, so :func:`project` lands where pybullet draws.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np


@dataclass(frozen=True)
class AgentPose:
    x: float
    y: float
    yaw: float  # radians, 0 looks along +x, counter-clockwise positive
    pitch: float = 0.0  # radians, positive looks up

    @property
    def xy(self) -> np.ndarray:
        return np.array([self.x, self.y])

    def with_(self, **changes) -> AgentPose:
        return replace(self, **changes)


@dataclass(frozen=True)
class Intrinsics:
    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    @classmethod
    def from_config(cls, camera_cfg) -> Intrinsics:
        W, H = int(camera_cfg.width), int(camera_cfg.height)
        f = (W / 2) / math.tan(math.radians(camera_cfg.hfov_deg) / 2)
        return cls(f, f, (W - 1) / 2, (H - 1) / 2, W, H)

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def vfov_deg(self) -> float:
        return math.degrees(2 * math.atan((self.height / 2) / self.fy))


def camera_pose(agent_pose: AgentPose, camera_cfg, floor_z: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(position (3,), R (3, 3)) of the camera, ``camera_cfg.height_m`` above the floor at `floor_z` (a scan's
    storey); R's columns are the camera's x (right), y (down) and z (forward) axes in world coordinates."""
    cy, sy = math.cos(agent_pose.yaw), math.sin(agent_pose.yaw)
    cp, sp = math.cos(agent_pose.pitch), math.sin(agent_pose.pitch)
    f0, f1, f2 = cy * cp, sy * cp, sp  # forward
    r0, r1, r2 = sy, -cy, 0.0  # right
    down = (f1 * r2 - f2 * r1, f2 * r0 - f0 * r2, f0 * r1 - f1 * r0)  # forward x right (np.cross's arithmetic, 10x faster)
    position = np.array([agent_pose.x, agent_pose.y, float(camera_cfg.height_m) + floor_z])
    return position, np.array([[r0, down[0], f0], [r1, down[1], f1], [r2, down[2], f2]])


def project(points, pose: AgentPose, camera_cfg) -> tuple[np.ndarray, np.ndarray]:
    """World points (N, 3) to pixels uv (N, 2) and z-depths (N,); points behind the camera get z <= 0."""
    pts = np.atleast_2d(np.asarray(points, float))
    K = Intrinsics.from_config(camera_cfg)
    t, R = camera_pose(pose, camera_cfg)
    pc = (pts - t) @ R  # (N, 3) camera coordinates, = R.T @ (p - t)
    z = pc[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = np.stack([K.fx * pc[:, 0] / z + K.cx, K.fy * pc[:, 1] / z + K.cy], axis=1)
    return uv, z


def unproject(uv, z, pose: AgentPose, camera_cfg) -> np.ndarray:
    """Pixels uv (N, 2) with z-depths (N,) to world points (N, 3); the exact inverse of :func:`project`."""
    uv = np.atleast_2d(np.asarray(uv, float))
    z = np.asarray(z, float).reshape(-1)
    K = Intrinsics.from_config(camera_cfg)
    t, R = camera_pose(pose, camera_cfg)
    pc = np.stack([(uv[:, 0] - K.cx) / K.fx * z, (uv[:, 1] - K.cy) / K.fy * z, z], axis=1)
    return pc @ R.T + t


def view_matrix(pose: AgentPose, camera_cfg, floor_z: float = 0.0) -> list[float]:
    """OpenGL view matrix (column-major, 16 floats) of the camera, for pybullet.getCameraImage."""
    t, R = camera_pose(pose, camera_cfg, floor_z)
    R_gl = R * np.array([1.0, -1.0, -1.0])  # OpenGL camera: x right, y up, z backwards
    V = np.eye(4)
    V[:3, :3] = R_gl.T
    V[:3, 3] = -R_gl.T @ t
    return V.T.reshape(-1).tolist()


def projection_matrix(camera_cfg) -> list[float]:
    """OpenGL projection matrix (column-major) with exactly the intrinsics of :class:`Intrinsics`."""
    K = Intrinsics.from_config(camera_cfg)
    n, f = float(camera_cfg.near_m), float(camera_cfg.far_m)
    W, H = K.width, K.height
    P = np.zeros((4, 4))
    P[0, 0] = 2 * K.fx / W
    P[1, 1] = 2 * K.fy / H
    P[0, 2] = 1 - (2 * K.cx + 1) / W
    P[1, 2] = (2 * K.cy + 1) / H - 1
    P[2, 2] = -(f + n) / (f - n)
    P[2, 3] = -2 * f * n / (f - n)
    P[3, 2] = -1.0
    return P.T.reshape(-1).tolist()


def depth_from_buffer(buffer: np.ndarray, camera_cfg) -> np.ndarray:
    """Metric z-depth (float32) from pybullet's non-linear [0, 1] depth buffer."""
    n, f = float(camera_cfg.near_m), float(camera_cfg.far_m)
    d = np.asarray(buffer, np.float32)
    return (f * n / (f - (f - n) * d)).astype(np.float32)
