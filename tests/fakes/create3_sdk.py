"""A stand-in for `irobot_edu_sdk` 0.6.0 and the Create 3 at the other end of its Bluetooth link.

Checked against the released irobot-edu-sdk 0.6.0 (wheel `irobot_edu_sdk-0.6.0-py3-none-any.whl`) and the
Root/Create 3 BLE protocol notes (iRobotEducation/root-robot-ble-protocol, README). It has the SDK's
structure, so our backend meets the same behaviour it would meet on hardware:

- `Robot` (robot.py) keeps its program state at class level (`Robot.robots`, `Robot._run`); `play()` runs
  `_main` as a task and the loop forever, prints "Run event loop.", and on its way out runs `_finished`
  (stop + disconnect) only while `_run` is still True. `_run` is never reset after a normal end, so a
  second `play()` in one process prints "Robot program already running" and returns at once.
- Commands write one packet each through the backend (one at a time, in order: `Bluetooth._txlock`) and
  wait for the reply with `Completer.wait` (completer.py): whole seconds of `time.time()`, so a wait of
  `timeout` lasts more than `timeout` seconds. `move()` waits `DEFAULT_TIMEOUT + int(|cm| / 10)`,
  `turn()` `DEFAULT_TIMEOUT + int(|deg| / 100)`; with no reply they return the dead-reckoned pose, no error.
  With `_disable_motors` set (after a stall) they return None without writing.
- `stop()` is "Stop and Reset" (packet 0/3): the robot halts, cancels pending actions (their replies are
  never sent) and resets its position to (0, 0, 90 deg) (protocol: Reset Position).
- `Create3.__init__` sets `USE_ROBOT_POSE = True`: `get_position()` asks the robot (None when it does not answer).
- Events: a handler per packet type, run as a task by `_decode_packet`; `Event.run` skips a callback
  that is still running; bumper, cliff and stop-button conditions as in robot.py.
- The power button sends "Stop Project" (0/4): the SDK sets `Robot._run = False`, so `_read_packets`
  stops reading (every later reply is lost) while writes still go out, then runs the `when_stop` callbacks.
  The robot itself resets its position on the press.
- `Bluetooth(name=None, address=None)` (backend/bluetooth_desktop.py): `connect()` scans until a robot with
  that name (or any) is found, unless an address is given, and prints "Connecting to ...".

`Firmware` is the robot: what it received (`received`), its pose in cm/deg, battery, dock contacts, and
the faults a test injects (a bump or cliff part way through a move, a stall, a lost reply, a dropped link,
the power button).
"""

from __future__ import annotations

import asyncio
import math
import signal
import sys
import time
from dataclasses import dataclass, field


class BleakError(Exception):
    """What bleak raises on a write to a robot that is no longer connected."""


# -- getter_types.py ---------------------------------------------------------------------------------
class Pose:
    def __init__(self, x=0, y=0, heading=90):
        self.x, self.y, self.heading = x, y, heading

    def move(self, distance):  # getter_types.Pose.move: dead reckoning
        self.x += distance * math.cos(math.radians(self.heading))
        self.y += distance * math.sin(math.radians(self.heading))

    def turn_left(self, angle):
        self.heading += angle

    def set(self, x, y, heading):
        self.x, self.y, self.heading = x, y, heading

    def set_from_packet(self, packet):  # None when the robot did not answer
        if packet:
            self.x, self.y, self.heading = packet.payload
            return self
        return None


class Bumpers:
    def __init__(self):
        self.left = self.right = False


class CliffSensor:
    def __init__(self):
        self.disable_motors = self.left = self.front_left = self.right = self.front_right = False


class MotorStall:
    def __init__(self):
        self.motor = self.cause = 0


class Battery:
    def __init__(self):
        self.millivolts = self.percent = 0


class DockingSensor:
    def __init__(self):
        self.contacts = None
        self.sensors = (None, None, None)


# -- packet.py, completer.py, event.py ---------------------------------------------------------------
@dataclass
class Packet:
    dev: int
    cmd: int
    inc: int
    payload: tuple = ()


