"""The ros2 backend against the loopback rosbridge server of tests/fakes (rosbridge_suite 2.1.0's behaviour).

Time bounds here are loose on purpose (a loaded CI machine): each is far below what the behaviour it guards
against would take (websockets' default keepalive notices a silent link after about 40 s; a goal on a
stock server runs to its end before a cancel is read)."""

import math
import threading
import time

import pytest

from pixnav_cli.actions import Action
from pixnav_cli.config import PixnavConfig, with_overrides
from pixnav_cli.errors import ConfigError, RobotError
from pixnav_cli.robot.base import make_robot
from pixnav_cli.robot.rosbridge import RosbridgeClient, cancel_op
from tests.fakes.rosbridge_server import RosbridgeServer, SilentLink


def _cfg(url, **backend):
    return with_overrides(PixnavConfig(), **{"robot.backend": {"type": "ros2", "url": url, **backend}})


def _actions(url, **backend):
    return _cfg(url, mode="actions", send_action_goals_in_new_thread=True, **backend)


def _cmd_vel(server):
    return [m for m in server.ops("publish") if m["topic"] == "/cmd_vel"]


def _is_zero(m):
    return m["msg"]["linear"]["x"] == 0.0 and m["msg"]["angular"]["z"] == 0.0


# -- the default mode: cmd_vel closed on odometry ---------------------------------------------------
def test_cmd_vel_is_the_default_and_closes_on_odometry():
    assert PixnavConfig().robot.backend.type == "sim"
    assert _cfg("ws://x").robot.backend.mode == "cmd_vel"
    with RosbridgeServer() as server:
        cfg = _cfg(server.url, linear_speed_mps=1.0, angular_speed_radps=3.0)
        with make_robot(cfg) as robot:
            r1 = robot.act(Action.MOVE_AHEAD)
            r2 = robot.act(Action.TURN_RIGHT)
        pubs = _cmd_vel(server)
        moving = [m for m in pubs if m["msg"]["linear"]["x"] > 0]
        turning = [m for m in pubs if m["msg"]["angular"]["z"] < 0]
        assert moving and all(m["msg"]["linear"]["x"] == 1.0 for m in moving)
        assert turning and all(m["msg"]["angular"]["z"] == -3.0 for m in turning)
        assert not server.ops("send_action_goal")
        assert _is_zero(server.wait_ops("publish", lambda ms: bool(ms) and _is_zero(ms[-1]))[-1])
        assert server.ops("status") == [] and not server.log
    # it stops once odometry covers the step: at or a few odometry ticks past it (loose: a loaded CI machine)
    assert not (r1.bumped or r2.bumped)
    assert 0.25 <= r1.pose[0] < 0.25 + 0.25
    assert -math.radians(30) - 0.5 < r2.pose[2] <= -math.radians(30) + 1e-6


def test_cmd_vel_bump_stops_the_step():
    with RosbridgeServer() as server:
        server.base.wall_x = 0.1
        with make_robot(_cfg(server.url, linear_speed_mps=1.0)) as robot:
            r = robot.act(Action.MOVE_AHEAD)
        assert r.bumped and r.hazard == "bump"
        assert r.pose[0] == pytest.approx(0.1, abs=0.02)
        assert server.base.vx == 0.0


def test_stop_from_another_thread_ends_a_cmd_vel_motion():
    with RosbridgeServer() as server:
        with make_robot(_cfg(server.url, linear_speed_mps=0.05)) as robot:  # the step would take 5 s
            threading.Timer(0.3, robot.stop).start()
            t0 = time.monotonic()
            r = robot.act(Action.MOVE_AHEAD)
            took = time.monotonic() - t0
            assert r.info.get("stopped") and not r.bumped
            assert took < 2.5
            # the zero Twist came after every motion command
            assert _is_zero(server.wait_ops("publish", lambda ms: bool(ms) and _is_zero(ms[-1]))[-1])
            assert server.base.vx == 0.0


