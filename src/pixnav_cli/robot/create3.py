"""iRobot Create 3 over Bluetooth through the iRobot Education Python SDK (`irobot-edu-sdk`).

The SDK is asyncio-based and owns its program loop (`robot.play()` runs until the program ends). We run
that loop in a background thread and submit the SDK's coroutines to it, which gives the drive loop a plain
blocking API. Bumper and cliff events stop the robot from inside the SDK's loop, so a hazard halts the
motors even while `act()` is still waiting for the move to finish.

SDK conventions: distances in cm, angles in degrees, `get_position()` is (x, y, heading) with heading 90
looking along +y at reset. With `USE_ROBOT_POSE` on, that is the robot's own odometry (not dead reckoning
of the commands, which would ignore a move cut short by a bump). `odometry()` converts it to the robot's
start frame (yaw 0 = initial heading, metres, radians).
"""

from __future__ import annotations

import asyncio
import math
import signal
import threading
import time
from concurrent.futures import TimeoutError as FutureTimeout
from types import SimpleNamespace
from typing import Any

from pixnav_cli.actions import Action
from pixnav_cli.errors import RobotError, missing_extra
from pixnav_cli.robot.base import BASE_ACTIONS, ActResult, Capabilities, Odometry, Robot, register_robot

#: signals the SDK's Robot constructor takes over (it makes SIGINT call sys.exit(0)); we restore ours
_SDK_SIGNALS = [s for s in ("SIGINT", "SIGTERM", "SIGTSTP", "SIGQUIT", "SIGHUP") if hasattr(signal, s)]


def load_sdk() -> Any:
    """The real SDK as an object with `Create3`, `Bluetooth` (tests inject a fake with the same shape)."""
    try:
        from irobot_edu_sdk.backend.bluetooth import Bluetooth
        from irobot_edu_sdk.robots import Create3
    except ImportError:
        raise missing_extra("irobot-edu-sdk", "create3") from None
    return SimpleNamespace(Create3=Create3, Bluetooth=Bluetooth)


def sdk_pose_to_odometry(x_cm: float, y_cm: float, heading_deg: float) -> Odometry:
    """SDK pose (heading 90 = initial heading, +y ahead) -> start frame (x ahead, y left, yaw CCW)."""
    return (y_cm / 100.0, -x_cm / 100.0, math.radians(heading_deg - 90.0), 0.0)