class Completer:
    def __init__(self):
        self._flag, self._data = False, None

    async def wait(self, timeout=None):  # completer.py: whole seconds of time.time()
        start = int(time.time())
        while not self._flag:
            if timeout and int(time.time()) - start > timeout:
                break
            await asyncio.sleep(0)
        return self._data

    def complete(self, data=None):
        self._flag, self._data = True, data


class Event:
    def __init__(self, condition, task):
        self.condition, self.task, self.is_running = condition, task, False

    async def run(self, device):  # event.py: a callback still running is not started again
        if not self.is_running:
            self.is_running = True
            await self.task(device)
            self.is_running = False


# -- the robot ---------------------------------------------------------------------------------------
@dataclass
class Firmware:
    """The Create 3 across the link. Pose in cm and degrees (heading 90 along +y after a reset)."""

    name: str = "Create3-FAKE"
    address: str = "AA:BB:CC:DD:EE:FF"
    battery_mv: int = 14800
    battery_pct: int = 80
    docked: bool = False
    answers_battery: bool = True
    answers_dock: bool = True
    move_s: float = 0.02  # how long one drive or rotate takes
    bump_at: dict[int, float] = field(default_factory=dict)  # motion number (1-based) -> fraction driven at the bump
    cliff_at: dict[int, float] = field(default_factory=dict)
    stall_at: dict[int, float] = field(default_factory=dict)
    button_at: dict[int, float] = field(default_factory=dict)  # the power button pressed part way through
    lose_reply: set[int] = field(default_factory=set)  # motions that complete but whose reply is lost
    slow: set[int] = field(default_factory=set)  # motions that take 10x move_s
    x: float = 0.0
    y: float = 0.0
    heading: float = 90.0
    received: list[tuple] = field(default_factory=list)  # what the robot got: ('stop',), ('move', cm), ...
    connected: bool = False
    link_up: bool = True
    motions: int = 0
    _notify: object = None
    _pending: asyncio.Task | None = None
    _evt: int = 0

    def reset_pose(self) -> None:
        self.x, self.y, self.heading = 0.0, 0.0, 90.0

    def names(self) -> list[str]:
        return [r[0] for r in self.received]

    def send(self, dev, cmd, inc, payload=()) -> None:
        if self.connected and self.link_up and self._notify is not None:
            self._notify(Packet(dev, cmd, inc, tuple(payload)))

    def event(self, dev, cmd, payload=()) -> None:
        self._evt = (self._evt + 1) % 256
        self.send(dev, cmd, self._evt, payload)

    def drop_link(self) -> None:
        """Out of range, or the robot switched off: nothing more goes either way."""
        self.link_up = False

    def press_power_button(self) -> None:
        """Stop Project: the robot halts, resets its position and tells the SDK (protocol: Stop Project)."""
        self.received.append(("power_button",))
        self._cancel()
        self.reset_pose()
        self.event(0, 4)

    def _cancel(self) -> None:
        if self._pending is not None and not self._pending.done():
            self._pending.cancel()
        self._pending = None

    def receive(self, packet: Packet) -> None:
        dev, cmd, inc, p = packet.dev, packet.cmd, packet.inc, packet.payload
        if (dev, cmd) == (0, 3):  # Stop and Reset
            self.received.append(("stop",))
            self._cancel()
            self.reset_pose()
        elif (dev, cmd) == (0, 6):
            self.received.append(("disconnect",))
        elif (dev, cmd) == (1, 15):
            self.received.append(("reset_position",))
            self.reset_pose()
        elif (dev, cmd) == (1, 16):
            self.send(1, 16, inc, (round(self.x, 1), round(self.y, 1), round(self.heading, 1)))
        elif (dev, cmd) == (14, 1):
            if self.answers_battery:
                self.send(14, 1, inc, (self.battery_mv, self.battery_pct))
        elif (dev, cmd) == (19, 1):
            if self.answers_dock:
                self.send(19, 1, inc, (int(self.docked), 0, 0, 0))
        elif (dev, cmd) in ((1, 8), (1, 12)):
            self.received.append(("move" if cmd == 8 else "rotate", p[0] / 10))
            self._cancel()  # a new movement command interrupts the previous one
            self.motions += 1
            self._pending = asyncio.get_running_loop().create_task(self._motion(cmd, inc, p[0] / 10, self.motions))

    async def _motion(self, cmd: int, inc: int, amount: float, n: int) -> None:
        duration = self.move_s * (10 if n in self.slow else 1)
        kinds = {"bump": self.bump_at, "cliff": self.cliff_at, "stall": self.stall_at, "button": self.button_at}
        faults = [(at[n], kind) for kind, at in kinds.items() if n in at]
        done = 0.0
        for frac, kind in sorted(faults):
            await self._drive(cmd, amount, duration, done, frac)
            done = frac
            if kind == "bump":
                self.event(12, 0, (0x80,))  # left bumper pressed; the robot pushes on, going nowhere
            elif kind == "cliff":
                self.event(20, 0, (0x04,))  # front-left cliff: the robot disables its motors
            elif kind == "stall":
                self.event(1, 29, (0, 3))  # left wheel, under speed
            else:
                self._pending = None
                self.press_power_button()
                return
            await asyncio.Event().wait()  # stuck until a Stop (or a new motion) cancels it: no reply
        await self._drive(cmd, amount, duration, done, 1.0)
        if n not in self.lose_reply:
            self.send(1, cmd, inc, (round(self.x, 1), round(self.y, 1), round(self.heading, 1)))

    async def _drive(self, cmd: int, amount: float, duration: float, a: float, b: float, ticks: int = 20) -> None:
        """Move from fraction a to b of the motion in small steps (a Stop catches it part way)."""
        for _ in range(ticks):
            await asyncio.sleep(duration * (b - a) / ticks)
            self._advance(cmd, amount * (b - a) / ticks)

    def _advance(self, cmd: int, amount: float) -> None:
        if cmd == 8:
            h = math.radians(self.heading)
            self.x += amount * math.cos(h)
            self.y += amount * math.sin(h)
        else:
            self.heading -= amount  # rotate: positive angles turn clockwise (right)


