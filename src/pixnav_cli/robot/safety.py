"""Safety: the frame-stall watchdog, step/duration limits, Stop on SIGINT/SIGTERM/SIGHUP, the e-stop key,
and the count of the stops that were (and were not) delivered.

The rule the drive loop keeps: whatever ends a run (the policy's Stop, a limit, Ctrl-C, the e-stop key, an
exception, a lost camera, a lost connection), the robot has been sent Stop before control leaves the loop,
and a stop the robot did not get (`Robot.stop()` returned False) is said out loud.
"""

from __future__ import annotations

import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from concurrent.futures import TimeoutError as FutureTimeout
from contextlib import contextmanager
from typing import TYPE_CHECKING

import numpy as np

from pixnav_cli.interrupts import StopSignal
from pixnav_cli.robot.camera import Camera, CameraEnded, CameraLost, CameraStalled, FrameAdapter

if TYPE_CHECKING:
    from pixnav_cli.robot.base import Robot

__all__ = ["CameraEnded", "CameraLost", "CameraStalled", "EStop", "FrameSource", "Limits", "StopSender", "stop_on_signal"]


class FrameSource:
    """Reads adapted frames from a camera; a read that takes longer than `stall_s` raises CameraStalled."""

    def __init__(self, camera: Camera, adapter: FrameAdapter | None, stall_s: float) -> None:
        self.camera = camera
        self.adapter = adapter
        self.stall_s = stall_s
        self._pool = None if camera.in_process else ThreadPoolExecutor(1, thread_name_prefix="camera-read")
        self._pending = None
        self.frames = 0

    def read(self) -> np.ndarray:
        if self._pool is None:
            rgb = self.camera.read()
        else:
            if self._pending is None:
                self._pending = self._pool.submit(self.camera.read)
            try:
                rgb = self._pending.result(timeout=self.stall_s)
            except FutureTimeout:
                raise CameraStalled(
                    f"no camera frame for {self.stall_s:g} s: the robot was stopped; check the camera, or raise "
                    "--set robot.safety.frame_stall_s"
                ) from None
            finally:
                if self._pending is not None and self._pending.done():
                    self._pending = None
        if rgb is None:
            if getattr(self.camera, "replay", False):
                raise CameraEnded(f"the replayed video ended after {self.frames} frames")
            raise CameraLost(f"lost the camera after {self.frames} frames: the robot was stopped; check the cable or stream and rerun")
        self.frames += 1
        return self.adapter(rgb) if self.adapter is not None else rgb

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)


def _print_stderr(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


class StopSender:
    """Sends Stop and counts what landed: `sent` delivered stops, `undelivered` the others, `last_delivered`
    the outcome of the latest. Each failure after a delivered stop is reported to `on_undelivered` (one line;
    the CLI prints it red); repeated failures while the link stays down are counted, not repeated."""

    def __init__(self, robot: Robot, on_undelivered: Callable[[str], None] | None = None) -> None:
        self.robot = robot
        self.on_undelivered = on_undelivered or _print_stderr
        self.sent = 0
        self.undelivered = 0
        self.last_delivered: bool | None = None

    def stop(self, when: str = "") -> bool:
        try:
            delivered = self.robot.stop() is True
        except Exception:  # the contract says stop() never raises; one that does has not stopped the robot
            delivered = False
        if delivered:
            self.sent += 1
        else:
            self.undelivered += 1
            if self.last_delivered is not False:
                where = f" {when}" if when else ""
                self.on_undelivered(
                    f"STOP NOT DELIVERED{where}: the {self.robot.type or 'robot'} robot did not get it and may still be "
                    "moving; stop it by hand (its power button) and check the connection"
                )
        self.last_delivered = delivered
        return delivered


class EStop:
    """The e-stop key: `trigger()` (called from the key reader's thread) stops the robot at once; while an
    action that started before the press is still in flight it keeps sending Stop every `resend_s`, so a
    motion command that raced the key is cut within that time. The drive loop ends at its next check
    (`pressed`), with reason `estop`.

    The loop marks each action with `acting()`: it sets the in-flight flag *before* it looks at `pressed`,
    and `trigger` sets `pressed` before it looks at the flag, so either the loop sees the press and does not
    move, or the trigger sees the action and keeps stopping it."""

    def __init__(self, stopper: StopSender, resend_s: float = 0.1, resend_for_s: float = 5.0) -> None:
        self.stopper = stopper
        self.pressed = threading.Event()
        self._acting = threading.Event()
        self.resend_s, self.resend_for_s = resend_s, resend_for_s

    def trigger(self) -> None:
        self.pressed.set()
        self.stopper.stop("on the e-stop key")
        deadline = time.monotonic() + self.resend_for_s
        while self._acting.is_set() and time.monotonic() < deadline:
            time.sleep(self.resend_s)
            self.stopper.stop("on the e-stop key")

    @contextmanager
    def acting(self) -> Iterator[bool]:
        """Around one robot action; yields False when the e-stop was pressed (then do not move)."""
        self._acting.set()
        try:
            yield not self.pressed.is_set()
        finally:
            self._acting.clear()


class Limits:
    """Max steps and max duration; `check()` returns the reason to end, or None."""

    def __init__(self, max_steps: int, max_duration_s: float) -> None:
        self.max_steps = max_steps
        self.max_duration_s = max_duration_s
        self.t0 = time.monotonic()

    @property
    def elapsed_s(self) -> float:
        return time.monotonic() - self.t0

    def check(self, steps: int) -> str | None:
        if steps >= self.max_steps:
            return "max_steps"
        if self.elapsed_s >= self.max_duration_s:
            return "max_duration"
        return None


#: Ctrl-C, `kill`, and the terminal going away (a dropped ssh session sends SIGHUP, whose default kills
#: the process without a Stop); Ctrl-Z (SIGTSTP, whose default suspends the process while the robot runs
#: its last command) and Ctrl-\ (SIGQUIT, whose default kills it without a Stop) end the run the same way
STOP_SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP", "SIGTSTP", "SIGQUIT")
                     if hasattr(signal, name))


@contextmanager
def stop_on_signal(robot: Robot | StopSender, signals: tuple[int, ...] = STOP_SIGNALS) -> Iterator[list[int]]:
    """While active, SIGINT/SIGTERM/SIGHUP/SIGTSTP/SIGQUIT send Stop to the robot at once, then raise KeyboardInterrupt to unwind.

    Yields the list of signals received. Outside the main thread (where handlers cannot be installed) it
    does nothing; the drive loop's own finally still sends Stop.
    """
    received: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield received
        return

    def handler(signum, _frame) -> None:
        received.append(signum)
        robot.stop()
        raise KeyboardInterrupt("Ctrl-C") if signum == signal.SIGINT else StopSignal(signum)

    previous = {s: signal.getsignal(s) for s in signals}
    for s in signals:
        signal.signal(s, handler)
    try:
        yield received
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
