"""The drive loop: camera frame -> policy -> robot action, until Stop, a limit, or trouble.

The same loop drives the simulated robot and a real one (sim-to-real parity). Its contract:

- the policy sees the first frame twice, as in training (`reset` with it, then `act` on it);
- actions the robot cannot do are masked out of the policy's choice (`Capabilities.action_mask`);
- a privileged policy (the expert) gets the `oracle` the caller made (the sim robot's, `robot.sim.sim_oracle`);
- before the first motion, `confirm()` is asked unless it is None (the CLI's `--yes`);
- `dry_run` runs camera and policy but never calls `act` (the robot does not move);
- Stop is sent on every exit: the policy's Stop, max steps, max duration, a stalled or ended camera, a
  robot error, Ctrl-C/SIGTERM/SIGHUP/Ctrl-Z/Ctrl-\\ (the handler stops the robot at once), the e-stop key (space or q on
  the terminal `keys` reads: the key's thread stops the robot at once), any other exception;
- only delivered stops are counted (`stops_sent`); one the robot did not get is counted apart, reported to
  `on_warning` at once, and a final stop that did not land fails the run (`stop_undelivered`);
- a `TeleopPolicy` gets the keys instead: space/q still stop the robot at once, then end the run with the
  demonstration's Stop;
- every step is handed to the recorder (the frame the policy saw, the pose it was taken at, whether the
  action before bumped) and, once its action is done, to `on_step` (live status: the action, whether it
  bumped, the pose after it).
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pixnav_cli.actions import ACTION_NAMES, Action
from pixnav_cli.errors import RobotError
from pixnav_cli.interrupts import exit_code, signal_name
from pixnav_cli.policy.interface import EpisodeStart, Oracle, PixelGoalPolicy
from pixnav_cli.robot.base import Robot, RobotEStop
from pixnav_cli.robot.keys import STOP_KEYS, KeyReader
from pixnav_cli.robot.safety import (
    CameraEnded,
    CameraLost,
    CameraStalled,
    EStop,
    FrameSource,
    Limits,
    StopSender,
    stop_on_signal,
)
from pixnav_cli.robot.teleop import TeleopPolicy


@dataclass
class StepInfo:
    """One control step, handed over once its action is done: the action, how it went, the pose after it."""

    step: int  # 1-based
    action: Action
    track: tuple[float, float]  # (nan, nan) where the policy predicts none (the status line prints "-")
    distance: float  # nan where the policy predicts none
    fps: float  # control steps per second so far
    bumped: bool  # this action was cut short (bumper, cliff, collision)
    pose: tuple | None  # odometry after this action (x_m, y_m, yaw_rad, pitch_rad); None without odometry
    moved: bool  # False in a dry run

    @property
    def action_name(self) -> str:
        return ACTION_NAMES[int(self.action)]


def odometry_dict(pose: tuple | None) -> dict | None:
    """An odometry pose with its units in its keys (and the yaw in degrees too), for JSON."""
    if pose is None:
        return None
    x, y, yaw, pitch = (float(v) for v in pose)
    return {"x_m": x, "y_m": y, "yaw_rad": yaw, "yaw_deg": math.degrees(yaw), "pitch_rad": pitch}


@dataclass
class DriveResult:
    reason: str  # stop | max_steps | max_duration | estop | interrupted | camera_stalled | camera_ended | camera_lost | robot_error | declined | error
    steps: int
    actions: list[int] = field(default_factory=list)
    collisions: int = 0
    duration_s: float = 0.0
    final_pose: tuple | None = None
    message: str = ""
    dry_run: bool = False
    stops_sent: int = 0  # delivered stops only
    stops_undelivered: int = 0  # stops the robot did not get
    final_stop_delivered: bool = True  # the stop sent on leaving the loop landed
    episode_index: int | None = None
    extra: dict = field(default_factory=dict)
    exit_code: int = 0  # 130, 143 or 129 after Ctrl-C, SIGTERM or SIGHUP (128 + the signal)

    @property
    def ok(self) -> bool:
        return self.final_stop_delivered and self.reason in ("stop", "max_steps", "max_duration", "estop", "declined", "camera_ended")

    def as_dict(self) -> dict:
        return {
            "reason": self.reason,
            "steps": self.steps,
            "actions": [ACTION_NAMES[a] for a in self.actions],
            "collisions": self.collisions,
            "duration_s": round(self.duration_s, 3),
            "final_pose": list(self.final_pose) if self.final_pose is not None else None,  # [x_m, y_m, yaw_rad, pitch_rad]
            "final_odometry": odometry_dict(self.final_pose),
            "message": self.message,
            "dry_run": self.dry_run,
            "episode_index": self.episode_index,
            "stops_sent": self.stops_sent,
            "stop_undelivered": {"count": self.stops_undelivered, "final_delivered": self.final_stop_delivered},
            **self.extra,
        }


def drive(
    robot: Robot,
    frames: FrameSource,
    policy: PixelGoalPolicy,
    goal_pixel: tuple[float, float],
    safety: Any,
    *,
    oracle: Oracle | None = None,
    seed: int = 0,
    dry_run: bool = False,
    confirm: Callable[[], bool] | None = None,
    on_step: Callable[[StepInfo], None] | None = None,
    recorder: Any = None,
    first_frame: np.ndarray | None = None,
    keys: KeyReader | None = None,
    stopper: StopSender | None = None,
    on_warning: Callable[[str], None] | None = None,
) -> DriveResult:
    """Run one episode on a connected robot. Never raises for the robot's sake: the reason is in the result.
    `seed` is the episode's (a stochastic policy's stream). `keys` is read from the first motion on (after
    `confirm`); `stopper` (default: a new one reporting to `on_warning`) counts the stops."""
    stopper = stopper or StopSender(robot, on_warning)
    estop = EStop(stopper)
    mask = robot.capabilities.action_mask()
    result = DriveResult(reason="error", steps=0, dry_run=dry_run)
    limits = Limits(safety.max_steps, safety.max_duration_s)
    try:
        with stop_on_signal(stopper):
            rgb = first_frame if first_frame is not None else frames.read()
            policy.reset(EpisodeStart(rgb, goal_pixel, seed), oracle)
            if confirm is not None and not dry_run and not confirm():
                result.reason, result.message = "declined", "not confirmed: the robot did not move"
                return result
            limits.t0 = time.monotonic()
            with _listening(keys, policy, estop, stopper):
                _loop(robot, frames, policy, rgb, mask, safety, limits, estop, stopper, result, dry_run, on_step, recorder)
    except KeyboardInterrupt as exc:
        result.reason, result.message = "interrupted", f"interrupted by {signal_name(exc)}: the robot was stopped"
        result.exit_code = exit_code(exc)
    except RobotError as exc:  # the camera's faults are RobotErrors too
        result.reason, result.message = next(r for cls, r in _FAULTS if isinstance(exc, cls)), str(exc)
    except Exception as exc:
        result.reason, result.message = "error", f"{exc.__class__.__name__}: {exc}"
        stopper.stop("after an error")
        raise
    finally:
        result.final_stop_delivered = stopper.stop("on leaving the drive loop")
        result.duration_s = limits.elapsed_s
        result.stops_sent, result.stops_undelivered = stopper.sent, stopper.undelivered
        if not result.final_stop_delivered:
            result.message = "; ".join(m for m in (result.message, _UNDELIVERED) if m)
        try:
            result.final_pose = robot.odometry()
        except Exception:
            result.final_pose = None
    return result


_UNDELIVERED = "the final Stop could not be delivered: the robot may still be moving; stop it by hand (power button) and check the connection"


def _listening(keys: KeyReader | None, policy: PixelGoalPolicy, estop: EStop, stopper: StopSender):
    """Read the terminal's keys while driving: space/q stop the robot at once (the e-stop); a TeleopPolicy
    also gets every key (its Stop then ends the run)."""
    if keys is None:
        return contextlib.nullcontext(False)
    teleop = policy if isinstance(policy, TeleopPolicy) else None

    def on_key(key: str) -> None:
        if teleop is None:
            if key in STOP_KEYS:
                estop.trigger()
            return
        if key in STOP_KEYS:
            stopper.stop("on the stop key")
        teleop.on_key(key)

    return keys.listen(on_key)


def _loop(robot: Robot, frames: FrameSource, policy: PixelGoalPolicy, rgb: np.ndarray, mask: np.ndarray, safety: Any,
          limits: Limits, estop: EStop, stopper: StopSender, result: DriveResult, dry_run: bool,
          on_step: Callable[[StepInfo], None] | None, recorder: Any) -> None:
    """Steps until the policy's Stop, a limit or the e-stop; fills `result`. Faults raise."""
    collided = False  # the last action bumped: the policy's next step is told
    pose = robot.odometry()
    while True:
        if estop.pressed.is_set():
            result.reason, result.message = "estop", "e-stop key pressed: the robot was stopped"
            return
        action, track, distance = _decide(policy, rgb, collided, mask)
        result.steps += 1
        result.actions.append(int(action))
        if recorder is not None:
            recorder.add(rgb, int(action), track, distance, pose, collided)  # what the policy saw, where it was
        if action == Action.STOP:
            stopper.stop("on the policy's Stop")
            result.reason = "stop"
            if on_step is not None:
                on_step(StepInfo(result.steps, action, track, distance, _fps(result, limits), False, pose, not dry_run))
            return
        collided = False
        if not dry_run:
            with estop.acting() as go:
                if not go:
                    continue  # pressed between the check above and here: the top of the loop ends the run
                collided = robot.act(action).bumped
            result.collisions += int(collided)
            pose = robot.odometry()
        if on_step is not None:  # the step once done: its action, whether it bumped, the pose after it
            on_step(StepInfo(result.steps, action, track, distance, _fps(result, limits), collided, pose, not dry_run))
        reason = limits.check(result.steps)
        if reason is not None:
            result.reason, result.message = reason, _limit_message(reason, safety)
            return
        rgb = frames.read()


