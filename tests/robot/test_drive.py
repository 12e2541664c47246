import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from pixnav_cli.actions import Action
from pixnav_cli.config import PixnavConfig
from pixnav_cli.data.store import TrajectoryStore
from pixnav_cli.policy.baselines import ScriptedPolicy
from pixnav_cli.policy.registry import make_policy
from pixnav_cli.robot.drive import drive
from pixnav_cli.robot.recording import DriveRecorder
from pixnav_cli.robot.safety import FrameSource
from tests.robot.fake_robot import FakeRobot, ListCamera

M, L, R, S = Action.MOVE_AHEAD, Action.TURN_LEFT, Action.TURN_RIGHT, Action.STOP
MOTIONS = ("MOVE_AHEAD", "TURN_LEFT", "TURN_RIGHT")


def frames(n, h=120, w=160):
    return [np.full((h, w, 3), 10 * i, np.uint8) for i in range(n)]


def run(robot, policy, n_frames=20, safety=None, **kw):
    cam = ListCamera(frames(n_frames), **kw.pop("cam", {}))
    src = FrameSource(cam, None, stall_s=kw.pop("stall_s", 5.0))
    safety = safety or PixnavConfig().robot.safety
    with robot:
        result = drive(robot, src, policy, (80.0, 60.0), safety, **kw)
    src.close()
    return result


def test_scripted_run_records_an_episode_and_stops(tmp_path):
    cfg = PixnavConfig()
    rec = DriveRecorder(tmp_path / "runs", cfg)
    robot = FakeRobot()
    steps = []
    result = run(robot, ScriptedPolicy([M, L, M, S]), recorder=rec, on_step=steps.append)
    assert result.reason == "stop" and result.steps == 4 and result.ok
    assert [c for c in robot.calls if c in MOTIONS] == ["MOVE_AHEAD", "TURN_LEFT", "MOVE_AHEAD"]
    assert robot.calls[-2:] == ["stop", "disconnect"]
    assert [s.action for s in steps] == [M, L, M, S] and steps[0].step == 1
    idx = rec.save((80.0, 60.0), {"robot": "fake", "reason": result.reason})
    assert idx == 0
    store = TrajectoryStore.open(tmp_path / "runs")
    assert store.split == "real" and store.num_episodes == 1
    ep = store.read_episode(0)
    assert ep.action.tolist() == [1, 2, 1, 0]
    # the first frame is seen twice (reset + first step), then one new frame per action
    assert [int(f[0, 0, 0]) for f in ep.rgb] == [0, 10, 20, 30]
    assert ep.pose[:, 0].tolist() == pytest.approx([0.0, 0.25, 0.25, 0.25 + 0.25 * math.cos(math.radians(30))])
    assert ep.goal_pixel.tolist() == [80.0, 60.0] and np.isnan(ep.goal_point).all()
    assert store.attrs["drive_runs"][0]["reason"] == "stop"
    # a second run appends a second episode
    rec2 = DriveRecorder(tmp_path / "runs", cfg)
    run(FakeRobot(), ScriptedPolicy([R, S]), recorder=rec2)
    assert rec2.save((10.0, 20.0), {"reason": "stop"}) == 1
    assert TrajectoryStore.open(tmp_path / "runs").lengths.tolist() == [4, 2]


def test_dry_run_never_moves():
    robot = FakeRobot()
    result = run(robot, ScriptedPolicy([M, M, L, S]), dry_run=True)
    assert result.reason == "stop" and result.actions == [1, 1, 2, 0] and result.dry_run
    assert not [c for c in robot.calls if c in MOTIONS]


def test_max_steps_and_declined_confirmation():
    safety = PixnavConfig().robot.safety.model_copy(update={"max_steps": 3})
    robot = FakeRobot()
    result = run(robot, ScriptedPolicy([M] * 50), safety=safety)
    assert result.reason == "max_steps" and result.steps == 3 and "max_steps=3" in result.message
    assert robot.calls[-2:] == ["stop", "disconnect"]
    robot = FakeRobot()
    result = run(robot, ScriptedPolicy([M] * 5), confirm=lambda: False)
    assert result.reason == "declined" and not [c for c in robot.calls if c in MOTIONS]


