"""The ray caster as a scene renderer, and the choice between it and pybullet (``render.backend``).

``auto`` chooses by cost: pybullet's TinyRenderer pays for every triangle, the ray caster almost nothing
per triangle but a fixed cost per pixel (``bench/render.py`` measures both). Procedural houses (about 7k
triangles) stay on TinyRenderer, which draws them faster, and every store made before scans existed stays
byte-identical; scans, and meshes with vertex colours (which pybullet cannot draw), use the ray caster.
"""

from __future__ import annotations

import time

import numpy as np

from pixnav_cli.errors import SimulatorError
from pixnav_cli.sim.camera import AgentPose
from pixnav_cli.sim.house import House
from pixnav_cli.sim.observation import Observation
from pixnav_cli.sim.scan.house_mesh import house_mesh
from pixnav_cli.sim.scan.raycast import MeshRenderer
from pixnav_cli.sim.scan.scan import Scan
from pixnav_cli.sim.semantics import category_id


class RayRenderer:
    """Draws a house (as :func:`house_mesh`, light baked in) or a scan with the Embree ray caster."""

    name = "ray"

    def __init__(self, scene: House | Scan, cfg):
        t0 = time.perf_counter()
        self.cfg = cfg
        self._scan = scene if isinstance(scene, Scan) else None
        if self._scan is not None:
            self._mesh = MeshRenderer(scene.mesh, scene.semantic_mesh)
            self._z0 = scene.floor_z_m
        else:
            self._mesh = MeshRenderer(house_mesh(scene))
            self._z0 = 0.0
        n = max([o.id for o in scene.objects], default=0) + 1
        self._sem_lut = np.zeros(n, np.int16)
        for o in scene.objects:
            self._sem_lut[o.id] = category_id(o.category)
        self.build_time_s = time.perf_counter() - t0

    def set_camera(self, cfg) -> None:
        self.cfg = cfg

    def close(self) -> None:
        pass

    def _floor_z(self, pose: AgentPose) -> float:
        """The floor under the agent: the storey's height plus the local step or ramp of the scan's grid."""
        if self._scan is None:
            return 0.0
        g = self._scan.grid
        i, j = g.navgrid.to_cell((pose.x, pose.y))
        H, W = g.floor_z.shape
        if 0 <= i < H and 0 <= j < W and not np.isnan(g.floor_z[i, j]):
            return float(g.floor_z[i, j])
        return self._z0

    def render(self, pose: AgentPose, semantic: bool = True) -> Observation:
        rgb, depth, inst = self._mesh.render(pose, self.cfg.camera, semantic, z_offset=self._floor_z(pose))
        obs = Observation(rgb, depth, None, None)
        if semantic:
            obs.instance = inst
            obs.semantic = self._sem_lut[inst]
        return obs


def renderer_for(scene: House | Scan, cfg):
    """The renderer ``render.backend`` names; ``auto``: pybullet for procedural houses, rays for scans."""
    backend = cfg.render.backend
    if isinstance(scene, Scan):
        if backend in ("tiny", "egl"):
            raise SimulatorError(f"render.backend={backend} draws procedural houses only: scans render with the ray "
                                 "caster (--set render.backend=auto or ray)")
        return RayRenderer(scene, cfg)
    if backend == "ray":
        return RayRenderer(scene, cfg)
    from pixnav_cli.sim.bullet import BulletRenderer

    return BulletRenderer(scene, cfg)
