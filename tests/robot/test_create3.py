"""The Create 3 backend against tests/fakes/create3_sdk.py (irobot-edu-sdk 0.6.0's behaviour, robot included).

What the robot received is read from the fake firmware (`fw.received`), poses are in the world frame."""

import math
import signal
import threading
import time

import pytest

from pixnav_cli.actions import Action
from pixnav_cli.config import PixnavConfig, with_overrides
from pixnav_cli.errors import RobotError
from pixnav_cli.robot.base import make_robot
from pixnav_cli.robot.create3 import PowerButtonStop
from tests.fakes.create3_sdk import FakeSDK, Firmware, RealSDK, fresh_process, real_sdk_available


@pytest.fixture(autouse=True)
def new_interpreter():
    """The SDK's program state is class-level: each test starts as a fresh process would."""
    fresh_process()
    yield
    fresh_process()


@pytest.fixture(params=["fake", "real"])
def SDK(request):  # noqa: N802 (stands for the SDK class)
    """Each test runs on the fake SDK, and on irobot-edu-sdk 0.6's own classes over the same fake robot
    where the SDK is installed (that run is what shows the fake behaves like the real one)."""
    if request.param == "real" and not real_sdk_available():
        pytest.skip("irobot-edu-sdk is not installed (pip install irobot-edu-sdk==0.6.0 --no-deps)")
    return FakeSDK if request.param == "fake" else RealSDK


def make_cfg(**backend):
    return with_overrides(PixnavConfig(), **{"robot.backend": {"type": "create3", "connect_timeout_s": 5, **backend}})


@pytest.fixture
def cfg():
    return make_cfg()


def motions(fw):
    return [r for r in fw.received if r[0] in ("move", "rotate")]


def after(fw, what, n=1):
    """What the robot received after its n-th `what`."""
    idx = [i for i, r in enumerate(fw.received) if r == what or r[0] == what][n - 1]
    return fw.received[idx + 1 :]


def test_actions_map_to_sdk_motions_and_world_odometry(cfg, SDK):
    fw = Firmware()
    sdk = SDK(fw)
    with make_robot(cfg, sdk=sdk) as robot:
        assert robot.capabilities.action_mask().tolist() == [True, True, True, True, False, False]
        r1 = robot.act(Action.MOVE_AHEAD)
        r2 = robot.act(Action.TURN_LEFT)
        r3 = robot.act(Action.MOVE_AHEAD)
        robot.act(Action.TURN_RIGHT)
        assert sdk.robot.USE_ROBOT_POSE  # poses from the robot's odometry
    assert motions(fw) == [("move", 25.0), ("rotate", -30.0), ("move", 25.0), ("rotate", 30.0)]
    assert not (r1.bumped or r2.bumped or r3.bumped)
    assert r1.pose == pytest.approx((0.25, 0.0, 0.0, 0.0), abs=1e-9)
    assert r2.pose[2] == pytest.approx(math.radians(30))
    assert r3.pose[:2] == pytest.approx((0.25 + 0.25 * math.cos(math.radians(30)), 0.25 * math.sin(math.radians(30))), abs=1e-3)
    # connect: the SDK's own stop, then our reset; exit: Stop, then the robot-side disconnect
    assert fw.received[:3] == [("connected",), ("stop",), ("reset_position",)]
    assert ("stop",) in after(fw, ("rotate", 30.0)) and fw.received[-1] == ("disconnect",)


def test_stop_resets_the_robot_like_the_sdk_but_not_our_pose(cfg, SDK):
    fw = Firmware()
    with make_robot(cfg, sdk=SDK(fw)) as robot:
        robot.act(Action.MOVE_AHEAD)
        assert robot.stop() is True
        assert (fw.x, fw.y, fw.heading) == (0.0, 0.0, 90.0)  # "Stop and Reset", as the real robot does
        assert robot.odometry() == pytest.approx((0.25, 0.0, 0.0, 0.0), abs=1e-9)
        done = robot.act(Action.STOP)  # the policy's Stop
        assert done.pose == pytest.approx((0.25, 0.0, 0.0, 0.0), abs=1e-9)
        robot.act(Action.TURN_LEFT)
        robot.stop()
        again = robot.act(Action.MOVE_AHEAD)
        final = robot.odometry()
    assert again.pose[:3] == pytest.approx((0.25 + 0.25 * math.cos(math.radians(30)), 0.25 * math.sin(math.radians(30)), math.radians(30)), abs=1e-3)
    assert final == pytest.approx(again.pose, abs=1e-9)


