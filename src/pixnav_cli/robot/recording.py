"""Every drive is saved as one episode in the trajectory store format (`pixnav_cli.data.store`).

Per step: the frame the policy saw, the action it chose, the odometry pose at that frame (NaN where the
robot has none) and whether the previous action bumped. `data/distance` is the hindsight label (steps
left until the run ended), as in generated data. `data/track` is the goal's true projection on the sim
robot (`SimGoalTruth`, occlusion-checked like `pixnav gen`), and the policy's predicted track on a real
robot, where no ground truth exists. Real runs have no 3D goal: goal_point / goal_target / geodesic_m
are NaN. A teleoperated run (`pixnav drive --teleop`) is recorded the same way, as a demonstration: the
actions are the keys pressed; without --pixel its goal_pixel and track are NaN (never visible).
The store is created with split 'real' (or the house's split on the sim robot); later runs append to it.
Each run's robot, end reason, goal, and the policy's per-step predicted track and temporal distance are
kept in the store's `drive_runs` attribute.
"""

from __future__ import annotations

import math
from dataclasses import fields
from pathlib import Path
from typing import Any

import numpy as np

from pixnav_cli.data.episodes import goal_visibility
from pixnav_cli.data.store import EpisodeRecord
from pixnav_cli.data.writer import TrajectoryWriter
from pixnav_cli.errors import StoreError
from pixnav_cli.robot.sim import sim_goal


class SimGoalTruth:
    """Ground truth for a pixel goal on the sim robot: the 3D goal point and its projection in each frame."""

    def __init__(self, robot: Any, cfg: Any, goal_pixel: tuple[float, float]) -> None:
        self.robot, self.cfg = robot, cfg
        self.point, self.target = sim_goal(robot, cfg, goal_pixel)
        self.start_geodesic_m = self.geodesic_m()

    def geodesic_m(self) -> float:
        p = self.robot.world.pose
        return float(self.robot.world.navgrid.geodesic(np.array([p.x, p.y]), self.target))

    def track(self) -> tuple[tuple[float, float], bool]:
        """(goal pixel in the robot's current frame, visible and not occluded)."""
        uv, visible = goal_visibility(self.point, self.robot.world.pose, self.robot.last_obs.depth, self.cfg)
        return (float(uv[0]), float(uv[1])), bool(visible)


class DriveRecorder:
    def __init__(self, path: str | Path, cfg: Any, split: str = "real", truth: SimGoalTruth | None = None) -> None:
        self.path = Path(path)
        self.cfg = cfg
        self.split = split
        self.truth = truth
        self.visible: list[bool] = []
        self.predicted_track: list[tuple[float, float]] = []
        self.rgb: list[np.ndarray] = []
        self.action: list[int] = []
        self.track: list[tuple[float, float]] = []
        self.distance: list[float] = []
        self.pose: list[tuple[float, float, float, float]] = []
        self.collided: list[bool] = []
        self.episode_index: int | None = None

    def add(self, rgb: np.ndarray, action: int, track, distance: float, pose, collided: bool) -> None:
        h, w = self.cfg.camera.height, self.cfg.camera.width
        predicted = (math.nan, math.nan) if track is None else (float(track[0]), float(track[1]))
        if self.truth is not None:
            label, visible = self.truth.track()
        else:
            label = predicted
            visible = all(math.isfinite(v) for v in label) and -0.5 <= label[0] < w - 0.5 and -0.5 <= label[1] < h - 0.5
        self.rgb.append(np.asarray(rgb, dtype=np.uint8))
        self.action.append(int(action))
        self.track.append(label)
        self.visible.append(bool(visible))
        self.predicted_track.append(predicted)
        self.distance.append(float(distance) if distance is not None else math.nan)
        self.pose.append(tuple(float(v) for v in pose) if pose is not None else (math.nan,) * 4)
        self.collided.append(bool(collided))

    def __len__(self) -> int:
        return len(self.action)

    def save(self, goal_pixel: tuple[float, float], run_info: dict, *, goal_point=None, goal_target=None,
             geodesic_m: float = math.nan, scene_seed: int = -1, house_index: int = -1) -> int | None:
        """Append the run as one episode; returns its index in the store (None if no step was taken)."""

        if not self.action:
            return None
        if self.path.exists() and any(self.path.iterdir()):
            writer = TrajectoryWriter.resume(self.path)
            cam = writer.store.config.camera
            if (cam.width, cam.height) != (self.cfg.camera.width, self.cfg.camera.height):
                writer.close()
                raise StoreError(
                    f"{self.path} holds {cam.width}x{cam.height} frames but this run is "
                    f"{self.cfg.camera.width}x{self.cfg.camera.height}: record into a new --record directory"
                )
        else:
            writer = TrajectoryWriter.create(self.path, self.cfg, split=self.split)
        t = len(self.action)
        track = np.asarray(self.track, dtype=np.float32)
        visible = np.asarray(self.visible, dtype=bool)
        if self.truth is None:  # in the first frame the goal is, by definition, the chosen pixel (if any: a
            # teleoperated demonstration may have none, then goal_pixel and its track are NaN, never visible)
            track[0], visible[0] = np.asarray(goal_pixel, dtype=np.float32), all(math.isfinite(v) for v in goal_pixel)
        nan3 = np.full(3, np.nan, dtype=np.float32)
        values = dict(
            rgb=np.stack(self.rgb),
            action=np.asarray(self.action, dtype=np.int8),
            track=track,
            track_visible=visible,
            distance=np.arange(t - 1, -1, -1, dtype=np.int32),  # hindsight: steps until the run ended
            pose=np.asarray(self.pose, dtype=np.float32),
            collided=np.asarray(self.collided, dtype=bool),
            goal_pixel=np.asarray(goal_pixel, dtype=np.float32),
            goal_point=np.asarray(goal_point, dtype=np.float32) if goal_point is not None else nan3,
            goal_target=np.asarray(goal_target, dtype=np.float32)[:2] if goal_target is not None else nan3[:2],
            geodesic_m=float(geodesic_m),
            scene_seed=int(scene_seed),
            episode_seed=-1,
            episode_index=0,
            house_index=int(house_index),
            truncated=run_info.get("reason") != "stop",
        )
        with writer:
            index = writer.num_episodes
            values["episode_index"] = index
            names = {f.name for f in fields(EpisodeRecord)}
            writer.append(EpisodeRecord(**{k: v for k, v in values.items() if k in names}))
            writer.flush()
            attrs = writer.store.root.attrs  # still under the writer lock
            runs = list(attrs.get("drive_runs", []))
            runs.append({"episode": index, "goal_pixel": [_num(v) for v in goal_pixel], **run_info,
                         "predicted_track": [[_num(u), _num(v)] for u, v in self.predicted_track],
                         "predicted_distance": [_num(d) for d in self.distance]})
            attrs["drive_runs"] = runs
        self.episode_index = index
        return index


def _num(v: float) -> float | None:
    """JSON-safe: NaN (no prediction) becomes null."""
    return round(float(v), 2) if math.isfinite(v) else None
