import math

import pytest

from pixnav_cli.actions import Action
from pixnav_cli.config import PixnavConfig, with_overrides
from pixnav_cli.errors import RobotError
from pixnav_cli.robot.base import make_robot
from pixnav_cli.robot.rosbridge import RosbridgeClient
from tests.fakes.rosbridge_server import RosbridgeServer


def _cfg(url, **backend):
    return with_overrides(PixnavConfig(), **{"robot.backend": {"type": "ros2", "url": url, **backend}})


def test_action_goals_and_odometry():
    with RosbridgeServer() as server:
        with make_robot(_cfg(server.url)) as robot:
            r1 = robot.act(Action.MOVE_AHEAD)
            r2 = robot.act(Action.TURN_LEFT)
            r3 = robot.act(Action.MOVE_AHEAD)
        adv = server.ops("advertise")
        assert [(m["topic"], m["type"]) for m in adv] == [("/cmd_vel", "geometry_msgs/msg/Twist")]
        subs = {m["topic"]: m["type"] for m in server.ops("subscribe")}
        assert subs == {"/odom": "nav_msgs/msg/Odometry", "/hazard_detection": "irobot_create_msgs/msg/HazardDetectionVector"}
        goals = server.ops("send_action_goal")
        assert [(g["action"], g["action_type"]) for g in goals] == [
            ("/drive_distance", "irobot_create_msgs/action/DriveDistance"),
            ("/rotate_angle", "irobot_create_msgs/action/RotateAngle"),
            ("/drive_distance", "irobot_create_msgs/action/DriveDistance"),
        ]
        assert goals[0]["args"] == {"distance": 0.25, "max_translation_speed": 0.15}
        assert goals[1]["args"]["angle"] == pytest.approx(math.radians(30))
        assert len({g["id"] for g in goals}) == 3
        # Stop on exit: a zero Twist on cmd_vel
        last = server.wait_ops("publish", lambda ms: bool(ms) and ms[-1]["msg"]["linear"]["x"] == 0.0)[-1]
        assert last["topic"] == "/cmd_vel" and last["msg"]["linear"]["x"] == 0.0 and last["msg"]["angular"]["z"] == 0.0
    assert not (r1.bumped or r2.bumped or r3.bumped)
    # odometry is reported in the start frame even though the odom frame is offset and rotated
    assert r1.pose[:3] == pytest.approx((0.25, 0.0, 0.0), abs=1e-6)
    assert r2.pose[2] == pytest.approx(math.radians(30), abs=1e-6)
    assert r3.pose[0] == pytest.approx(0.25 + 0.25 * math.cos(math.radians(30)), abs=1e-6)
    assert r3.pose[1] == pytest.approx(0.25 * math.sin(math.radians(30)), abs=1e-6)


def test_bump_aborts_goal_and_is_reported():
    with RosbridgeServer() as server:
        server.base.wall_x = 0.4
        with make_robot(_cfg(server.url)) as robot:
            a = robot.act(Action.MOVE_AHEAD)
            b = robot.act(Action.MOVE_AHEAD)
        assert not a.bumped
        assert b.bumped and b.hazard == "bump"
        assert b.pose[0] == pytest.approx(0.4, abs=1e-6)
        # the hazard made the backend stop: zero twist published right after the bump
        zeros = lambda ms: [m for m in ms if m["msg"]["linear"]["x"] == 0.0]  # noqa: E731
        zero = zeros(server.wait_ops("publish", lambda ms: len(zeros(ms)) >= 2))
        assert len(zero) >= 2


def test_cmd_vel_mode_closes_on_odometry():
    with RosbridgeServer() as server:
        cfg = _cfg(server.url, mode="cmd_vel", linear_speed_mps=1.0, angular_speed_radps=3.0)
        with make_robot(cfg) as robot:
            r1 = robot.act(Action.MOVE_AHEAD)
            r2 = robot.act(Action.TURN_RIGHT)
        pubs = [m for m in server.ops("publish") if m["topic"] == "/cmd_vel"]
        moving = [m for m in pubs if m["msg"]["linear"]["x"] > 0]
        turning = [m for m in pubs if m["msg"]["angular"]["z"] < 0]
        assert moving and all(m["msg"]["linear"]["x"] == 1.0 for m in moving)
        assert turning and all(m["msg"]["angular"]["z"] == -3.0 for m in turning)
        assert not server.ops("send_action_goal")
    # it stops once odometry covers the step: at or a few odometry ticks past it (loose: a loaded CI machine)
    assert 0.25 <= r1.pose[0] < 0.25 + 0.25
    assert -math.radians(30) - 0.5 < r2.pose[2] <= -math.radians(30) + 1e-6


def test_service_call_and_missing_action_server():
    with RosbridgeServer() as server:
        client = RosbridgeClient(server.url)
        client.connect()
        assert client.call_service("/reset_pose", {}, "irobot_create_msgs/srv/ResetPose") == {}
        with pytest.raises(RobotError, match="ros2 service list"):
            client.call_service("/nope", {})
        client.close()
        cfg = _cfg(server.url, drive_distance_action="/not_there")
        with make_robot(cfg) as robot:
            with pytest.raises(RobotError, match="ros2 action list"):
                robot.act(Action.MOVE_AHEAD)


def test_unreachable_rosbridge_names_the_fix():
    with RosbridgeServer() as server:
        url = server.url
    with pytest.raises(RobotError, match="rosbridge_websocket_launch"):
        make_robot(_cfg(url, connect_timeout_s=1)).connect()


def test_lost_rosbridge_raises_robot_error():
    server = RosbridgeServer().__enter__()
    robot = make_robot(_cfg(server.url, action_timeout_s=2))
    robot.connect()
    assert not robot.act(Action.TURN_LEFT).bumped
    server.__exit__(None, None, None)  # rosbridge goes away mid-run
    with pytest.raises(RobotError, match="lost rosbridge"):
        for _ in range(3):
            robot.act(Action.MOVE_AHEAD)
    robot.stop()  # never raises, even with the connection gone
    robot.disconnect()


def test_pressed_bumper_does_not_stop_a_turn_but_a_cliff_does():
    robot = make_robot(_cfg("ws://127.0.0.1:9"))
    bump, cliff = {"detections": [{"type": 1}]}, {"detections": [{"type": 2}]}
    robot._action = Action.TURN_LEFT
    robot._on_hazards(bump)
    assert robot._hazard is None
    robot._on_hazards(cliff)
    assert robot._hazard == "cliff"
    robot._hazard, robot._action = None, Action.MOVE_AHEAD
    robot._on_hazards({"detections": [{"type": 5}, {"type": 1}]})  # proximity is ignored, the bump is not
    assert robot._hazard == "bump"
