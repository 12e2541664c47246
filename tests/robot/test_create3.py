import math
import signal

import pytest

from pixnav_cli.actions import Action
from pixnav_cli.config import PixnavConfig, with_overrides
from pixnav_cli.errors import RobotError
from pixnav_cli.robot.base import make_robot
from tests.fakes.create3_sdk import FakeSDK


@pytest.fixture
def cfg():
    return with_overrides(PixnavConfig(), **{"robot.backend": {"type": "create3", "connect_timeout_s": 5}})


def test_actions_map_to_sdk_calls_and_odometry(cfg):
    sdk = FakeSDK()
    with make_robot(cfg, sdk=sdk) as robot:
        assert Action.LOOK_UP not in robot.capabilities.actions
        assert robot.capabilities.action_mask().tolist() == [True, True, True, True, False, False]
        r1 = robot.act(Action.MOVE_AHEAD)
        r2 = robot.act(Action.TURN_LEFT)
        r3 = robot.act(Action.MOVE_AHEAD)
        robot.act(Action.TURN_RIGHT)
    calls = sdk.robot.calls
    motions = [c for c in calls if c[0] in ("move", "turn_left", "turn_right")]
    assert motions == [("move", 25.0), ("turn_left", 30.0), ("move", 25.0), ("turn_right", 30.0)]
    assert not (r1.bumped or r2.bumped or r3.bumped)
    # odometry in the start frame: 0.25 m ahead, then 0.25 m at 30 deg left
    assert r1.pose == pytest.approx((0.25, 0.0, 0.0, 0.0), abs=1e-9)
    assert r2.pose[2] == pytest.approx(math.radians(30))
    assert r3.pose[0] == pytest.approx(0.25 + 0.25 * math.cos(math.radians(30)))
    assert r3.pose[1] == pytest.approx(0.25 * math.sin(math.radians(30)))
    # stop on exit (the context manager) and the SDK's own cleanup on disconnect
    last_motion = max(i for i, c in enumerate(calls) if c[0] == "turn_right")
    assert ("stop",) in calls[last_motion:]
    assert calls[-1] == ("disconnect",)


def test_bumper_stops_robot_and_reports_bump(cfg):
    sdk = FakeSDK(configure=lambda r: r.bump_on_move.add(2))
    with make_robot(cfg, sdk=sdk) as robot:
        a = robot.act(Action.MOVE_AHEAD)
        n_stops = sdk.robot.calls.count(("stop",))
        b = robot.act(Action.MOVE_AHEAD)
        assert sdk.robot.calls.count(("stop",)) == n_stops + 1  # the bump handler stopped it
    assert not a.bumped and b.bumped and b.hazard == "bump"
    assert b.pose[0] == pytest.approx(0.25 + 0.125)


def test_sdk_failure_stops_and_raises_robot_error(cfg):
    sdk = FakeSDK(configure=lambda r: r.fail_on_move.add(1))
    robot = make_robot(cfg, sdk=sdk)
    with pytest.raises(RobotError, match="failed to move ahead"):
        with robot:
            robot.act(Action.MOVE_AHEAD)
    calls = sdk.robot.calls
    i = calls.index(("move", 25.0))
    assert calls[i + 1] == ("stop",)
    assert calls[-1] == ("disconnect",)


def test_sdk_does_not_steal_sigint(cfg):
    mine = signal.getsignal(signal.SIGINT)
    with make_robot(cfg, sdk=FakeSDK()):
        assert signal.getsignal(signal.SIGINT) is mine


def test_missing_sdk_names_the_extra(cfg, monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_sdk(name, *a, **k):
        if name.startswith("irobot_edu_sdk"):
            raise ImportError(name)
        return real_import(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_sdk)
    with pytest.raises(Exception, match=r"pip install 'pixnav-cli\[create3\]'"):
        make_robot(cfg).connect()


def test_cliff_event_stops_robot(cfg):
    sdk = FakeSDK()
    with make_robot(cfg, sdk=sdk) as robot:
        fake = sdk.robot
        original = fake.move

        async def move_over_cliff(distance):
            fake.fire_cliff()
            return await original(distance)  # (the fake move awaits, so the cliff handler runs first)

        fake.move = move_over_cliff
        r = robot.act(Action.MOVE_AHEAD)
    assert r.bumped and r.hazard == "cliff"
    i = fake.calls.index(("move", 25.0))
    assert ("stop",) in fake.calls[i + 1 :]


def test_motor_stall_is_reported(cfg):
    sdk = FakeSDK()
    with make_robot(cfg, sdk=sdk) as robot:
        fake = sdk.robot
        original = fake.move

        async def stall_then_move(distance):
            import asyncio

            fake.fire_stall()
            await asyncio.sleep(0.01)  # the stall event is handled while the command is in flight
            return await original(distance)

        fake.move = stall_then_move
        r = robot.act(Action.MOVE_AHEAD)
    assert r.bumped and r.hazard == "stall" and r.pose[0] == 0.0  # it did not move
    assert sdk.robot.USE_ROBOT_POSE  # odometry from the robot, not dead reckoning


def test_motors_disabled_after_a_stall_is_an_error(cfg):
    sdk = FakeSDK()
    with make_robot(cfg, sdk=sdk) as robot:
        sdk.robot._disable_motors = True
        with pytest.raises(RobotError, match="disabled the motors"):
            robot.act(Action.TURN_LEFT)


def test_bluetooth_failure_is_reported_at_once(cfg):
    def no_bluetooth(robot):
        async def connect():
            raise FileNotFoundError(2, "No such file or directory")  # what bleak raises without D-Bus

        robot._backend.connect = connect

    with pytest.raises(RobotError, match="Bluetooth connection to the Create 3 failed .*bluetoothctl"):
        make_robot(cfg, sdk=FakeSDK(configure=no_bluetooth)).connect()
