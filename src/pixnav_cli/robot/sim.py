"""The simulated robot: a pybullet house from `pixnav_cli.sim`, stepped like a real robot.

Its camera is the simulator's render at the policy's resolution and field of view, so `--camera sim`
needs no adapter. With `realtime: true` each action takes `step_s` seconds of wall time, which exercises
the same watchdog and limits as a real robot. The house is `scene.split` / `scene.seed`.

It is also what a privileged policy needs on a robot: `sim_oracle` gives the expert the same `Oracle` an
evaluation gives it (the goal under the pixel, the nav grid, the true pose), plus the current frame's depth.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from pixnav_cli.actions import Action
from pixnav_cli.errors import ConfigError, InputError
from pixnav_cli.policy.interface import Oracle
from pixnav_cli.robot.base import ALL_ACTIONS, ActResult, Capabilities, Odometry, Robot, register_robot
from pixnav_cli.sim.camera import AgentPose
from pixnav_cli.sim.pixel_goals import in_depth_range, pixel_goal
from pixnav_cli.sim.scenes import load_scene
from pixnav_cli.sim.world import World


@register_robot("sim")
class SimRobot(Robot):
    def __init__(self, cfg, backend_cfg, house: Any = None, start: Any = None) -> None:
        self.cfg = cfg
        self.bcfg = backend_cfg
        self._house = house
        self._start = start
        self.world: Any = None
        self.last_obs: Any = None
        self.stops_sent = 0
        self.steps = 0

    @property
    def capabilities(self) -> Capabilities:
        return Capabilities(actions=ALL_ACTIONS, odometry=True, camera=True)

    @property
    def house(self) -> Any:
        return self.world.house if self.world is not None else self._house

    def connect(self) -> None:
        house = self._house if self._house is not None else load_scene(self.cfg)
        world = World(house, self.cfg)
        world.__enter__()
        self.world = world
        world.reset(self._start if self._start is not None else self.start_pose())

    def start_pose(self) -> Any:
        b = self.bcfg
        if b.start_x_m is not None and b.start_y_m is not None:
            yaw = math.radians(b.start_yaw_deg) if b.start_yaw_deg is not None else 0.0
            return AgentPose(float(b.start_x_m), float(b.start_y_m), yaw, math.radians(self.cfg.camera.pitch_deg))
        rng = np.random.default_rng(b.start_seed)
        xy = self.world.navgrid.sample(rng)
        return AgentPose(float(xy[0]), float(xy[1]), float(rng.uniform(-math.pi, math.pi)), math.radians(self.cfg.camera.pitch_deg))

    def observe(self) -> np.ndarray:
        self.last_obs = self.world.render(semantic=False)
        return self.last_obs.rgb

    def odometry(self) -> Odometry | None:
        if self.world is None:
            return None
        p = self.world.pose
        return (float(p.x), float(p.y), float(p.yaw), float(p.pitch))

    def act(self, action: Action) -> ActResult:
        action = Action(action)
        t0 = time.monotonic()
        if action == Action.STOP:
            delivered = self.stop()
            return ActResult(action, pose=self.odometry(), info={"stop_delivered": delivered})
        res = self.world.step(action)
        self.steps += 1
        if self.bcfg.realtime:
            time.sleep(max(0.0, self.bcfg.step_s - (time.monotonic() - t0)))
        collided = bool(res.collided)
        return ActResult(action, bumped=collided, hazard="collision" if collided else None, pose=self.odometry())

    def stop(self) -> bool:
        self.stops_sent += 1  # the simulated robot never moves between actions: a stop always lands
        return True

    def disconnect(self) -> None:
        if self.world is not None:
            self.world.__exit__(None, None, None)
            self.world = None


def sim_goal(robot: Any, cfg: Any, goal_pixel: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """The 3D point under `goal_pixel` in the sim robot's last frame, and the navigable point nearest to it."""
    world, cam = robot.world, cfg.camera
    obs = robot.last_obs if robot.last_obs is not None else world.render(semantic=False)
    x, y = (int(round(v)) for v in goal_pixel)
    if not (0 <= x < cam.width and 0 <= y < cam.height):
        raise InputError(f"goal pixel {goal_pixel} is outside the {cam.width}x{cam.height} frame: pick one inside it")
    z = float(obs.depth[y, x])
    if not in_depth_range(np.float64(z), cam):
        raise InputError(f"goal pixel {goal_pixel} looks at nothing within {cam.far_m:g} m (depth {z:.2f} m): pick a pixel on the floor or an object")
    point, target = pixel_goal((x, y), obs.depth, world.pose, cam, world.navgrid)
    if target is None:
        raise InputError(f"no navigable floor near the goal pixel {goal_pixel} (point {np.round(point, 2).tolist()}): pick another pixel")
    return point, target


def sim_oracle(robot: Any, cfg: Any, goal_pixel: tuple[float, float]) -> Oracle:
    """A privileged policy's Oracle on the sim robot: the goal under `goal_pixel` in its last frame, its nav
    grid and true pose, and the depth of the frame it sees now."""
    world = getattr(robot, "world", None)
    if world is None:
        raise ConfigError("--policy expert needs the simulator's map: use it with --robot sim (connected)")
    point, target = sim_goal(robot, cfg, goal_pixel)
    return Oracle(world.navgrid, point, target, lambda: world.pose,
                  frame_depth=lambda: robot.last_obs.depth if robot.last_obs is not None else None)
