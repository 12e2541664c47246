"""A test double robot: moves on a 2D plane, logs every call, optionally writes a marker file on stop."""

from __future__ import annotations

import math
import time
from pathlib import Path

from pixnav_cli.actions import Action
from pixnav_cli.errors import RobotError
from pixnav_cli.robot.base import BASE_ACTIONS, ActResult, Capabilities, Robot, RobotEStop


class FakeRobot(Robot):
    type = "fake"

    def __init__(self, marker: Path | None = None, act_s: float = 0.0, fail_on_step: int | None = None,
                 stop_fails: bool = False, estop_on_step: int | None = None) -> None:
        self.estop_on_step = estop_on_step  # act() raises RobotEStop on this motion, like the Create 3's power button
        self.marker = Path(marker) if marker else None
        self.stop_fails = stop_fails  # stop() returns False (the link is down), as the contract says, never raises
        self.act_s = act_s
        self.fail_on_step = fail_on_step
        self.calls: list[str] = []
        self.pose = [0.0, 0.0, 0.0]

    @property
    def capabilities(self) -> Capabilities:
        return Capabilities(actions=BASE_ACTIONS, odometry=True)

    def connect(self) -> None:
        self.calls.append("connect")

    def act(self, action: Action) -> ActResult:
        self.calls.append(Action(action).name)
        if self.fail_on_step is not None and sum(c in ("MOVE_AHEAD", "TURN_LEFT", "TURN_RIGHT") for c in self.calls) == self.fail_on_step:
            raise RobotError("lost connection to the fake robot: plug it back in")
        if self.estop_on_step is not None and sum(c in ("MOVE_AHEAD", "TURN_LEFT", "TURN_RIGHT") for c in self.calls) == self.estop_on_step:
            raise RobotEStop("the fake robot's e-stop button was pressed: release it to drive again")
        if self.act_s:
            time.sleep(self.act_s)
        if action == Action.MOVE_AHEAD:
            self.pose[0] += 0.25 * math.cos(self.pose[2])
            self.pose[1] += 0.25 * math.sin(self.pose[2])
        elif action == Action.TURN_LEFT:
            self.pose[2] += math.radians(30)
        elif action == Action.TURN_RIGHT:
            self.pose[2] -= math.radians(30)
        return ActResult(Action(action), pose=self.odometry())

    def odometry(self):
        return (self.pose[0], self.pose[1], self.pose[2], 0.0)

    def stop(self) -> bool:
        self.calls.append("stop")
        if self.marker is not None:
            with self.marker.open("a") as f:
                f.write("stop\n")
        return not self.stop_fails

    def disconnect(self) -> None:
        self.calls.append("disconnect")


class ListCamera:
    """A camera double: yields the given frames; `block_on` read numbers (1-based) hang for `block_s`."""

    type = "list"
    in_process = False
    hfov_deg = 79.0

    def __init__(self, frames, block_on: set[int] | None = None, block_s: float = 0.0, replay: bool = True) -> None:
        self.replay = replay
        self.frames = list(frames)
        self.block_on = block_on or set()
        self.block_s = block_s
        self.reads = 0

    def read(self):
        self.reads += 1
        if self.reads in self.block_on:
            time.sleep(self.block_s)
        if not self.frames:
            return None
        return self.frames.pop(0)