# -- backend/bluetooth_desktop.py --------------------------------------------------------------------
class Bluetooth:
    """`Bluetooth(name=None, address=None)`: scans until it finds the robot unless the address is given."""

    def __init__(self, name: str | None = None, address: str | None = None, *, firmware: Firmware) -> None:
        self._name, self._address, self._device = name, address, None
        self._firmware = firmware
        self._queue: list[Packet] = []
        self._txlock = asyncio.Lock()
        self._client = None

    async def connect(self):
        fw = self._firmware
        while not self._address:  # "This method does not exit until a robot is found"
            if self._name is None or self._name == fw.name:
                self._address, self._device = fw.address, fw
            else:
                await asyncio.sleep(0.01)
        if self._device is not None:
            print(f"Connecting to {fw.name} ({fw.address})")
        else:
            print(f"Connecting to {self._address}")
        if self._address != fw.address:
            raise BleakError(f"Device with address {self._address} was not found.")
        self._client = fw
        fw.connected = True
        fw._notify = self._queue.append
        fw.received.append(("connected",))

    async def is_connected(self) -> bool:
        return self._client is not None and self._firmware.link_up

    async def disconnect(self):
        if await self.is_connected():
            self._firmware.connected = False
        self._client = None

    async def read_packet(self) -> Packet:
        while not self._queue:
            await asyncio.sleep(0)
        return self._queue.pop(0)

    async def write_packet(self, packet: Packet):
        if self._client:
            async with self._txlock:
                await asyncio.sleep(0.001)  # one GATT write with response
                if not self._firmware.link_up:
                    raise BleakError("Not connected")
                self._firmware.receive(packet)


