"""A scene to walk and look at: the agent moves on the nav grid, a renderer draws RGB, depth and segmentation.

The scene is a procedural :class:`~pixnav_cli.sim.house.House` or a :class:`~pixnav_cli.sim.scan.scan.Scan`
(:func:`pixnav_cli.sim.scenes.load_scene` decides which); the renderer is pybullet's
(:class:`~pixnav_cli.sim.bullet.BulletRenderer`: TinyRenderer, or EGL on a GPU) or the Embree ray caster
(:class:`~pixnav_cli.sim.render_ray.RayRenderer`), chosen by ``render.backend`` (``auto``: by the scene's
triangle count, :func:`~pixnav_cli.sim.render_ray.renderer_for`). Both draw in the same camera conventions
(:mod:`pixnav_cli.sim.camera`).

Collisions are not simulated by a physics engine at all: MoveAhead is checked against the nav grid, whose
obstacles are already inflated by the agent radius.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from pixnav_cli.actions import Action
from pixnav_cli.sim.bullet import egl_works
from pixnav_cli.sim.camera import AgentPose, Intrinsics
from pixnav_cli.sim.navgrid import NavGrid
from pixnav_cli.sim.observation import Observation
from pixnav_cli.sim.portals import wrap_angle
from pixnav_cli.sim.render_ray import renderer_for
from pixnav_cli.sim.scenes import Scene, scene_navgrid

__all__ = ["Observation", "StepResult", "World", "egl_works"]


@dataclass(frozen=True)
class StepResult:
    collided: bool
    pose: AgentPose


class World:
    """``with World(scene, cfg) as world: world.reset(pose); obs = world.render(); world.step(action)``."""

    def __init__(self, scene: Scene, cfg, navgrid: NavGrid | None = None):
        self.house = scene
        self.cfg = cfg
        self.intrinsics = Intrinsics.from_config(cfg.camera)
        t0 = time.perf_counter()
        self.navgrid = navgrid if navgrid is not None else scene_navgrid(scene, cfg)
        self.navgrid_time_s = time.perf_counter() - t0
        self.renderer = renderer_for(scene, cfg)
        self.build_time_s = self.renderer.build_time_s
        self._pose = self._default_pose()

    @property
    def scene(self) -> Scene:
        return self.house

    # -------------------------------------------------------------------------------------- lifecycle
    def close(self) -> None:
        self.renderer.close()

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ------------------------------------------------------------------------------------------ agent
    def _default_pose(self) -> AgentPose:
        room = max(self.house.rooms, key=lambda r: r.area)
        xy = self.navgrid.nearest_navigable(room.center)
        if xy is None:
            xy = self.navgrid.sample(np.random.default_rng(self.house.seed))
        return AgentPose(float(xy[0]), float(xy[1]), 0.0, math.radians(self.cfg.camera.pitch_deg))

    @property
    def pose(self) -> AgentPose:
        return self._pose

    def reset(self, pose: AgentPose) -> None:
        """Put the agent at `pose` (not checked against the nav grid)."""
        self._pose = AgentPose(float(pose.x), float(pose.y), wrap_angle(float(pose.yaw)), float(pose.pitch))

    def step(self, action: Action | int) -> StepResult:
        a = Action(int(action))
        acfg = self.cfg.actions
        pose = self._pose
        collided = False
        if a == Action.MOVE_AHEAD:
            target = pose.xy + acfg.forward_m * np.array([math.cos(pose.yaw), math.sin(pose.yaw)])
            if self.navgrid.segment_free(pose.xy, target):
                pose = AgentPose(float(target[0]), float(target[1]), pose.yaw, pose.pitch)
            else:
                collided = True
        elif a in (Action.TURN_LEFT, Action.TURN_RIGHT):
            sign = 1.0 if a == Action.TURN_LEFT else -1.0
            pose = pose.with_(yaw=wrap_angle(pose.yaw + sign * math.radians(acfg.turn_deg)))
        elif a in (Action.LOOK_UP, Action.LOOK_DOWN):
            sign = 1.0 if a == Action.LOOK_UP else -1.0
            lo, hi = math.radians(acfg.min_pitch_deg), math.radians(acfg.max_pitch_deg)
            pose = pose.with_(pitch=float(np.clip(pose.pitch + sign * math.radians(acfg.tilt_deg), lo, hi)))
        self._pose = pose
        return StepResult(collided, pose)

    # ----------------------------------------------------------------------------------------- camera
    def set_camera(self, camera_cfg) -> None:
        """Swap the camera (height, FOV, resolution) without rebuilding the scene."""
        self.cfg = self.cfg.model_copy(update={"camera": camera_cfg})
        self.intrinsics = Intrinsics.from_config(camera_cfg)
        self.renderer.set_camera(self.cfg)

    def render(self, semantic: bool = True, pose: AgentPose | None = None) -> Observation:
        """Render the current pose (or `pose`); semantic=False skips the segmentation (faster)."""
        return self.renderer.render(self._pose if pose is None else pose, semantic)
