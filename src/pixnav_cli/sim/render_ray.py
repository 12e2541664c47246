"""The ray caster as a scene renderer, and the choice between it and pybullet (``render.backend``).

pybullet's TinyRenderer pays for every triangle, the ray caster almost nothing per triangle but a fixed
cost per pixel (``bench/scans.py render`` measures both: at 160x120 on one core the ray caster drew a
400k-triangle scan 13x faster, and a procedural house 1.5x faster). ``auto`` draws scans with rays and keeps
procedural houses on TinyRenderer all the same, so that every store and result made before scans existed
is made again byte for byte; ``render.backend=ray`` takes the faster path for houses too.
"""

from __future__ import annotations

import time

from pixnav_cli.errors import SimulatorError
from pixnav_cli.sim.bullet import BulletRenderer, BulletScanRenderer
from pixnav_cli.sim.camera import AgentPose
from pixnav_cli.sim.house import House
from pixnav_cli.sim.observation import Observation
from pixnav_cli.sim.scan.house_mesh import house_mesh
from pixnav_cli.sim.scan.raycast import MeshRenderer
from pixnav_cli.sim.scan.scan import Scan
from pixnav_cli.sim.semantics import semantic_lut


class RayRenderer:
    """Draws a house (as :func:`house_mesh`, light baked in) or a scan with the Embree ray caster."""

    name = "ray"

    def __init__(self, scene: House | Scan, cfg):
        t0 = time.perf_counter()
        self.cfg = cfg
        self._scan = scene if isinstance(scene, Scan) else None
        if self._scan is not None:
            self._mesh = MeshRenderer(scene.mesh, scene.semantic_mesh)
        else:
            self._mesh = MeshRenderer(house_mesh(scene))
        self._sem_lut = semantic_lut(scene.objects)
        self.build_time_s = time.perf_counter() - t0

    def set_camera(self, cfg) -> None:
        self.cfg = cfg

    def close(self) -> None:
        pass

    def _floor_z(self, pose: AgentPose) -> float:
        return 0.0 if self._scan is None else self._scan.floor_height_at(pose.x, pose.y)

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
            if scene.semantic_mesh is not None:
                raise SimulatorError(f"render.backend={backend}: this scan's semantic mesh lies on other surfaces than "
                                     "its visual mesh, which pybullet cannot segment: use --set render.backend=ray")
            return BulletScanRenderer(scene, cfg)
        return RayRenderer(scene, cfg)
    if backend == "ray":
        return RayRenderer(scene, cfg)
    return BulletRenderer(scene, cfg)