def test_bump_stops_at_once_and_the_pose_continues_from_where_it_was_hit(cfg, SDK):
    fw = Firmware(bump_at={2: 0.5})
    with make_robot(cfg, sdk=SDK(fw)) as robot:
        a = robot.act(Action.MOVE_AHEAD)
        t0 = time.monotonic()
        b = robot.act(Action.MOVE_AHEAD)
        bumped_s = time.monotonic() - t0
        c = robot.act(Action.MOVE_AHEAD)
        final = robot.odometry()
    assert not a.bumped and b.bumped and b.hazard == "bump" and not c.bumped
    assert after(fw, ("move", 25.0), 2)[0] == ("stop",)  # the bump handler stopped it before anything else
    assert bumped_s < 3.0  # the SDK alone would wait 5 s for a reply the stopped robot never sends
    assert b.pose[0] == pytest.approx(0.375, abs=1e-3)  # hit half way through the second step
    assert c.pose[0] == pytest.approx(0.625, abs=1e-3) and final[0] == pytest.approx(0.625, abs=1e-3)


def test_cliff_stops_and_is_reported(cfg, SDK):
    fw = Firmware(cliff_at={1: 0.4})
    with make_robot(cfg, sdk=SDK(fw)) as robot:
        r = robot.act(Action.MOVE_AHEAD)
    assert r.bumped and r.hazard == "cliff" and r.pose[0] == pytest.approx(0.10, abs=1e-3)
    assert after(fw, "move")[0] == ("stop",)


def test_wheel_stall_is_reported_then_ends_the_run(cfg, SDK):
    fw = Firmware(stall_at={1: 0.2})
    with make_robot(cfg, sdk=SDK(fw)) as robot:
        r = robot.act(Action.MOVE_AHEAD)
        assert r.bumped and r.hazard == "stall" and r.pose[0] == pytest.approx(0.05, abs=1e-3)
        with pytest.raises(RobotError, match="disabled the motors after a wheel stall: free the wheels"):
            robot.act(Action.TURN_LEFT)
    assert len(motions(fw)) == 1  # nothing more was sent (the SDK would drop it silently anyway)


def test_a_move_the_sdk_gave_up_on_is_a_fault_not_a_step(cfg, SDK):
    fw = Firmware(lose_reply={1})  # the robot turns, but the reply never arrives
    with make_robot(cfg, sdk=SDK(fw, default_timeout=1)) as robot:
        with pytest.raises(RobotError, match=r"did not confirm the turn left within the SDK's 1 s .*dead-reckoned"):
            robot.act(Action.TURN_LEFT)
        assert after(fw, "rotate")[0] == ("stop",)
        pose = robot.odometry()  # asked before that stop reset the robot: where it really is
    assert pose == pytest.approx((0.0, 0.0, math.radians(30), 0.0), abs=1e-3)


def test_a_stop_from_another_thread_releases_the_move_at_once(cfg, SDK):
    fw = Firmware(move_s=2.0)
    with make_robot(cfg, sdk=SDK(fw)) as robot:
        timer = threading.Timer(0.2, robot.stop)
        timer.start()
        t0 = time.monotonic()
        r = robot.act(Action.MOVE_AHEAD)
        took = time.monotonic() - t0
        timer.join()
    assert took < 1.5 and r.info == {"halted_by": "stop"} and not r.bumped
    assert 0.0 < r.pose[0] < 0.25  # where the stop caught it, not the origin of the reset frame


def test_power_button_is_an_estop_during_a_move(cfg, SDK):
    fw = Firmware(button_at={2: 0.5})
    with make_robot(cfg, sdk=SDK(fw)) as robot:
        robot.act(Action.MOVE_AHEAD)
        with pytest.raises(PowerButtonStop, match="power button was pressed"):
            robot.act(Action.MOVE_AHEAD)
        t0 = time.monotonic()
        pose = robot.odometry()  # the SDK reads no replies any more: the last pose known, without waiting
        assert time.monotonic() - t0 < 0.5
        with pytest.raises(PowerButtonStop):
            robot.act(Action.TURN_LEFT)
    assert pose == pytest.approx((0.25, 0.0, 0.0, 0.0), abs=1e-3)
    assert ("stop",) in after(fw, "power_button")
    assert len(motions(fw)) == 2
    assert fw.received[-1] == ("disconnect",) and not fw.connected  # the SDK's cleanup skips that after stop project


def test_power_button_between_steps_refuses_the_next_one(cfg, SDK):
    fw = Firmware()
    sdk = SDK(fw)
    with make_robot(cfg, sdk=sdk) as robot:
        robot.act(Action.MOVE_AHEAD)
        sdk.press_power_button()
        deadline = time.monotonic() + 2
        while ("stop",) not in after(fw, "power_button") if ("power_button",) in fw.received else True:
            assert time.monotonic() < deadline
            time.sleep(0.01)
        with pytest.raises(PowerButtonStop):
            robot.act(Action.MOVE_AHEAD)
    assert len(motions(fw)) == 1


