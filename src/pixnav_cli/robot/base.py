"""The `Robot` interface every backend implements, and the registry that maps a config `type` to one.

A robot is driven one discrete PixNav action at a time: `act(action)` blocks until the motion is over
(or was cut short by a bump, cliff or collision) and reports what happened. `stop()` must be safe to call
at any time, any number of times, from any thread, including from a signal handler: the drive loop and the
context manager call it on every exit path.

The stop contract, shared by every backend: `stop()` returns True when the stop was delivered (acknowledged
by the robot where its protocol has acknowledgements, else written without error) and False when it could
not be delivered (a dropped link, a closed socket); it never raises. The drive loop counts only delivered
stops (`stops_sent`) and reports the others (`stop_undelivered`, a warning on stderr).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from pixnav_cli.actions import NUM_ACTIONS, Action
from pixnav_cli.errors import ConfigError, RobotError, unknown_name

if TYPE_CHECKING:
    from pixnav_cli.config import PixnavConfig

#: odometry pose in the robot's start frame: x_m, y_m, yaw_rad (CCW, 0 = initial heading), pitch_rad
Odometry = tuple[float, float, float, float]

BASE_ACTIONS = frozenset({Action.STOP, Action.MOVE_AHEAD, Action.TURN_LEFT, Action.TURN_RIGHT})
ALL_ACTIONS = frozenset(Action)


@dataclass(frozen=True)
class Capabilities:
    """What a robot can do. Actions outside `actions` are masked out of the policy's choice."""

    actions: frozenset[Action] = BASE_ACTIONS
    odometry: bool = False
    camera: bool = False  # the robot renders its own frames (the sim); others need a camera source

    def action_mask(self) -> np.ndarray:
        """(NUM_ACTIONS,) bool, True where the action is allowed."""
        mask = np.zeros(NUM_ACTIONS, dtype=bool)
        mask[[int(a) for a in self.actions]] = True
        return mask



class RobotEStop(RobotError):
    """The robot's own emergency stop ended the run (the Create 3's power button): the drive loop reports it
    as `estop`, like the terminal's e-stop key, after the robot has been told to stop."""


@dataclass
class ActResult:
    """The outcome of one action."""

    action: Action
    bumped: bool = False  # stopped by a bumper, cliff sensor or (sim) collision
    hazard: str | None = None  # 'bump', 'cliff', 'collision', 'stall' or None
    pose: Odometry | None = None  # odometry after the action, when the robot reports it
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def collided(self) -> bool:
        return self.bumped


class Robot(ABC):
    """A robot that executes discrete PixNav actions. Use as a context manager: Stop is sent on exit."""

    type: ClassVar[str] = ""

    @property
    @abstractmethod
    def capabilities(self) -> Capabilities: ...

    @abstractmethod
    def connect(self) -> None:
        """Open the connection; raises RobotError naming the fix when the robot cannot be reached."""

    @abstractmethod
    def act(self, action: Action) -> ActResult:
        """Execute one action and block until it is done. Action.STOP is the same as stop()."""

    @abstractmethod
    def stop(self) -> bool:
        """Halt all motion now. True: the stop was delivered (acknowledged, or written without error); False:
        it could not be (the link is down). Idempotent, safe from any thread and a signal handler; never raises."""

    @abstractmethod
    def disconnect(self) -> None:
        """Close the connection (after a stop)."""

    def _stop_or_refuse(self, action: Action, name: str) -> ActResult | None:
        """The start of `act` on a base that only drives: Stop is carried out here (-> its result), an action
        outside `capabilities.actions` is refused; None: go on and move."""
        if action == Action.STOP:
            delivered = self.stop()
            return ActResult(action, pose=self.odometry(), info={"stop_delivered": delivered})
        if action not in self.capabilities.actions:
            raise RobotError(f"{name} has no camera tilt: {action.name} is not possible (it should have been masked)")
        return None

    def observe(self) -> np.ndarray | None:
        """The robot's own camera frame (H, W, 3) uint8 when `capabilities.camera`, else None."""
        return None

    def odometry(self) -> Odometry | None:
        """Current odometry pose when the robot reports one."""
        return None

    def __enter__(self) -> Robot:
        self.connect()
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            self.stop()
        except Exception:  # a backend breaking the never-raises contract must not hide the error that got us here
            pass
        finally:
            self.disconnect()


class OfflineRobot(Robot):
    """A dry run's stand-in for a real robot that a dry run never moves: it has the robot's capabilities
    but never connects, so `--dry-run` works with no robot, SDK or network (replaying a video)."""

    def __init__(self, robot: Robot) -> None:
        self.robot = robot
        self.type = robot.type

    @property
    def capabilities(self) -> Capabilities:
        return self.robot.capabilities

    def connect(self) -> None:
        pass

    def act(self, action: Action) -> ActResult:
        raise RobotError("a dry run never moves the robot: drop --dry-run to drive it")

    def stop(self) -> bool:
        return True  # never connected, never moved: there is no motion to stop

    def disconnect(self) -> None:
        pass


ROBOTS: dict[str, type[Robot]] = {}


def register_robot(type_: str) -> Callable[[type[Robot]], type[Robot]]:
    """Class decorator: make a backend selectable with `robot.backend.type: <type_>`."""

    def deco(cls: type[Robot]) -> type[Robot]:
        cls.type = type_
        ROBOTS[type_] = cls
        return cls

    return deco


def make_robot(cfg: PixnavConfig, **kwargs: Any) -> Robot:
    """Build (but do not connect) the robot `cfg.robot.backend` selects; kwargs go to the backend."""
    check_robot_type(cfg.robot.backend.type)
    return ROBOTS[cfg.robot.backend.type](cfg, cfg.robot.backend, **kwargs)


def check_robot_type(type_: str, flag: str = "--robot") -> None:
    """Raise the one-line ConfigError (every robot type, the nearest one) unless `type_` names a robot (the
    built-in backends register themselves when the `pixnav_cli.robot` package is imported, before this module)."""
    if type_ not in ROBOTS:
        raise ConfigError(unknown_name(flag, type_, sorted(ROBOTS)))