# -- actions mode: opt-in, refused on a stock server ------------------------------------------------
def test_actions_mode_is_refused_without_the_new_thread_setting():
    with pytest.raises(ConfigError, match="send_action_goals_in_new_thread:=true"):
        _cfg("ws://x", mode="actions")


def test_stock_server_reads_a_cancel_only_after_the_goal_ends():
    """Why actions mode is refused by default: the fake's send_action_goal blocks the client's message thread
    as rosbridge's does, so the cancel (and a zero Twist) are read only once the goal has run to its end."""
    for new_thread, expect_status in ((False, 4), (True, 5)):
        with RosbridgeServer(goal_s=0.6, send_action_goals_in_new_thread=new_thread) as server:
            client = RosbridgeClient(server.url)
            client.connect()
            t0 = time.monotonic()
            goal = client.send_action_goal("/drive_distance", "irobot_create_msgs/action/DriveDistance", {"distance": 0.25, "max_translation_speed": 0.1})
            time.sleep(0.1)
            client.send_and_confirm([cancel_op("/drive_distance", goal.id)])
            reply = goal.wait(5.0)
            took = time.monotonic() - t0
            client.close()
        assert reply["status"] == expect_status
        if new_thread:
            assert took < 0.5 and server.base.x < 0.25
        else:
            assert took >= 0.6 and server.base.x == pytest.approx(0.25)


def test_actions_mode_is_refused_when_rosapi_reports_a_stock_server():
    with RosbridgeServer(send_action_goals_in_new_thread=False) as server:
        with pytest.raises(RobotError, match=r"send_action_goals_in_new_thread:=true.*or use mode cmd_vel"):
            make_robot(_actions(server.url)).connect()
        assert not server.ops("send_action_goal") and not server.ops("advertise")


def test_action_goals_and_odometry():
    with RosbridgeServer(send_action_goals_in_new_thread=True) as server:
        with make_robot(_actions(server.url)) as robot:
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
        last = server.wait_ops("publish", lambda ms: bool(ms) and _is_zero(ms[-1]))[-1]
        assert last["topic"] == "/cmd_vel" and _is_zero(last)
    assert not (r1.bumped or r2.bumped or r3.bumped)
    # odometry is reported in the start frame even though the odom frame is offset and rotated
    assert r1.pose[:3] == pytest.approx((0.25, 0.0, 0.0), abs=1e-6)
    assert r2.pose[2] == pytest.approx(math.radians(30), abs=1e-6)
    assert r3.pose[0] == pytest.approx(0.25 + 0.25 * math.cos(math.radians(30)), abs=1e-6)
    assert r3.pose[1] == pytest.approx(0.25 * math.sin(math.radians(30)), abs=1e-6)


@pytest.mark.parametrize("accept_s", [0.005, 0.3])
def test_stop_cancels_a_goal_in_flight(accept_s):
    """With accept_s 0.3 the first cancel arrives before the goal has a handle and rosbridge drops it; the
    backend sends it again until the goal ends."""
    with RosbridgeServer(goal_s=1.5, accept_s=accept_s, send_action_goals_in_new_thread=True) as server:
        with make_robot(_actions(server.url)) as robot:
            threading.Timer(0.1, robot.stop).start()
            t0 = time.monotonic()
            r = robot.act(Action.MOVE_AHEAD)
            took = time.monotonic() - t0
        assert r.info["status"] == 5 and r.info.get("stopped") and not r.bumped
        assert took < 1.2 and r.pose[0] < 0.2
        cancels = server.ops("cancel_action_goal")
        assert cancels and all(c["id"] == server.ops("send_action_goal")[0]["id"] for c in cancels)
        if accept_s > 0.1:
            assert len(cancels) >= 2


def test_bump_aborts_goal_and_is_reported():
    with RosbridgeServer(send_action_goals_in_new_thread=True) as server:
        server.base.wall_x = 0.4
        with make_robot(_actions(server.url)) as robot:
            a = robot.act(Action.MOVE_AHEAD)
            b = robot.act(Action.MOVE_AHEAD)
        assert not a.bumped
        assert b.bumped and b.hazard == "bump"
        assert b.pose[0] == pytest.approx(0.4, abs=1e-6)
        zeros = lambda ms: [m for m in ms if _is_zero(m)]  # noqa: E731
        assert len(zeros(server.wait_ops("publish", lambda ms: len(zeros(ms)) >= 2))) >= 2