def test_sdk_prints_go_to_stderr(cfg, capsys, SDK):
    with make_robot(cfg, sdk=SDK()) as robot:
        robot.act(Action.TURN_LEFT)
    out, err = capsys.readouterr()
    assert out == ""
    assert "Run event loop." in err and "Connecting to Create3-FAKE (AA:BB:CC:DD:EE:FF)" in err


def test_bluetooth_address_connects_without_scanning(capsys, SDK):
    fw = Firmware()
    sdk = SDK(fw)
    with make_robot(make_cfg(name="not-this-one", address=fw.address), sdk=sdk) as robot:
        robot.act(Action.TURN_LEFT)
    assert sdk.backends[0]._address == fw.address
    assert f"Connecting to {fw.address}\n" in capsys.readouterr().err


def test_a_robot_by_another_name_times_out_naming_the_fix(SDK):
    with pytest.raises(RobotError, match=r"no Create 3 named 'nope' answered over Bluetooth within 0.5 s"):
        make_robot(make_cfg(name="nope", connect_timeout_s=0.5), sdk=SDK()).connect()


def test_bluetooth_failure_is_reported_at_once(SDK):
    t0 = time.monotonic()
    with pytest.raises(RobotError, match="Bluetooth connection to the Create 3 failed .*was not found.*bluetoothctl"):
        make_robot(make_cfg(address="11:22:33:44:55:66", connect_timeout_s=30), sdk=SDK()).connect()
    assert time.monotonic() - t0 < 10  # not the 30 s connect timeout


def test_stop_says_whether_it_was_delivered(cfg, SDK):
    fw = Firmware()
    robot = make_robot(cfg, sdk=SDK(fw))
    assert robot.stop() is False  # not connected
    with robot:
        assert robot.stop() is True
        n = fw.names().count("stop")
        fw.drop_link()
        assert robot.stop() is False  # never raises
        assert fw.names().count("stop") == n


def test_a_dropped_link_during_a_move_ends_it_at_once(cfg, SDK):
    fw = Firmware(move_s=3.0)
    with make_robot(cfg, sdk=SDK(fw)) as robot:
        threading.Timer(0.2, fw.drop_link).start()
        t0 = time.monotonic()
        with pytest.raises(RobotError, match="lost the Bluetooth link to the Create 3"):
            robot.act(Action.MOVE_AHEAD)
        assert time.monotonic() - t0 < 2.5  # the SDK would wait 5 s, then dead-reckon
        assert robot.stop() is False
        with pytest.raises(RobotError, match="lost the Bluetooth link"):
            robot.act(Action.TURN_LEFT)


def test_low_battery_refuses_to_drive(SDK):
    fw = Firmware(battery_pct=12, battery_mv=13900)
    with pytest.raises(RobotError, match=r"battery is at 12% \(13.9 V\), below robot.backend.min_battery_pct=20: charge it"):
        make_robot(make_cfg(), sdk=SDK(fw)).connect()
    assert not motions(fw) and fw.received[-1] == ("disconnect",)
    with make_robot(make_cfg(min_battery_pct=10), sdk=SDK(fw)) as robot:
        robot.act(Action.TURN_LEFT)
    assert len(motions(fw)) == 1


def test_an_unanswered_battery_query_refuses_naming_the_skip(SDK):
    fw = Firmware(answers_battery=False)
    with pytest.raises(RobotError, match="did not report its battery level.*min_battery_pct=0"):
        make_robot(make_cfg(), sdk=SDK(fw, default_timeout=1)).connect()
    with make_robot(make_cfg(min_battery_pct=0), sdk=SDK(fw)) as robot:
        robot.act(Action.TURN_LEFT)


def test_docked_robot_refuses_to_drive_and_says_how_to_undock(SDK):
    fw = Firmware(docked=True)
    with pytest.raises(RobotError, match="is on its dock: lift it off"):
        make_robot(make_cfg(), sdk=SDK(fw)).connect()
    assert not motions(fw)
    with make_robot(make_cfg(check_dock=False), sdk=SDK(fw)) as robot:
        robot.act(Action.TURN_LEFT)


def test_a_second_connect_in_one_process_works(cfg, SDK):
    """The SDK leaves its class-level `_run` set after a normal end (then play() returns at once)."""
    fw = Firmware()
    for _ in range(2):
        with make_robot(cfg, sdk=SDK(fw)) as robot:
            robot.act(Action.TURN_LEFT)
    assert len(motions(fw)) == 2


def test_sdk_does_not_steal_sigint(cfg, SDK):
    mine = signal.getsignal(signal.SIGINT)
    with make_robot(cfg, sdk=SDK()):
        assert signal.getsignal(signal.SIGINT) is mine


def test_missing_sdk_names_the_extra(cfg, hide_module):
    hide_module("irobot_edu_sdk")
    with pytest.raises(Exception, match=r"pip install 'pixnav-cli\[create3\]'"):
        make_robot(cfg).connect()
