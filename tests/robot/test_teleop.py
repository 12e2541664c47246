"""Teleoperation: keys typed on a (pseudo-)terminal drive the sim robot through the drive loop, and the run is
recorded as a demonstration in the trajectory store format."""

import json
import math
import os
import subprocess
import sys
import termios
import time
from pathlib import Path

import numpy as np
import pytest

from pixnav_cli.actions import Action
from pixnav_cli.data.inspect import verify_store
from pixnav_cli.data.store import TrajectoryStore
from pixnav_cli.robot.base import BASE_ACTIONS, Capabilities
from pixnav_cli.robot.keys import KeyReader
from pixnav_cli.robot.session import run_drive
from pixnav_cli.robot.teleop import TeleopPolicy
from tests.robot.test_sim_drive import BASE_SETS, _straight_floor_goal, sim_cfg

M, L, R, S, U, D = (Action.MOVE_AHEAD, Action.TURN_LEFT, Action.TURN_RIGHT, Action.STOP, Action.LOOK_UP,
                    Action.LOOK_DOWN)
ROOT = Path(__file__).resolve().parents[2]


def test_keys_map_to_actions_within_the_robot_mask():
    notes = []
    policy = TeleopPolicy(on_note=notes.append)
    mask = Capabilities(actions=BASE_ACTIONS).action_mask()  # no tilt servo
    for key in ("r", "x", "up", "a", "right"):
        policy.on_key(key)
    assert [policy.act(None, False, mask).action for _ in range(3)] == [M, L, R]
    assert notes == ["key 'r' (LookUp): this robot cannot do it, ignored"]  # 'x' is no key of ours: silent
    policy.on_key("f")
    policy.on_key("d")
    assert policy.act(None, False, None).action == D  # every action allowed
    assert policy.act(None, False, None).action == R


def test_a_stop_key_drops_the_keys_typed_ahead():
    policy = TeleopPolicy()
    for key in ("w", "w", "w", "q"):
        policy.on_key(key)
    assert policy.act(None, False, None).action == S


@pytest.fixture(scope="module")
def floor_goal():
    for seed in range(1, 40):
        found = _straight_floor_goal(seed)
        if found is not None:
            return seed, found[:2]
    raise AssertionError("no start seed sees a floor goal")


def test_teleop_on_a_pty_drives_the_sim_robot_and_records_a_valid_demonstration(tmp_path, floor_goal):
    seed, pixel = floor_goal
    master, slave = os.openpty()
    try:
        before = termios.tcgetattr(slave)
        # one key per step, typed as the loop shows each step (a stop key drops keys typed ahead of it)
        chunks = [b"w", b"a", b"\x1b[A", b"r", b"d", b"\x1b[Bf", b" "]
        os.write(master, chunks.pop(0))
        result = run_drive(sim_cfg(seed), None, pixel, teleop=True, keys=KeyReader(slave), record=tmp_path / "demos",
                           on_step=lambda _s: os.write(master, chunks.pop(0)) if chunks else None)
        assert termios.tcgetattr(slave) == before  # cbreak mode undone
    finally:
        os.close(master)
        os.close(slave)
    assert result.reason == "stop" and result.ok
    assert result.actions == [M, L, M, U, R, D, S]  # 'a' left, arrow up = ahead, r look up, arrow down is no key
    assert result.final_stop_delivered and result.stops_sent >= 2  # the key's immediate Stop, the loop's Stop
    store = TrajectoryStore.open(tmp_path / "demos")
    ep = store.read_episode(result.episode_index)
    assert ep.action.tolist() == [int(a) for a in result.actions]
    assert ep.rgb.shape == (7, 120, 160, 3) and len(np.unique(ep.rgb.reshape(7, -1), axis=0)) >= 6  # each frame the view it acted on
    assert ep.goal_pixel.tolist() == list(pixel) and not ep.truncated
    assert ep.pose[4, 3] > ep.pose[3, 3]  # LookUp (step 4) tilted the camera: the next frame's pose has more pitch
    report = verify_store(store)
    assert report.ok, report.violations  # a demonstration is a valid training episode (true sim track labels)
    run = store.attrs["drive_runs"][0]
    assert run["policy"] == "teleop" and run["reason"] == "stop"


