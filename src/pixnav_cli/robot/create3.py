"""iRobot Create 3 over Bluetooth through the iRobot Education Python SDK (`irobot-edu-sdk`, 0.6.x).

The SDK is asyncio-based and owns its program loop (`robot.play()` runs until the program ends). We run
that loop in a background thread and submit coroutines to it, which gives the drive loop a plain blocking
API. What the SDK does that this backend works around (read in irobot-edu-sdk 0.6.0's source):

- `stop()` is the protocol's "Stop and Reset": the robot halts, cancels pending actions and resets its
  position to (0, 0, 90 deg). We keep a world frame across those resets: every stop starts a new frame
  generation whose origin is where the robot was at the reset (asked with a position request written just
  before the stop while a motion is in flight, else the last pose read while it stood still).
- A move whose reply never comes (a stop cancelled it, or the link lost it) is given up on by the SDK after
  `DEFAULT_TIMEOUT + int(|cm| / 10)` s (turns: `+ int(|deg| / 100)`) and returned as a dead-reckoned pose,
  with no error. A hazard or a Stop releases our wait at once; a motion that ran into the SDK's timeout is
  a fault (RobotError), never a completed step.
- The power button sends "Stop Project": the SDK then stops reading packets but still writes. We handle
  it as an e-stop (stop, end the run with `PowerButtonStop`).
- After a wheel stall the SDK silently ignores motion commands (they return None) for the rest of the
  program: the run ends with an error naming the fix.
- It prints to stdout ("Run event loop.", "Connecting to ..."): those go to stderr here (`--json`).
- It keeps its program state at class level and never resets it after a normal end; `_end_sdk_program` is
  the one place that touches that private state, so a second connect in one process works.

SDK conventions: distances in cm, angles in degrees, `get_position()` is (x, y, heading) with heading 90
looking along +y at reset; with `USE_ROBOT_POSE` that is the robot's own odometry. `odometry()` reports
the world frame: the robot's pose at connect (yaw 0 = initial heading, metres, radians).
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import signal
import sys
import threading
import time
from collections.abc import Awaitable, Callable
from concurrent.futures import TimeoutError as FutureTimeout
from types import SimpleNamespace
from typing import Any

from pixnav_cli.actions import Action
from pixnav_cli.errors import RobotError, missing_extra
from pixnav_cli.robot.base import (
    BASE_ACTIONS,
    ActResult,
    Capabilities,
    Odometry,
    Robot,
    RobotEStop,
    register_robot,
)

#: signals the SDK's Robot constructor takes over (it makes SIGINT call sys.exit(0)); we restore ours
_SDK_SIGNALS = [s for s in ("SIGINT", "SIGTERM", "SIGTSTP", "SIGQUIT", "SIGHUP") if hasattr(signal, s)]
#: how long stop() waits for the Stop packet to be written
STOP_WAIT_S = 2.0
#: how often a motion in flight checks that the Bluetooth link is still up
LINK_POLL_S = 0.05

Pose2D = tuple[float, float, float]  # x_m, y_m, yaw_rad


class PowerButtonStop(RobotEStop):
    """The Create 3's power button was pressed (the SDK's "stop project"): the run ends as an e-stop."""


def _sdk_xyh(pose: Any) -> tuple[float, float, float]:
    """The values of an SDK pose, read at once: `get_position()` and `move()` return the robot's one mutable
    pose object, which a later answer (in another reset's frame) overwrites."""
    return (float(pose.x), float(pose.y), float(pose.heading))


def load_sdk() -> Any:
    """The real SDK as an object with `Create3`, `Bluetooth` (tests inject a fake with the same shape)."""
    try:
        from irobot_edu_sdk.backend.bluetooth import Bluetooth
        from irobot_edu_sdk.robots import Create3
    except ImportError:
        raise missing_extra("irobot-edu-sdk", "create3") from None
    return SimpleNamespace(Create3=Create3, Bluetooth=Bluetooth)


def sdk_pose_to_odometry(x_cm: float, y_cm: float, heading_deg: float) -> Pose2D:
    """SDK pose (heading 90 = heading at its last reset, +y ahead) -> that reset's frame (x ahead, y left, yaw CCW)."""
    return (y_cm / 100.0, -x_cm / 100.0, math.radians(heading_deg - 90.0))


def compose(origin: Pose2D, local: Pose2D) -> Pose2D:
    """`local`, a pose in the frame whose world pose is `origin`, in the world frame (yaw wrapped to [-pi, pi))."""
    ox, oy, oyaw = origin
    x, y, yaw = local
    c, s = math.cos(oyaw), math.sin(oyaw)
    return (ox + c * x - s * y, oy + s * x + c * y, (oyaw + yaw + math.pi) % (2 * math.pi) - math.pi)


def sdk_timeout_s(robot: Any, action: Action, amount: float) -> float:
    """How long the SDK waits for a motion's reply before it dead-reckons (robot.py `move`, `turn`)."""
    base = getattr(robot, "DEFAULT_TIMEOUT", 3)
    return base + int(abs(amount) / (10 if action == Action.MOVE_AHEAD else 100))


def _end_sdk_program(robot: Any) -> None:
    """irobot-edu-sdk 0.6 keeps its program state at class level (`Robot.robots`, `Robot._run`) and leaves
    `_run` True after a normal end, so a later `play()` in the same process prints "Robot program already
    running" and never connects. No public API resets it: this is the one place that touches it."""
    for klass in type(robot).__mro__:
        if "_run" in vars(klass):
            klass._run = False
            robots = vars(klass).get("robots")
            if isinstance(robots, list) and robot in robots:
                robots.remove(robot)
            return


class _Link:
    """The SDK's Bluetooth backend, watched through the SDK's public `Backend` interface: it records a failed
    connect (the SDK's connect task would die unseen) and a failed write (a dropped link)."""

    def __init__(self, inner: Any) -> None:
        self.inner = inner
        self.connect_error: BaseException | None = None
        self.write_error: BaseException | None = None

    async def connect(self) -> None:
        try:
            await self.inner.connect()
        except Exception as exc:
            self.connect_error = exc
            raise

    async def is_connected(self) -> bool:
        try:
            return bool(await self.inner.is_connected())
        except Exception:
            return False

    async def disconnect(self) -> None:
        await self.inner.disconnect()

    async def read_packet(self) -> Any:
        return await self.inner.read_packet()

    async def write_packet(self, packet: Any) -> None:
        try:
            await self.inner.write_packet(packet)
        except Exception as exc:
            self.write_error = exc
            raise


@contextlib.contextmanager
def _signals_kept() -> Any:
    """The SDK's Robot constructor replaces our signal handlers (SIGINT -> sys.exit(0)): put ours back."""
    in_main = threading.current_thread() is threading.main_thread()
    saved = {name: signal.getsignal(getattr(signal, name)) for name in _SDK_SIGNALS} if in_main else {}
    try:
        yield
    finally:
        for name, handler in saved.items():
            signal.signal(getattr(signal, name), handler)


@register_robot("create3")
class Create3Robot(Robot):
    def __init__(self, cfg, backend_cfg, sdk: Any = None) -> None:
        self.cfg = cfg
        self.bcfg = backend_cfg
        self._sdk = sdk
        self._robot: Any = None
        self._link: _Link | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread: threading.Thread | None = None
        self._ready = threading.Event()
        self._loop_error: BaseException | None = None
        self._closing = False
        # faults that end the run (set on the SDK's loop)
        self._hazard: str | None = None
        self._estop: str | None = None
        self._lost: str | None = None
        self._stalled = False
        # the world frame across the SDK's resets: generation -> world pose of that reset's origin
        self._gen = 0
        self._origins: dict[int, Pose2D] = {0: (0.0, 0.0, 0.0)}
        self._pose: Odometry | None = None
        self._in_motion = False
        self._halted = asyncio.Event()
        self._origin_known = asyncio.Event()

    @property
    def capabilities(self) -> Capabilities:
        return Capabilities(actions=BASE_ACTIONS, odometry=True, camera=False)

    # -- lifecycle ---------------------------------------------------------------------------------
    def connect(self) -> None:
        sdk = self._sdk if self._sdk is not None else load_sdk()
        loop = asyncio.new_event_loop()
        asyncio.set_event_loop(loop)  # the SDK's Robot picks up the current loop in its constructor
        try:
            with _signals_kept():
                link = _Link(sdk.Bluetooth(name=self.bcfg.name, address=self.bcfg.address))
                robot = sdk.Create3(link)
        finally:
            asyncio.set_event_loop(None)
        robot.USE_ROBOT_POSE = True  # Create3's default: poses from the robot's odometry, not dead reckoning
        self._robot, self._link, self._loop = robot, link, loop
        self._register_events(robot)
        self._thread = threading.Thread(target=self._run_loop, name="create3-sdk", daemon=True)
        with contextlib.redirect_stdout(sys.stderr):  # "Run event loop.", "Connecting to ...": keep stdout for results
            self._thread.start()
            ready = self._wait_ready(self.bcfg.connect_timeout_s)
        if not ready:
            self.disconnect()
            raise self._connect_error()
        try:
            self._call(robot.reset_navigation(), 5.0, "reset its odometry")
            self._pose = (0.0, 0.0, 0.0, 0.0)
            self._preflight()
        except BaseException:
            self.stop()
            self.disconnect()
            raise

    def _register_events(self, robot: Any) -> None:
        async def on_play(_robot: Any) -> None:
            self._ready.set()

        def hazard(name: str) -> Callable[[Any], Awaitable[None]]:
            async def on_hazard(_robot: Any) -> None:
                self._hazard = name
                self._stalled = self._stalled or name == "stall"  # the SDK ignores motion from now on
                await self._halt()

            return on_hazard

        async def on_stop_project(_robot: Any) -> None:  # the SDK reads no more packets; writes still go out
            self._estop = "the Create 3's power button was pressed (stop project)"
            await self._halt(probe=False)

        robot.when_play(on_play)
        robot.when_bumped([], hazard("bump"))  # an empty condition fires when either bumper is pressed
        robot.when_cliff_sensor([True], hazard("cliff"))  # fires when the cliff sensors disable the motors
        robot.when_motor_stalled([], hazard("stall"))
        robot.when_stop(on_stop_project)

    def _wait_ready(self, timeout_s: float) -> bool:
        """Wait for the SDK's when_play; give up early when its Bluetooth connect failed or its loop ended."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self._ready.wait(0.1):
                return True
            if self._link is not None and self._link.connect_error is not None:
                self._loop_error = self._link.connect_error
                return False
            if self._thread is not None and not self._thread.is_alive():
                return False
        return self._ready.is_set()

    def _connect_error(self) -> RobotError:
        if self._loop_error is not None:
            return RobotError(
                f"Bluetooth connection to the Create 3 failed ({self._loop_error!r}): check that Bluetooth is on "
                "(bluetoothd and D-Bus running, `bluetoothctl show`), the robot is awake and robot.backend.address is right"
            )
        who = f"named '{self.bcfg.name}'" if self.bcfg.name else "(any name)"
        who = f"at {self.bcfg.address}" if self.bcfg.address else who
        return RobotError(
            f"no Create 3 {who} answered over Bluetooth within {self.bcfg.connect_timeout_s:g} s: switch it on, "
            "free it from other apps, or set --set robot.backend.connect_timeout_s=60"
        )

    def _preflight(self) -> None:
        """Before the first motion: enough battery, and not on the dock."""
        r, b = self._robot, self.bcfg
        if b.min_battery_pct > 0:
            millivolts, percent = self._call(r.get_battery_level(), 5.0, "report its battery level")
            if (millivolts, percent) == (0, 0):  # the SDK's answer when the robot did not reply
                raise RobotError(
                    "the Create 3 did not report its battery level: check the Bluetooth link, or skip the check "
                    "with --set robot.backend.min_battery_pct=0"
                )
            if percent < b.min_battery_pct:
                raise RobotError(
                    f"the Create 3's battery is at {percent}% ({millivolts / 1000:.1f} V), below "
                    f"robot.backend.min_battery_pct={b.min_battery_pct:g}: charge it on its dock, then rerun"
                )
        if b.check_dock:
            dock = self._call(r.get_docking_values(), 5.0, "report its dock contacts")
            if dock is None:
                raise RobotError(
                    "the Create 3 did not say whether it is on its dock: update its firmware, or skip the check "
                    "with --set robot.backend.check_dock=false"
                )
            if dock.get("contacts"):
                raise RobotError(
                    "the Create 3 is on its dock: lift it off and set it on the floor facing away from the dock "
                    "(it drives forward from there), then rerun"
                )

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
            if self._link is not None and self._link.write_error is not None:
                self._lost = f"a Bluetooth write failed ({self._link.write_error!r})"
                raise self._lost_error(what) from exc
            raise RobotError(f"the Create 3 SDK failed to {what} ({exc!r}): check the connection and rerun") from exc

    def _lost_error(self, what: str) -> RobotError:
        return RobotError(
            f"lost the Bluetooth link to the Create 3 (could not {what}; {self._lost}): it finishes at most the "
            "move it was given on its own; bring the laptop closer or charge the robot, then rerun"
        )

    # -- the world frame across the SDK's resets ---------------------------------------------------
    async def _send_stop(self) -> bool:
        """The SDK's stop ("Stop and Reset"); True when it was written to a connected robot."""
        if self._link is None or not await self._link.is_connected():
            return False  # (the SDK's write is a silent no-op once its client is gone)
        try:
            await self._robot.stop()
        except Exception:
            return False
        return True

    async def _halt(self, probe: bool | None = None) -> tuple[bool, asyncio.Future]:
        """Stop now and start a new frame generation. While a motion is in flight (or `probe`), a position
        request is written just before the stop (the backend writes one packet at a time, in order), so
        its answer says where the robot was at the reset. Returns (stop delivered, the rebase's future);
        an action in flight resumes once the rebase is done."""
        probe = self._in_motion if probe is None else probe
        probe_task, probe_gen = None, self._gen
        if probe and self._estop is None:  # after "stop project" the SDK reads no more replies
            probe_task = asyncio.ensure_future(self._robot.get_position())
            await asyncio.sleep(0)  # let its request take the link first
        self._gen += 1
        gen = self._gen
        self._origin_known.clear()
        delivered = await self._send_stop()
        rebase = asyncio.ensure_future(self._rebase(gen, probe_gen, probe_task))
        if self._in_motion:
            rebase.add_done_callback(lambda _f: self._halted.set())
        return delivered, rebase

    async def _rebase(self, gen: int, probe_gen: int, probe_task: asyncio.Future | None) -> None:
        here: Odometry | None = None
        if probe_task is not None:
            try:
                pose = await probe_task
            except Exception:
                pose = None
            if pose is not None:
                here = await self._to_world(probe_gen, _sdk_xyh(pose))
        if here is None:  # no answer: the last pose read (the robot stood there, or started its motion there)
            here = self._pose or (0.0, 0.0, 0.0, 0.0)
        self._origins[gen] = here[:3]
        self._pose = here
        self._origin_known.set()

    async def _to_world(self, gen: int, xyh: tuple[float, float, float]) -> Odometry:
        """The SDK's (x, y, heading) of reset generation `gen` in the world frame (waits for that origin)."""
        while gen not in self._origins:  # that generation's rebase is still waiting for its probe
            await self._origin_known.wait()
        x, y, yaw = compose(self._origins[gen], sdk_pose_to_odometry(*xyh))
        return (x, y, yaw, 0.0)

    async def _read_pose(self) -> Odometry | None:
        gen = self._gen  # the frame the answer will be in: requests and stops go out in this order
        pose = await self._robot.get_position()
        if pose is None:
            return None
        world = await self._to_world(gen, _sdk_xyh(pose))
        if gen == self._gen:
            self._pose = world
        return world

    # -- actions -----------------------------------------------------------------------------------
    def act(self, action: Action) -> ActResult:
        action = Action(action)
        if (done := self._stop_or_refuse(action, "the Create 3")) is not None:
            return done
        self._check_can_move()
        r = self._robot
        if action == Action.MOVE_AHEAD:
            amount, what = self.cfg.actions.forward_m * 100.0, "move ahead"
            start = lambda: r.move(amount)  # noqa: E731
        elif action == Action.TURN_LEFT:
            amount, what = self.cfg.actions.turn_deg, "turn left"
            start = lambda: r.turn_left(amount)  # noqa: E731
        else:
            amount, what = self.cfg.actions.turn_deg, "turn right"
            start = lambda: r.turn_right(amount)  # noqa: E731
        sdk_s = sdk_timeout_s(r, action, amount)
        outcome = self._call(self._motion(start, sdk_s), sdk_s + self.bcfg.command_timeout_s, what)
        if outcome == "lost":
            self._lost = "the link dropped during the motion"
            self.stop()
            raise self._lost_error(what)
        self._check_can_move(after_hazard=True)
        if outcome == "disabled":
            self._stalled = True
            self._check_can_move()
        if outcome == "gave_up":
            raise RobotError(
                f"the Create 3 did not confirm the {what} within the SDK's {sdk_s:g} s (irobot-edu-sdk then reports "
                "a dead-reckoned pose, not where the robot is): it was stopped; check the Bluetooth range and that "
                "nothing holds the robot, then rerun"
            )
        hazard = self._hazard
        info = {"halted_by": "stop"} if outcome == "halted" and hazard is None else {}
        return ActResult(action, bumped=hazard is not None, hazard=hazard, pose=self.odometry(), info=info)

    def _check_can_move(self, after_hazard: bool = False) -> None:
        if self._estop is not None:
            raise PowerButtonStop(f"{self._estop}: the robot was stopped; press it again to wake the robot, then rerun")
        if self._lost is not None:
            raise self._lost_error("drive")
        if self._stalled and not after_hazard:
            raise RobotError("the Create 3 SDK disabled the motors after a wheel stall: free the wheels, then rerun")

    async def _motion(self, start: Callable[[], Awaitable[Any]], sdk_s: float) -> str:
        """One SDK motion -> 'done', 'halted' (a hazard or a Stop), 'lost' (link down), 'disabled' (the SDK
        ignored it after a stall) or 'gave_up' (the SDK's timeout ran out: its pose is dead reckoning)."""
        self._hazard = None
        self._halted.clear()
        self._in_motion = True
        try:
            t0 = time.time()  # the SDK's Completer measures whole seconds of time.time()
            move = asyncio.ensure_future(start())
            halted = asyncio.ensure_future(self._halted.wait())
            lost = asyncio.ensure_future(self._link_lost())
            await asyncio.wait({move, halted, lost}, return_when=asyncio.FIRST_COMPLETED)
            was_halted, was_lost = halted.done(), lost.done()
            halted.cancel()
            lost.cancel()
            if was_halted or was_lost or not move.done():
                move.cancel()  # the SDK would wait out its timeout for a reply the robot no longer sends
                return "halted" if was_halted else "lost"
            if move.result() is None:  # raises what the SDK raised
                return "disabled"
            if time.time() - t0 >= sdk_s:
                _, rebase = await self._halt(probe=True)
                await rebase
                return "gave_up"
            return "done"
        finally:
            self._in_motion = False

    async def _link_lost(self) -> None:
        while await self._link.is_connected():
            await asyncio.sleep(LINK_POLL_S)

    def odometry(self) -> Odometry | None:
        if self._robot is None:
            return None
        if self._estop is not None or self._lost is not None or not self._alive():
            return self._pose  # nothing answers any more: the last pose known
        return self._call(self._read_pose(), 5.0, "report its position")

    def stop(self) -> bool:
        if not self._alive():
            return False
        try:
            fut = asyncio.run_coroutine_threadsafe(self._halt(), self._loop)
            delivered, _rebase = fut.result(STOP_WAIT_S)
            return bool(delivered)
        except BaseException:  # never raise from stop: it runs on every exit path
            return False

    def disconnect(self) -> None:
        loop, thread = self._loop, self._thread
        if loop is None or thread is None:
            return
        self._closing = True
        if thread.is_alive():
            with contextlib.suppress(BaseException):  # drop the link: after "stop project" the SDK's cleanup does not
                asyncio.run_coroutine_threadsafe(self._close_link(), loop).result(3.0)

            def cancel_all() -> None:
                for task in asyncio.all_tasks(loop):
                    task.cancel()
                loop.call_soon(loop.stop)  # irobot-edu-sdk 0.6 runs `loop.run_forever()` in play()

            with contextlib.suppress(RuntimeError):
                loop.call_soon_threadsafe(cancel_all)  # play() then runs the SDK's own cleanup
            thread.join(10.0)
        if self._robot is not None:
            _end_sdk_program(self._robot)
        self._thread = None

    async def _close_link(self) -> None:
        if self._link is not None and await self._link.is_connected():
            with contextlib.suppress(Exception):
                await self._robot.disconnect()  # the robot drops the link (the protocol's Disconnect)
            with contextlib.suppress(Exception):
                await self._link.disconnect()