def test_robot_error_and_camera_stall_stop_the_robot():
    robot = FakeRobot(fail_on_step=2)
    result = run(robot, ScriptedPolicy([M] * 10))
    assert result.reason == "robot_error" and "plug it back in" in result.message
    i = robot.calls.index("MOVE_AHEAD", robot.calls.index("MOVE_AHEAD") + 1)
    assert robot.calls[i + 1] == "stop"
    robot = FakeRobot()
    result = run(robot, ScriptedPolicy([M] * 10), cam={"block_on": {3}, "block_s": 3.0}, stall_s=0.3)
    assert result.reason == "camera_stalled" and result.steps == 2
    assert "no camera frame for 0.3 s" in result.message and robot.calls.count("stop") >= 1


def test_camera_end_stops():
    robot = FakeRobot()
    result = run(robot, ScriptedPolicy([M] * 10), n_frames=4)
    assert result.reason == "camera_ended" and result.steps == 4 and result.ok
    robot = FakeRobot()
    result = run(robot, ScriptedPolicy([M] * 10), n_frames=4, cam={"replay": False})  # a live camera unplugged
    assert result.reason == "camera_lost" and not result.ok and "lost the camera after 4 frames" in result.message
    assert robot.calls[-2:] == ["stop", "disconnect"]


def test_registry_baselines_drive_a_robot_within_its_action_mask():
    """The policies `pixnav eval` runs drive a robot too: random draws only what the robot can do (no tilt
    on this one), the heuristic only turns and walks; both are reproducible (the episode seed)."""
    safety = PixnavConfig().robot.safety.model_copy(update={"max_steps": 15})
    for name in ("random", "heuristic"):
        runs = [run(FakeRobot(), make_policy(name, PixnavConfig()), safety=safety) for _ in range(2)]
        assert runs[0].reason in ("stop", "max_steps") and runs[0].actions == runs[1].actions
        assert not {int(Action.LOOK_UP), int(Action.LOOK_DOWN)} & set(runs[0].actions)


CHILD = """
import sys, time
import numpy as np
from pixnav_cli.actions import Action
from pixnav_cli.config import PixnavConfig
from pixnav_cli.robot.drive import drive
from pixnav_cli.policy.baselines import ScriptedPolicy
from pixnav_cli.robot.safety import FrameSource
from tests.robot.fake_robot import FakeRobot, ListCamera

marker, ready = sys.argv[1], sys.argv[2]
robot = FakeRobot(marker=marker, act_s=0.05)
cam = ListCamera([np.zeros((120, 160, 3), np.uint8)] * 100000)

def on_step(info):
    if info.step == 3:
        open(ready, "w").write("ready")

with robot:
    r = drive(robot, FrameSource(cam, None, 30.0), ScriptedPolicy([Action.MOVE_AHEAD] * 100000), (80, 60),
              PixnavConfig().robot.safety.model_copy(update={"max_steps": 100000, "max_duration_s": 3600}), on_step=on_step)
    print("RESULT", r.reason, r.steps, flush=True)
"""