def test_teleop_needs_a_terminal(runner, cli):
    res = runner.invoke(cli, [*[a for s in BASE_SETS for a in ("--set", s)], "drive", "--teleop"])
    assert res.exit_code == 2 and "--teleop reads single keys from the terminal" in res.stderr
    res = runner.invoke(cli, ["drive", "--teleop", "--policy", "heuristic"])
    assert res.exit_code == 2 and "drop --policy" in res.stderr


def _run_cli_on_pty(args, keys_when, timeout=120):
    """`pixnav drive ARGS` as a real process whose stdin is a pty; `keys_when(stderr_text)` returns the bytes
    to type once it is time (or None). Returns (returncode, stdout, stderr, slave attrs before, after)."""
    master, slave = os.openpty()
    err_path = Path(os.environ.get("TMPDIR", "/tmp")) / f"pixnav-pty-{os.getpid()}-{time.monotonic_ns()}.txt"
    before = termios.tcgetattr(slave)
    try:
        with err_path.open("w") as err:
            proc = subprocess.Popen([sys.executable, "-m", "pixnav_cli", *args], cwd=ROOT, stdin=slave,
                                    stdout=subprocess.PIPE, stderr=err, text=True, env={**os.environ, "COLUMNS": "200"})
            try:
                deadline = time.monotonic() + timeout
                while proc.poll() is None and time.monotonic() < deadline:
                    typed = keys_when(err_path.read_text())
                    if typed:
                        os.write(master, typed)
                    time.sleep(0.05)
                out, _ = proc.communicate(timeout=60)
            finally:
                if proc.poll() is None:
                    proc.kill()
        after = termios.tcgetattr(slave)
        return proc.returncode, out, err_path.read_text(), before, after
    finally:
        os.close(master)
        os.close(slave)
        err_path.unlink(missing_ok=True)


def test_cli_teleop_without_a_pixel_records_the_keys(tmp_path, floor_goal):
    seed, _ = floor_goal
    sets = [*BASE_SETS, f"robot.backend={{type: sim, start_seed: {seed}}}"]
    chunks = [b"w", b"w", b"d", b"q"]
    typed = []

    def keys(err):  # the first key once the keys are announced, each next one once the step before it shows
        if not chunks or "teleop:" not in err or (typed and f"step {len(typed):3d}" not in err):
            return None
        typed.append(chunks.pop(0))
        return typed[-1]

    rc, out, err, before, after = _run_cli_on_pty(
        [*[a for s in sets for a in ("--set", s)], "drive", "--teleop", "--record", str(tmp_path / "demos"), "--json"], keys)
    assert rc == 0, err
    result = json.loads(out)
    assert result["reason"] == "stop" and result["actions"] == ["MoveAhead", "MoveAhead", "TurnRight", "Stop"]
    assert result["stop_undelivered"] == {"count": 0, "final_delivered": True}
    assert after == before  # the terminal is back in its own mode
    ep = TrajectoryStore.open(tmp_path / "demos").read_episode(0)
    assert ep.action.tolist() == [1, 1, 3, 0] and ep.rgb.shape[0] == 4
    assert np.isnan(ep.goal_pixel).all() and not ep.track_visible.any()  # no --pixel: no goal recorded
    assert ep.house_index == 0 and np.isfinite(ep.pose).all()
    assert math.isfinite(result["duration_s"])


def test_cli_estop_key_stops_a_running_drive(tmp_path):
    """The e-stop end to end: a real `pixnav drive` on a pty, paced in real time; space mid-run ends it."""
    sets = [*BASE_SETS, "robot.backend={type: sim, start_seed: 1, realtime: true, step_s: 0.5}"]
    typed = []

    def keys(err):
        if "step   2" in err and not typed:
            typed.append(True)
            return b" "
        return None

    rc, out, err, before, after = _run_cli_on_pty(
        [*[a for s in sets for a in ("--set", s)], "drive", "--policy", "heuristic", "--pixel", "80,60",
         "--max-steps", "60", "--json"], keys)
    assert rc == 0, err
    result = json.loads(out)
    assert result["reason"] == "estop" and 2 <= result["steps"] < 10, result
    assert result["stops_sent"] >= 2 and result["stop_undelivered"]["count"] == 0
    assert "space or q: e-stop" in err and after == before