# -- robot.py ----------------------------------------------------------------------------------------
def _exit_handler(signum, frame):
    print("Caught keyboard interrupt, program stopping.")
    sys.exit(0)


class Robot:
    DEFAULT_TIMEOUT = 3
    robots: list = []  # class-level program state, as in robot.py
    _run = False

    def __init__(self, backend):
        Robot.robots.append(self)
        self._backend = backend
        self.on_data_reception = getattr(self._backend, "on_data_reception", None)
        self.pose = Pose()
        self._inc = 0
        self._disable_motors = False
        self._loop = asyncio.get_event_loop()
        self._responses: dict = {}
        self._events = {(0, 4): self._when_stop_button_handler, (1, 29): self._when_motor_stalled_handler,
                        (12, 0): self._when_bumped_handler, (14, 0): self._when_battery_handler,
                        (20, 0): self._when_cliff_sensor_handler}
        self._when_play, self._when_stop_button, self._when_motor_stalled = [], [], []
        self._when_bumped, self._when_battery, self._when_cliff_sensor = [], [], []
        self.motor_stall, self.bumpers, self.battery, self.cliff_sensor = MotorStall(), Bumpers(), Battery(), CliffSensor()
        self.USE_ROBOT_POSE = False
        for name in ("SIGINT", "SIGTERM", "SIGTSTP", "SIGQUIT", "SIGHUP"):  # robot.py takes them over
            if hasattr(signal, name):
                signal.signal(getattr(signal, name), _exit_handler)

    @property
    def inc(self):
        inc = self._inc
        self._inc = (self._inc + 1) % 256
        return inc

    async def _finished(self):
        if self._run:
            for r in Robot.robots:
                if await r._backend.is_connected():  # (0.6.0 forgets the await: always true; same outcome here)
                    await r.stop()
                    await r.disconnect()
                    await r._backend.disconnect()

    def _decode_packet(self, packet):
        key = (packet.dev, packet.cmd)
        if key in self._events:
            self._loop.create_task(self._events[key](packet))
            return
        completer = self._responses.pop((packet.dev, packet.cmd, packet.inc), None)
        if completer is not None:
            completer.complete(packet)

    async def _read_packets(self):
        while Robot._run and await self._backend.is_connected():
            await asyncio.sleep(0)
            self._decode_packet(await self._backend.read_packet())

    async def _main(self):
        if not await self._backend.is_connected():
            await self._backend.connect()
        Robot._run = True
        await self.stop()
        for event in self._when_play:
            if not event.is_running:
                self._loop.create_task(event.task(self))
        if not callable(self.on_data_reception):
            await self._read_packets()

    # event handlers (robot.py)
    async def _when_stop_button_handler(self, packet):
        Robot._run = False
        for r in Robot.robots:
            stop_program = getattr(r._backend, "stop_program", None)
            if callable(stop_program):
                stop_program()
            for event in r._when_stop_button:
                await event.run(self)

    async def _when_motor_stalled_handler(self, packet):
        self._disable_motors = True
        self.motor_stall.motor, self.motor_stall.cause = packet.payload[0], packet.payload[1]
        for event in self._when_motor_stalled:
            await event.run(self)

    async def _when_bumped_handler(self, packet):
        self.bumpers.left = packet.payload[0] & 0x80 != 0
        self.bumpers.right = packet.payload[0] & 0x40 != 0
        for event in self._when_bumped:
            if not event.condition and (self.bumpers.left or self.bumpers.right):
                await event.run(self)
                continue
            if len(event.condition) > 1 and ((event.condition[0] and self.bumpers.left) or (event.condition[1] and self.bumpers.right)):
                await event.run(self)

    async def _when_battery_handler(self, packet):
        self.battery.millivolts, self.battery.percent = packet.payload[0], packet.payload[1]
        for event in self._when_battery:
            await event.run(self)

    async def _when_cliff_sensor_handler(self, packet):
        self.cliff_sensor.disable_motors = packet.payload[0] != 0
        self.cliff_sensor.front_left = packet.payload[0] & 0x04 != 0
        for event in self._when_cliff_sensor:
            if not event.condition and self.cliff_sensor.disable_motors:
                await event.run(self)
            elif 0 < len(event.condition) < 3:
                if event.condition[0] == self.cliff_sensor.disable_motors:
                    await event.run(self)

    # registration (robot.py)
    def when_play(self, callback):
        self._when_play.append(Event(True, callback))

    def when_stop(self, callback):
        self._when_stop_button.append(Event(True, callback))

    def when_motor_stalled(self, condition, callback):
        self._when_motor_stalled.append(Event(condition, callback))

    def when_bumped(self, condition, callback):
        self._when_bumped.append(Event(condition, callback))

    def when_battery(self, condition, callback):
        self._when_battery.append(Event(condition, callback))

    def when_cliff_sensor(self, condition, callback):
        self._when_cliff_sensor.append(Event(condition, callback))

    def play(self):
        if Robot._run:
            print("🟧 Robot program already running")
            return
        try:
            for r in Robot.robots:
                r._main_task = self._loop.create_task(r._main())
            print("Run event loop.")
            self._loop.run_forever()
        except KeyboardInterrupt:
            print("Caught keyboard interrupt exception, program stopping.")
            Robot._run = False
        except SystemExit:
            Robot._run = False
        finally:
            for task in asyncio.all_tasks(self._loop):
                task.cancel()
            if not self._loop.is_running():
                self._loop.run_until_complete(self._finished())
                self._loop.close()

    # commands (robot.py)
    async def _request(self, dev, cmd, payload=(), timeout=None):
        inc = self.inc
        completer = Completer()
        self._responses[(dev, cmd, inc)] = completer
        await self._backend.write_packet(Packet(dev, cmd, inc, tuple(payload)))
        return await completer.wait(self.DEFAULT_TIMEOUT if timeout is None else timeout)

    async def stop(self):
        """Stop and reset robot."""
        await self._backend.write_packet(Packet(0, 3, self.inc))

    async def disconnect(self):
        await self._backend.write_packet(Packet(0, 6, self.inc))

    async def get_battery_level(self):
        packet = await self._request(14, 1)
        return (packet.payload[0], packet.payload[1]) if packet else (0, 0)

    async def move(self, distance):
        if self._disable_motors:
            return
        packet = await self._request(1, 8, (int(distance * 10),), self.DEFAULT_TIMEOUT + int(abs(distance) / 10))
        if self.USE_ROBOT_POSE and packet:
            return self.pose.set_from_packet(packet)
        self.pose.move(distance)
        return self.pose

    async def turn(self, direction, angle):
        if self._disable_motors:
            return
        if direction == 0:  # Dir.LEFT
            angle = -angle
        packet = await self._request(1, 12, (int(angle * 10),), self.DEFAULT_TIMEOUT + int(abs(angle) / 100))
        if self.USE_ROBOT_POSE and packet:
            return self.pose.set_from_packet(packet)
        self.pose.turn_left(-angle)
        return self.pose

    async def turn_left(self, angle):
        return await self.turn(0, angle)

    async def turn_right(self, angle):
        return await self.turn(1, angle)

    async def reset_navigation(self):
        if self.USE_ROBOT_POSE:
            await self._backend.write_packet(Packet(1, 15, self.inc))
        self.pose.set(0, 0, 90)

    async def get_position(self):
        if self.USE_ROBOT_POSE:
            return self.pose.set_from_packet(await self._request(1, 16))
        return self.pose