def _fps(result: DriveResult, limits: Limits) -> float:
    """Control steps per second so far."""
    return result.steps / max(limits.elapsed_s, 1e-6)


#: how a fault ends a run: the reason of the first class that matches
_FAULTS = ((CameraStalled, "camera_stalled"), (CameraEnded, "camera_ended"), (CameraLost, "camera_lost"),
           (RobotEStop, "estop"), (RobotError, "robot_error"))


def _decide(policy: PixelGoalPolicy, rgb: np.ndarray, collided: bool, mask: np.ndarray) -> tuple[Action, tuple[float, float], float]:
    """The policy's action, which must be one the robot can do, and its predicted track and distance (nan
    where it predicts none, for the status line and the recording)."""
    decision = policy.act(rgb, collided, mask)
    action = Action(int(decision.action))
    if not mask[int(action)]:
        raise RobotError(f"the policy chose {action.name}, which this robot cannot do: mask it (the runner takes action_mask)")
    track = (math.nan, math.nan) if decision.track is None else tuple(float(v) for v in decision.track)
    distance = math.nan if decision.distance is None else float(decision.distance)
    return action, track, distance


def _limit_message(reason: str, safety: Any) -> str:
    if reason == "max_steps":
        return f"reached robot.safety.max_steps={safety.max_steps}"
    return f"reached robot.safety.max_duration_s={safety.max_duration_s:g}"