# -- the pre-flight check over rosapi ---------------------------------------------------------------
def _no_odom(s):
    del s.topics["/odom"]


def _twist_stamped(s):
    s.topics["/cmd_vel"] = "geometry_msgs/msg/TwistStamped"


def _no_listener(s):
    s.topic_subscribers["/cmd_vel"] = []


def _no_create_msgs(s):
    s.missing_packages.add("irobot_create_msgs")


def _no_rosapi(s):
    s.rosapi = False


@pytest.mark.parametrize(
    "breakage, backend, message",
    [
        (_no_odom, {}, r"no topic /odom \(nav_msgs/msg/Odometry\) on the robot: check `ros2 topic list`.*odom_topic=''"),
        (_twist_stamped, {}, r"/cmd_vel is geometry_msgs/msg/TwistStamped on the robot, pixnav needs geometry_msgs/msg/Twist"),
        (_no_listener, {}, r"nothing on the robot subscribes to /cmd_vel"),
        (_no_create_msgs, {}, r"cannot load irobot_create_msgs/msg/HazardDetectionVector.*ros-\$ROS_DISTRO-irobot-create-msgs.*hazard_topic=''"),
        (_no_rosapi, {}, r"/rosapi/topics_and_raw_types did not answer.*rosbridge_websocket_launch.xml"),
        (lambda s: None, {"mode": "actions", "send_action_goals_in_new_thread": True, "drive_distance_action": "/not_there"},
         r"no action server /not_there on the robot: check `ros2 action list`"),
    ],
)
def test_refuses_to_drive_blind(breakage, backend, message):
    with RosbridgeServer(send_action_goals_in_new_thread=True) as server:
        breakage(server)
        with pytest.raises(RobotError, match=message):
            make_robot(_cfg(server.url, **backend)).connect()
        assert not server.ops("advertise") and not server.ops("subscribe") and not _cmd_vel(server)


def test_missing_create_msgs_would_fail_silently_and_is_fine_without_hazards():
    with RosbridgeServer() as server:
        server.missing_packages.add("irobot_create_msgs")
        client = RosbridgeClient(server.url)
        client.connect()
        client.subscribe("/hazard_detection", "irobot_create_msgs/msg/HazardDetectionVector", lambda m: None)
        time.sleep(0.2)
        client.close()
        assert server.subscribers("/hazard_detection") == 0 and server.ops("status") == []  # nothing said on the wire
        assert any("cannot load" in line for line in server.log)
        with make_robot(_cfg(server.url, hazard_topic="")) as robot:
            assert not robot.act(Action.TURN_LEFT).bumped


def test_fragmented_messages_are_reassembled():
    with RosbridgeServer(fragment_size=120) as server:
        with make_robot(_cfg(server.url, linear_speed_mps=1.0)) as robot:
            r = robot.act(Action.MOVE_AHEAD)
        assert 0.25 <= r.pose[0] < 0.5


# -- a lost link stops the run within about a second --------------------------------------------------
def test_silent_network_loss_is_noticed_by_the_keepalive():
    with RosbridgeServer() as server:
        link = SilentLink(server.port)
        # no odometry: only the keepalive can notice (the open-loop step would take 5 s)
        robot = make_robot(_cfg(link.url, odom_topic="", linear_speed_mps=0.05))
        robot.connect()
        cut_at = time.monotonic() + 0.3
        threading.Timer(0.3, link.cut).start()
        with pytest.raises(RobotError, match="lost rosbridge"):
            robot.act(Action.MOVE_AHEAD)
        noticed_after = time.monotonic() - cut_at
        # defaults: a ping every 0.25 s, 0.5 s for its pong, 0.25 s for a close frame: about 1 s (the bound
        # leaves room for a loaded CI machine; a 40 s websockets default would fail it by far)
        assert noticed_after < 2.5
        assert robot.stop() is False  # the link is gone: the stop cannot be delivered
        robot.disconnect()
        link.close()