class Create3(Robot):  # create3.py
    def __init__(self, backend):
        super().__init__(backend=backend)
        self.docking_sensor = DockingSensor()
        self.USE_ROBOT_POSE = True

    async def get_docking_values(self):
        packet = await self._request(19, 1)
        if packet:
            return {"timestamp": 0, "contacts": packet.payload[0], "IR sensor 0": 0, "IR sensor 1": 0, "IR sensor 2": 0}
        return None


class FakeSDK:
    """What the backend receives as `sdk=`: `Create3`, and `Bluetooth` that reaches `firmware`."""

    def __init__(self, firmware: Firmware | None = None, default_timeout: int | None = None) -> None:
        self.firmware = firmware or Firmware()
        self.robot: Create3 | None = None
        self.default_timeout = default_timeout
        self.backends: list[Bluetooth] = []

    def Bluetooth(self, name: str | None = None, address: str | None = None) -> Bluetooth:  # noqa: N802 (the SDK's name)
        backend = Bluetooth(name, address, firmware=self.firmware)
        self.backends.append(backend)
        return backend

    def Create3(self, backend) -> Create3:  # noqa: N802
        self.robot = Create3(backend)
        if self.default_timeout is not None:
            self.robot.DEFAULT_TIMEOUT = self.default_timeout
        return self.robot

    def press_power_button(self) -> None:
        """From the test's thread: the press happens on the SDK's loop, as a BLE notification would."""
        self.robot._loop.call_soon_threadsafe(self.firmware.press_power_button)


