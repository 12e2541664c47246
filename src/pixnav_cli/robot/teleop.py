"""Teleoperation: the keyboard as a policy, so a person drives through the same loop (and the same recorder)
as a trained policy, and a drive becomes a demonstration in the trajectory store format.

`TeleopPolicy` is a `policy.interface.PixelGoalPolicy`: `on_key(name)` (the key reader's callback, or a
test's) queues a key, and `act()` blocks until the next key that maps to an action the robot can do. A
key for an action outside the robot's action mask (LookUp on a base without a tilt servo) is dropped with
a note. A stop key (space, q, the terminal going away) empties the queue, so keys typed ahead are not
driven after it, and `act()` answers Stop.
"""

from __future__ import annotations

import queue
from collections.abc import Callable

import numpy as np

from pixnav_cli.actions import ACTION_NAMES, Action
from pixnav_cli.policy.interface import EpisodeStart, Oracle, PolicyDecision
from pixnav_cli.robot.keys import STOP_KEYS

#: key name -> action
TELEOP_KEYS: dict[str, Action] = {
    "w": Action.MOVE_AHEAD, "up": Action.MOVE_AHEAD,
    "a": Action.TURN_LEFT, "left": Action.TURN_LEFT,
    "d": Action.TURN_RIGHT, "right": Action.TURN_RIGHT,
    "r": Action.LOOK_UP, "f": Action.LOOK_DOWN,
    **{k: Action.STOP for k in STOP_KEYS},
}

#: the help line for the keys (the CLI shows it)
TELEOP_HELP = "w/up ahead, a/left turn left, d/right turn right, r/f look up/down (where the robot can), space/q stop and end"


class TeleopPolicy:
    """The keyboard, one key per action."""

    name = "teleop"
    privileged = False
    uses_frames = False  # a person looks at the world, not at the frame

    def __init__(self, on_note: Callable[[str], None] = lambda _msg: None, poll_s: float = 0.1) -> None:
        self.on_note = on_note
        self.poll_s = poll_s  # a short wait, so Ctrl-C and SIGTERM are handled at once while no key comes
        self._keys: queue.Queue[str] = queue.Queue()

    def describe(self) -> dict:
        return {"name": self.name, "keys": TELEOP_HELP}

    def on_key(self, key: str) -> None:
        if key in STOP_KEYS:
            self._drain()
        self._keys.put(key)

    def _drain(self) -> None:
        try:
            while True:
                self._keys.get_nowait()
        except queue.Empty:
            pass

    def reset(self, start: EpisodeStart, oracle: Oracle | None) -> None:
        pass  # keys typed before the first frame (while confirming) are kept: the reader starts after it

    def act(self, rgb: np.ndarray | None, collided: bool, action_mask: np.ndarray | None = None) -> PolicyDecision:
        while True:
            try:
                key = self._keys.get(timeout=self.poll_s)
            except queue.Empty:
                continue
            action = TELEOP_KEYS.get(key)
            if action is None:
                continue
            if action_mask is not None and not action_mask[int(action)]:
                self.on_note(f"key '{key}' ({ACTION_NAMES[int(action)]}): this robot cannot do it, ignored")
                continue
            return PolicyDecision(action)