def test_stale_odometry_stops_the_robot_and_faults():
    with RosbridgeServer() as server:
        with make_robot(_cfg(server.url, linear_speed_mps=0.05, odom_stale_ms=300)) as robot:
            threading.Timer(0.3, lambda: setattr(server, "odom_paused", True)).start()
            t0 = time.monotonic()
            with pytest.raises(RobotError, match=r"no odometry on /odom for \d+ ms \(robot.backend.odom_stale_ms=300\): stopped"):
                robot.act(Action.MOVE_AHEAD)
            assert time.monotonic() - t0 < 2.0
            assert _is_zero(server.wait_ops("publish", lambda ms: bool(ms) and _is_zero(ms[-1]))[-1])
            time.sleep(0.05)
            assert server.base.vx == 0.0
            with pytest.raises(RobotError, match="no odometry"):  # and it does not start another motion
                robot.act(Action.TURN_LEFT)


# -- stop() -> bool ----------------------------------------------------------------------------------
def test_stop_reports_delivery():
    server = RosbridgeServer().__enter__()
    robot = make_robot(_cfg(server.url))
    assert robot.stop() is False  # not connected: nothing delivered
    robot.connect()
    assert robot.stop() is True
    assert _is_zero(server.wait_ops("publish", lambda ms: bool(ms))[-1])
    server.__exit__(None, None, None)  # rosbridge goes away
    assert robot.client.closed.wait(5.0)
    assert robot.stop() is False  # never raises, says it was not delivered
    robot.disconnect()
    assert robot.stop() is False


def test_lost_rosbridge_raises_robot_error():
    server = RosbridgeServer().__enter__()
    robot = make_robot(_cfg(server.url, action_timeout_s=2))
    robot.connect()
    assert not robot.act(Action.TURN_LEFT).bumped
    server.__exit__(None, None, None)  # rosbridge goes away mid-run
    with pytest.raises(RobotError, match="lost rosbridge"):
        for _ in range(3):
            robot.act(Action.MOVE_AHEAD)
    assert robot.stop() is False
    robot.disconnect()


# -- the rest --------------------------------------------------------------------------------------
def test_service_calls():
    with RosbridgeServer() as server:
        client = RosbridgeClient(server.url)
        client.connect()
        assert client.call_service("/reset_pose", {}, "irobot_create_msgs/srv/ResetPose") == {}
        with pytest.raises(RobotError, match=r"Service /nope does not exist; check it exists with `ros2 service list`"):
            client.call_service("/nope", {})
        assert client.call_service("/rosapi/topic_type", {"topic": "/odom"}) == {"type": "nav_msgs/msg/Odometry"}
        client.close()


def test_unreachable_rosbridge_names_the_fix():
    with RosbridgeServer() as server:
        url = server.url
    with pytest.raises(RobotError, match="rosbridge_websocket_launch"):
        make_robot(_cfg(url, connect_timeout_s=1)).connect()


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


def test_an_action_that_times_out_is_canceled():
    """No result within action_timeout_s: the goal may still be running on the robot, so the stop that
    follows must cancel it (a zero Twist alone does not end a drive_distance goal)."""
    with RosbridgeServer(goal_s=5.0, send_action_goals_in_new_thread=True) as server:
        with make_robot(_actions(server.url, action_timeout_s=0.5)) as robot:
            with pytest.raises(RobotError, match="no answer from action /drive_distance"):
                robot.act(Action.MOVE_AHEAD)
            goal_id = server.ops("send_action_goal")[0]["id"]
            cancels = server.wait_ops("cancel_action_goal", lambda ms: bool(ms), timeout_s=2.0)
            assert cancels and all(c["id"] == goal_id for c in cancels)
            time.sleep(0.1)
            x = server.base.x
            time.sleep(0.3)
            assert server.base.x == x < 0.25  # the goal ended where it was canceled