# -- the real SDK's classes over the same firmware ----------------------------------------------------
try:  # irobot-edu-sdk installed (`pip install irobot-edu-sdk==0.6.0 --no-deps` is enough: bleak is not imported)
    from struct import pack, unpack

    from irobot_edu_sdk import robot as _real_robot
    from irobot_edu_sdk.create3 import Create3 as _RealCreate3
    from irobot_edu_sdk.packet import Packet as _RealPacket
except ImportError:  # pragma: no cover - depends on the environment
    _real_robot = None

_POSE_REPLIES = {(1, 16), (1, 8), (1, 12)}


def _to_wire(p: Packet):
    """A firmware packet as the robot sends it (payload layouts from the protocol notes and robot.py's unpacks)."""
    d = p.payload
    if (p.dev, p.cmd) in _POSE_REPLIES:
        body = pack(">Iiih", 0, int(round(d[0] * 10)), int(round(d[1] * 10)), int(round(d[2] * 10)))
    elif (p.dev, p.cmd) == (14, 1):
        body = pack(">IHB", 0, d[0], d[1])
    elif (p.dev, p.cmd) == (19, 1):
        body = pack(">IBBBBHHHH", 0, d[0], 0, 0, 0, 0, 0, 0, 0)
    else:  # events: a timestamp, then the state bytes
        body = bytes(4) + bytes(d)
    return _RealPacket(p.dev, p.cmd, p.inc, body, force_crc=True)


class WireBluetooth(Bluetooth):
    """The fake link carrying the real SDK's packets (20 bytes with CRC) to and from the firmware."""

    async def connect(self):
        await super().connect()
        self._firmware._notify = lambda p: self._queue.append(_to_wire(p))

    async def write_packet(self, packet):
        amount = (unpack(">i", packet.payload[0:4])[0],) if (packet.dev, packet.cmd) in ((1, 8), (1, 12)) else ()
        await super().write_packet(Packet(packet.dev, packet.cmd, packet.inc, amount))


class RealSDK(FakeSDK):
    """irobot-edu-sdk's own Create3 (robot.py, create3.py, completer.py, event.py) over the fake firmware:
    the same tests run against it, which checks that the fake above behaves like the real SDK."""

    def Bluetooth(self, name: str | None = None, address: str | None = None) -> Bluetooth:  # noqa: N802
        backend = WireBluetooth(name, address, firmware=self.firmware)
        self.backends.append(backend)
        return backend

    def Create3(self, backend):  # noqa: N802
        self.robot = _RealCreate3(backend)
        if self.default_timeout is not None:
            self.robot.DEFAULT_TIMEOUT = self.default_timeout
        return self.robot


def real_sdk_available() -> bool:
    return _real_robot is not None


def fresh_process() -> None:
    """The SDK's class-level program state as in a new interpreter (tests share one process)."""
    for base in (Robot, getattr(_real_robot, "Robot", None)):
        if base is not None:
            base.robots.clear()
            base._run = False
