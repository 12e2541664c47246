"""A stand-in for `irobot_edu_sdk` with the same shape as the real one (Create3, Bluetooth, events).

It mirrors the parts of the released SDK (0.6.0) the create3 backend relies on: the constructor picks up
the current asyncio loop and takes over SIGINT (as the real `Robot.__init__` does), `play()` starts the
program as a task and runs the loop forever, then its own cleanup (stop + disconnect), commands are coroutines in cm
and degrees, bumper/cliff events are dispatched as tasks on the loop while a command is in flight, and
`get_position()` reports (x, y, heading) with heading 90 at reset.
"""

from __future__ import annotations

import asyncio
import math
import signal
import sys
from dataclasses import dataclass
from types import SimpleNamespace


@dataclass
class Pose:
    x: float = 0.0
    y: float = 0.0
    heading: float = 90.0


class Bluetooth:
    def __init__(self, name: str | None = None) -> None:
        self.name = name
        self.connected = False

    async def connect(self) -> None:
        self.connected = True

    async def is_connected(self) -> bool:
        return self.connected

    async def disconnect(self) -> None:
        self.connected = False


class Create3:
    def __init__(self, backend: Bluetooth) -> None:
        self._backend = backend
        self._loop = asyncio.get_event_loop()
        self._run = False
        self.pose = Pose()
        self.calls: list[tuple] = []
        self.bump_on_move: set[int] = set()  # 1-based move numbers during which the bumper fires
        self.fail_on_move: set[int] = set()  # 1-based move numbers that raise inside the SDK
        self.move_s = 0.01  # simulated motion time per command
        self.cliff_sensor = SimpleNamespace(disable_motors=False)
        self._when_play: list = []
        self._when_bumped: list = []
        self._when_cliff: list = []
        self._when_stalled: list = []
        self._moves = 0
        self._disable_motors = False
        self.USE_ROBOT_POSE = False  # the backend turns it on: poses then come from the robot (here: the sim below)
        signal.signal(signal.SIGINT, lambda *_: sys.exit(0))  # as the real SDK does

    # -- events ------------------------------------------------------------------------------------
    def when_play(self, callback) -> None:
        self._when_play.append(callback)

    def when_bumped(self, condition, callback) -> None:
        self._when_bumped.append((condition, callback))

    def when_cliff_sensor(self, condition, callback) -> None:
        self._when_cliff.append((condition, callback))

    def when_motor_stalled(self, condition, callback) -> None:
        self._when_stalled.append((condition, callback))

    def fire_stall(self) -> None:
        self._disable_motors = True  # as the real SDK: later motion commands return without moving
        for _cond, cb in self._when_stalled:
            self._loop.create_task(cb(self))

    def fire_bump(self) -> None:
        for _cond, cb in self._when_bumped:
            self._loop.create_task(cb(self))

    def fire_cliff(self) -> None:
        self.cliff_sensor.disable_motors = True
        for _cond, cb in self._when_cliff:
            self._loop.create_task(cb(self))

    # -- program loop ------------------------------------------------------------------------------
    async def _main(self) -> None:
        await self._backend.connect()
        self._run = True
        await self.stop()
        for cb in self._when_play:
            self._loop.create_task(cb(self))
        while self._run and await self._backend.is_connected():
            await asyncio.sleep(0.005)

    async def _finished(self) -> None:
        if self._run and await self._backend.is_connected():
            await self.stop()
            await self.disconnect()
            await self._backend.disconnect()

    def play(self) -> None:  # as irobot-edu-sdk 0.6.0: start _main as a task and run the loop forever
        try:
            self._main_task = self._loop.create_task(self._main())
            self._loop.run_forever()
        except (KeyboardInterrupt, SystemExit):
            self._run = False
        finally:
            for task in asyncio.all_tasks(self._loop):
                task.cancel()
            if not self._loop.is_running():
                self._loop.run_until_complete(self._finished())
                self._loop.close()

    # -- commands ----------------------------------------------------------------------------------
    async def stop(self) -> None:
        self.calls.append(("stop",))

    async def disconnect(self) -> None:
        self.calls.append(("disconnect",))

    async def reset_navigation(self) -> None:
        self.calls.append(("reset_navigation",))
        self.pose = Pose()

    async def get_position(self) -> Pose:
        return Pose(self.pose.x, self.pose.y, self.pose.heading)

    async def move(self, distance: float) -> Pose | None:
        self._moves += 1
        self.calls.append(("move", float(distance)))
        if self._disable_motors:
            return None
        if self._moves in self.fail_on_move:
            raise RuntimeError("BLE write failed")
        if self._moves in self.bump_on_move:
            self.fire_bump()
            await asyncio.sleep(self.move_s)
            distance = distance / 2.0  # stopped halfway by the bumper
        await asyncio.sleep(self.move_s)
        h = math.radians(self.pose.heading)
        self.pose.x += distance * math.cos(h)
        self.pose.y += distance * math.sin(h)
        return self.pose

    async def turn_left(self, angle: float) -> Pose:
        self.calls.append(("turn_left", float(angle)))
        await asyncio.sleep(self.move_s)
        self.pose.heading += angle
        return self.pose

    async def turn_right(self, angle: float) -> Pose:
        self.calls.append(("turn_right", float(angle)))
        await asyncio.sleep(self.move_s)
        self.pose.heading -= angle
        return self.pose


class FakeSDK:
    """What the backend receives as `sdk=`: records the Create3 it builds."""

    Bluetooth = Bluetooth

    def __init__(self, configure=None) -> None:
        self.robot: Create3 | None = None
        self._configure = configure

    def Create3(self, backend: Bluetooth) -> Create3:  # noqa: N802 (mirrors the SDK's class name)
        self.robot = Create3(backend)
        if self._configure:
            self._configure(self.robot)
        return self.robot