@register_robot("create3")
class Create3Robot(Robot):
    def __init__(self, cfg, backend_cfg, sdk: Any = None) -> None:
        self.cfg = cfg
        self.bcfg = backend_cfg
        self._sdk = sdk
        self._robot: Any = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread: threading.Thread | None = None
        self._ready = threading.Event()
        self._loop_error: BaseException | None = None
        self._hazard: str | None = None
        self._closing = False
        self.stops_sent = 0

    @property
    def capabilities(self) -> Capabilities:
        return Capabilities(actions=BASE_ACTIONS, odometry=True, camera=False)

    # -- lifecycle ---------------------------------------------------------------------------------
    def connect(self) -> None:
        sdk = self._sdk if self._sdk is not None else load_sdk()
        loop = asyncio.new_event_loop()
        in_main = threading.current_thread() is threading.main_thread()
        saved = {name: signal.getsignal(getattr(signal, name)) for name in _SDK_SIGNALS} if in_main else {}
        asyncio.set_event_loop(loop)  # the SDK's Robot picks up the current loop in its constructor
        try:
            robot = sdk.Create3(sdk.Bluetooth(self.bcfg.name) if self.bcfg.name else sdk.Bluetooth())
        finally:
            asyncio.set_event_loop(None)
            for name, handler in saved.items():
                signal.signal(getattr(signal, name), handler)
        robot.USE_ROBOT_POSE = True  # odometry from the robot's own pose reports, not dead reckoning of commands
        self._robot, self._loop = robot, loop

        async def on_play(_robot: Any) -> None:
            self._ready.set()

        async def on_bump(_robot: Any) -> None:
            self._hazard = "bump"
            await _robot.stop()

        async def on_cliff(_robot: Any) -> None:
            if getattr(getattr(_robot, "cliff_sensor", None), "disable_motors", True):
                self._hazard = "cliff"
                await _robot.stop()

        async def on_stall(_robot: Any) -> None:  # the SDK then silently ignores motion commands
            self._hazard = "stall"
            await _robot.stop()

        robot.when_play(on_play)
        robot.when_bumped([], on_bump)  # an empty condition fires on either bumper
        robot.when_cliff_sensor([True], on_cliff)
        robot.when_motor_stalled([], on_stall)
        self._thread = threading.Thread(target=self._run_loop, name="create3-sdk", daemon=True)
        self._thread.start()
        if not self._wait_ready(robot, self.bcfg.connect_timeout_s):
            self.disconnect()
            if self._loop_error is not None:
                raise RobotError(
                    f"Bluetooth connection to the Create 3 failed ({self._loop_error!r}): check that Bluetooth is on "
                    "(bluetoothd and D-Bus running, `bluetoothctl show`) and the robot is awake"
                )
            who = f"named '{self.bcfg.name}'" if self.bcfg.name else "(any name)"
            raise RobotError(
                f"no Create 3 {who} answered over Bluetooth within {self.bcfg.connect_timeout_s:g} s: switch it on, "
                "free it from other apps, or set --set robot.backend.connect_timeout_s=60"
            )
        self._call(robot.reset_navigation(), 5.0, "reset its odometry")

    def _wait_ready(self, robot: Any, timeout_s: float) -> bool:
        """Wait for the SDK's when_play; give up early if its connect task (`_main_task`, SDK 0.6) failed."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self._ready.wait(0.1):
                return True
            task = getattr(robot, "_main_task", None)
            if task is not None and task.done() and not task.cancelled() and task.exception() is not None:
                self._loop_error = task.exception()
                return False
            if self._thread is not None and not self._thread.is_alive():
                return False
        return self._ready.is_set()

    def _run_loop(self) -> None:
        assert self._loop is not None
        asyncio.set_event_loop(self._loop)
        try:
            self._robot.play()
        except BaseException as exc:  # CancelledError/RuntimeError on disconnect; else a lost connection
            if not isinstance(exc, asyncio.CancelledError | SystemExit | KeyboardInterrupt) and not self._closing:
                self._loop_error = exc

    def _alive(self) -> bool:
        return self._thread is not None and self._thread.is_alive() and self._loop is not None

    def _call(self, coro: Any, timeout_s: float, what: str) -> Any:
        if not self._alive():
            coro.close()
            raise RobotError(f"lost the connection to the Create 3 (could not {what}): check Bluetooth and the battery, then rerun")
        fut = asyncio.run_coroutine_threadsafe(coro, self._loop)
        try:
            return fut.result(timeout_s)
        except FutureTimeout:
            fut.cancel()
            self.stop()
            raise RobotError(
                f"the Create 3 did not {what} within {timeout_s:g} s: check it is not stuck, or raise "
                "--set robot.backend.command_timeout_s"
            ) from None
        except RobotError:
            raise
        except Exception as exc:
            self.stop()
            raise RobotError(f"the Create 3 SDK failed to {what} ({exc!r}): check the connection and rerun") from exc

    # -- actions -----------------------------------------------------------------------------------
    def act(self, action: Action) -> ActResult:
        action = Action(action)
        if (done := self._stop_or_refuse(action, "the Create 3")) is not None:
            return done
        if getattr(self._robot, "_disable_motors", False):
            raise RobotError("the Create 3 SDK disabled the motors after a wheel stall: free the wheels, then rerun")
        self._hazard = None
        r, t = self._robot, self.bcfg.command_timeout_s
        if action == Action.MOVE_AHEAD:
            self._call(r.move(self.cfg.actions.forward_m * 100.0), t, "move ahead")
        elif action == Action.TURN_LEFT:
            self._call(r.turn_left(self.cfg.actions.turn_deg), t, "turn left")
        else:
            self._call(r.turn_right(self.cfg.actions.turn_deg), t, "turn right")
        self._call(asyncio.sleep(0), t, "settle")  # let hazard events queued during the motion run first
        hazard = self._hazard
        return ActResult(action, bumped=hazard is not None, hazard=hazard, pose=self.odometry())

    def odometry(self) -> Odometry | None:
        if not self._alive():
            return None
        pose = self._call(self._robot.get_position(), 5.0, "report its position")
        return sdk_pose_to_odometry(pose.x, pose.y, pose.heading) if pose is not None else None

    def stop(self) -> None:
        if not self._alive():
            return
        try:
            fut = asyncio.run_coroutine_threadsafe(self._robot.stop(), self._loop)
            fut.result(2.0)
            self.stops_sent += 1
        except BaseException:  # never raise from stop: it runs on every exit path
            pass

    def disconnect(self) -> None:
        loop, thread = self._loop, self._thread
        if loop is None or thread is None:
            return
        self._closing = True
        if thread.is_alive():

            def cancel_all() -> None:
                for task in asyncio.all_tasks(loop):
                    task.cancel()
                loop.call_soon(loop.stop)  # irobot-edu-sdk 0.6 runs `loop.run_forever()` in play()

            try:
                loop.call_soon_threadsafe(cancel_all)  # play() then runs the SDK's own cleanup (stop, disconnect)
            except RuntimeError:
                pass
            thread.join(10.0)
        self._thread = None