def test_sigint_stops_the_robot(tmp_path):
    marker, ready = tmp_path / "stops.txt", tmp_path / "ready"
    root = Path(__file__).resolve().parents[2]
    env = {**os.environ, "PYTHONPATH": str(root)}
    proc = subprocess.Popen([sys.executable, "-c", CHILD, str(marker), str(ready)], cwd=root, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        for _ in range(600):  # wait for the loop to be driving (up to 60 s on a loaded machine)
            if ready.exists() or proc.poll() is not None:
                break
            import time

            time.sleep(0.1)
        assert ready.exists(), proc.stderr.read() if proc.poll() is not None else "child never got going"
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    assert "RESULT interrupted" in out
    assert marker.read_text().count("stop") >= 2  # the signal handler's Stop, then the loop's and the context's



@pytest.mark.parametrize("sig", [signal.SIGTSTP, signal.SIGQUIT])
def test_ctrl_z_and_ctrl_backslash_stop_the_robot(tmp_path, sig):
    """Ctrl-Z's default suspends the process (the robot keeps its last command: a cmd_vel robot drives on)
    and Ctrl-\\'s kills it without a Stop: both end the run like Ctrl-C, with Stop sent."""
    marker, ready = tmp_path / "stops.txt", tmp_path / "ready"
    root = Path(__file__).resolve().parents[2]
    proc = subprocess.Popen([sys.executable, "-c", CHILD, str(marker), str(ready)], cwd=root,
                            env={**os.environ, "PYTHONPATH": str(root)}, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        for _ in range(600):
            if ready.exists() or proc.poll() is not None:
                break
            time.sleep(0.1)
        assert ready.exists(), proc.stderr.read() if proc.poll() is not None else "child never got going"
        proc.send_signal(sig)
        try:
            out, err = proc.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            proc.send_signal(signal.SIGCONT)
            pytest.fail(f"{sig.name} left the drive process suspended (the robot would still be moving)")
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0 and "RESULT interrupted" in out, (proc.returncode, err)
    assert marker.read_text().count("stop") >= 2

def test_delivered_stops_are_counted_and_reported():
    robot = FakeRobot()
    result = run(robot, ScriptedPolicy([M, S]))
    assert result.ok and result.stops_sent == 2  # the policy's Stop, then the loop's exit
    assert result.as_dict()["stop_undelivered"] == {"count": 0, "final_delivered": True}


def test_an_undelivered_stop_is_not_counted_and_fails_the_run():
    """A robot whose link is down: stop() returns False (the contract). No stop counts as sent, one warning
    line says so at once (not one per retry), and the run is not ok even though the policy said Stop."""
    warnings = []
    robot = FakeRobot(stop_fails=True)
    result = run(robot, ScriptedPolicy([M, S]), on_warning=warnings.append)
    assert robot.calls.count("stop") >= 3  # policy Stop, loop exit, context exit: all still sent
    assert result.reason == "stop" and result.stops_sent == 0 and result.stops_undelivered == 2
    assert result.as_dict()["stop_undelivered"] == {"count": 2, "final_delivered": False}
    assert not result.ok and "final Stop could not be delivered" in result.message and "by hand" in result.message
    assert len(warnings) == 1 and warnings[0].startswith("STOP NOT DELIVERED on the policy's Stop: the fake robot")


def test_a_stop_that_raises_counts_as_undelivered_and_the_exception_path_still_stops(capsys):
    class Boom(FakeRobot):
        def stop(self):
            super().stop()
            raise OSError("socket closed")

    class Crash(ScriptedPolicy):
        def act(self, rgb, collided, action_mask=None):
            if self.t == 1:
                raise ValueError("policy bug")
            return super().act(rgb, collided, action_mask)

    robot = Boom()
    with pytest.raises(ValueError, match="policy bug"):
        with robot:
            drive(robot, FrameSource(ListCamera(frames(5)), None, 5.0), Crash([M, M, S]), (80.0, 60.0), PixnavConfig().robot.safety)
    assert robot.calls.count("stop") >= 2  # after the error, and on leaving the loop
    err = capsys.readouterr().err  # no on_warning given: the library writes the line to stderr itself
    assert err.count("STOP NOT DELIVERED") == 1 and "after an error" in err


class PressWhen:
    """A key source double for the e-stop: presses `key` from another thread once `ready()` is true (the
    real reader is tested on a pty in tests/robot/test_keys.py)."""

    def __init__(self, key, ready):
        self.key, self.ready = key, ready

    def listen(self, on_key):
        import contextlib
        import threading

        if self.ready is None:  # pressed as the loop starts
            on_key(self.key)
            return contextlib.nullcontext(True)

        def press():
            while not self.ready():
                time.sleep(0.005)
            on_key(self.key)

        threading.Thread(target=press, daemon=True).start()
        return contextlib.nullcontext(True)


class TimedRobot(FakeRobot):
    """Logs when each action ends and when each stop arrives."""

    def __init__(self, **kw):
        super().__init__(**kw)
        self.log = []

    def act(self, action):
        res = super().act(action)
        self.log.append(("act_end", time.monotonic()))
        return res

    def stop(self):
        self.log.append(("stop", time.monotonic()))
        return super().stop()


def test_estop_key_stops_at_once_mid_action_and_ends_the_run():
    """The e-stop key pressed while an action is in flight: Stop reaches the robot during the action (not
    after it), is sent again while the action still runs, and the run ends with `estop`, no further motion."""
    robot = TimedRobot(act_s=0.5)
    keys = PressWhen("space", lambda: robot.calls.count("MOVE_AHEAD") == 2)
    result = run(robot, ScriptedPolicy([M] * 50), keys=keys)
    assert result.reason == "estop" and result.ok and "e-stop" in result.message and result.steps == 2
    assert [c for c in robot.calls if c in MOTIONS] == ["MOVE_AHEAD", "MOVE_AHEAD"]
    second_end = [t for what, t in robot.log if what == "act_end"][1]
    during = [t for what, t in robot.log if what == "stop" and t < second_end]
    assert len(during) >= 2  # the key's Stop at once, then resends while the action ran
    assert second_end - during[0] > 0.2  # it arrived well before the action would have ended by itself


def test_estop_key_before_an_action_means_no_motion():
    robot = FakeRobot()
    result = run(robot, ScriptedPolicy([M] * 50), keys=PressWhen("q", None))
    assert result.reason == "estop" and result.steps == 0
    assert [c for c in robot.calls if c in MOTIONS] == []


def test_the_robots_own_estop_ends_the_run_as_estop_and_still_sends_stop():
    """A backend's e-stop (the Create 3's power button raises PowerButtonStop, a RobotEStop) ends the run
    as `estop`, not as a robot error, and Stop still goes out on leaving the loop."""
    robot = FakeRobot(estop_on_step=2)
    result = run(robot, ScriptedPolicy([M] * 10))
    assert result.reason == "estop" and "e-stop button" in result.message
    last_motion = max(i for i, c in enumerate(robot.calls) if c == "MOVE_AHEAD")
    assert robot.calls.count("MOVE_AHEAD") == 2 and "stop" in robot.calls[last_motion + 1:]


def test_other_keys_do_not_stop():
    robot = FakeRobot()
    result = run(robot, ScriptedPolicy([M, M, L, S]), keys=PressWhen("w", None))
    assert result.reason == "stop" and result.steps == 4


class BumpingRobot(FakeRobot):
    """A FakeRobot whose `bump_on`-th motions (1-based) hit something: no motion, `bumped` set."""

    def __init__(self, bump_on: set[int], **kw) -> None:
        super().__init__(**kw)
        self.bump_on = bump_on

    def act(self, action):
        from pixnav_cli.robot.base import ActResult

        if sum(c in MOTIONS for c in self.calls) + 1 in self.bump_on:
            self.calls.append(Action(action).name)
            return ActResult(Action(action), bumped=True, hazard="bump", pose=self.odometry())
        return super().act(action)


def test_each_step_line_shows_its_action_its_bump_and_the_pose_after_it(tmp_path):
    """A bump is reported on the step whose action bumped (the policy and the recording hear of it on the next
    step, as in training); the pose is the one after the action; units are named in the text and the JSON."""
    from rich.console import Console

    from pixnav_cli.cli.drive import LiveStatus

    steps, rec = [], DriveRecorder(tmp_path / "runs", PixnavConfig())
    result = run(BumpingRobot({1}), ScriptedPolicy([M, L, M, S]), on_step=steps.append, recorder=rec)
    assert [s.bumped for s in steps] == [True, False, False, False] and result.collisions == 1
    after = [(0, 0, 0), (0, 0, 30), (0.25 * math.cos(math.radians(30)), 0.125, 30)]
    np.testing.assert_allclose([(x, y, math.degrees(yaw)) for x, y, yaw, _ in (s.pose for s in steps)], [*after, after[-1]],
                               atol=1e-9)
    assert rec.collided == [False, True, False, False]  # what the policy was told before each action
    lines = [LiveStatus(Console(stderr=True)).line(s) for s in steps]
    assert lines[0].startswith("step   1  MoveAhead  BUMP    -> x 0.00 m  y 0.00 m  yaw 0 deg  track (-, -)"), lines[0]
    assert lines[1].startswith("step   2  TurnLeft   ok      -> x 0.00 m  y 0.00 m  yaw 30 deg"), lines[1]
    assert lines[2].startswith("step   3  MoveAhead  ok      -> x 0.22 m  y 0.12 m  yaw 30 deg"), lines[2]
    assert "BUMP" not in "".join(lines[1:])
    data = result.as_dict()
    assert data["final_pose"] == pytest.approx([0.2165, 0.125, math.radians(30), 0.0], abs=1e-4)  # kept: [x_m, y_m, yaw_rad, pitch_rad]
    assert data["final_odometry"] == pytest.approx({"x_m": 0.2165, "y_m": 0.125, "yaw_rad": math.radians(30),
                                                    "yaw_deg": 30.0, "pitch_rad": 0.0}, abs=1e-4)
    dry = []
    run(FakeRobot(), ScriptedPolicy([M, S]), on_step=dry.append, dry_run=True)
    assert "MoveAhead  dry run -> x 0.00 m" in LiveStatus(Console(stderr=True)).line(dry[0])
