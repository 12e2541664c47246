"""The `ros` camera: sensor_msgs images from a loopback rosbridge server (tests/fakes/rosbridge_server.py)."""

import json

import numpy as np
import pytest

from pixnav_cli.config import PixnavConfig, with_overrides
from pixnav_cli.errors import ConfigError, RobotError
from pixnav_cli.robot.camera import camera_config_from_source, make_camera
from pixnav_cli.robot.ros_camera import RosImageCamera
from tests.fakes.rosbridge_server import RosbridgeServer, compressed_msg, image_msg, pattern_frame

RGB = pattern_frame()
TOPIC = "/camera/image_raw"


def _cfg(url, topic=TOPIC, **camera):
    return with_overrides(
        PixnavConfig(), **{"robot.backend": {"type": "ros2", "url": url}, "robot.camera": {"type": "ros", "topic": topic, **camera}}
    )


def _read_one(server, **camera):
    with make_camera(_cfg(server.url, **camera)) as cam:
        assert isinstance(cam, RosImageCamera)
        return cam.read(), cam


def test_camera_flag_selects_a_ros_topic():
    assert camera_config_from_source("ros:/camera/image_raw/compressed") == {"type": "ros", "topic": "/camera/image_raw/compressed"}
    assert camera_config_from_source("rtsp://cam/1")["type"] == "opencv"


@pytest.mark.parametrize("encoding, pad", [("rgb8", 0), ("bgr8", 0), ("rgba8", 0), ("rgb8", 8), ("mono8", 3)])
def test_raw_image_encodings(encoding, pad):
    with RosbridgeServer(images={TOPIC: image_msg(RGB, encoding, pad)}) as server:
        frame, cam = _read_one(server)
        assert cam.msg_type == "sensor_msgs/msg/Image"  # asked from rosapi
        assert [m["service"] for m in server.ops("call_service")] == ["/rosapi/topic_type"]
        assert [(m["topic"], m["type"]) for m in server.ops("subscribe")] == [(TOPIC, "sensor_msgs/msg/Image")]
    want = np.repeat(RGB[..., :1], 3, axis=2) if encoding == "mono8" else RGB
    assert frame.dtype == np.uint8 and frame.shape == RGB.shape
    assert np.array_equal(frame, want)


def test_compressed_jpeg_and_png():
    with RosbridgeServer(images={"/a/compressed": compressed_msg(RGB, "jpeg"), "/b/compressed": compressed_msg(RGB, "png")}) as server:
        jpeg, cam = _read_one(server, topic="/a/compressed")
        png, _ = _read_one(server, topic="/b/compressed")
        assert cam.msg_type == "sensor_msgs/msg/CompressedImage"
    assert jpeg.shape == RGB.shape and np.abs(jpeg.astype(int) - RGB).mean() < 8  # lossy
    assert np.array_equal(png, RGB)


def test_read_gives_the_newest_frame_and_none_when_the_link_is_lost():
    server = RosbridgeServer(images={TOPIC: image_msg(RGB, "rgb8")}, image_s=0.01).__enter__()
    cam = make_camera(_cfg(server.url))
    cam.open()
    first = cam.read()
    server.images[TOPIC] = image_msg(255 - RGB, "rgb8")
    second = cam.read()
    while np.array_equal(second, first):  # at most one frame already queued before the change
        second = cam.read()
    assert np.array_equal(second, 255 - RGB)
    server.__exit__(None, None, None)
    assert cam.read() is None or cam.read() is None  # a queued frame, then the end: the drive loop says camera_lost
    cam.close()


def test_large_frames_arrive_in_fragments():
    big = pattern_frame(240, 320)
    with RosbridgeServer(images={TOPIC: image_msg(big, "rgb8")}, fragment_size=20000) as server:
        frame, _ = _read_one(server)
    assert np.array_equal(frame, big)


@pytest.mark.parametrize(
    "images, topic, message",
    [
        ({}, TOPIC, r"no topic /camera/image_raw on the robot: check `ros2 topic list \| grep image`"),
        ({}, "/odom", r"/odom is nav_msgs/msg/Odometry, not an image"),
        ({TOPIC: {**image_msg(RGB, "rgb8"), "encoding": "16UC1"}}, TOPIC, r"encoding '16UC1' is not supported.*rgb8"),
    ],
)
def test_errors_name_the_fix(images, topic, message):
    with RosbridgeServer(images=images) as server:
        with pytest.raises(RobotError, match=message):
            frame, _ = _read_one(server, topic=topic)
            raise AssertionError("read() should have refused the frame")


def test_no_frames_within_the_timeout():
    with RosbridgeServer() as server:
        server.topics[TOPIC] = "sensor_msgs/msg/Image"  # advertised but silent
        with pytest.raises(RobotError, match=r"no image on /camera/image_raw within 0.5 s: check `ros2 topic hz"):
            make_camera(_cfg(server.url, connect_timeout_s=0.5)).open()


def test_url_comes_from_the_ros2_robot_or_the_camera():
    cfg = with_overrides(PixnavConfig(), **{"robot.camera": {"type": "ros", "topic": TOPIC}})
    with pytest.raises(ConfigError, match="a ros camera needs a rosbridge URL"):
        make_camera(cfg)
    cfg = with_overrides(cfg, **{"robot.camera": {"type": "ros", "topic": TOPIC, "url": "ws://cam:9090"}})
    assert make_camera(cfg).client.url == "ws://cam:9090"
    assert make_camera(_cfg("ws://robot:9090")).client.url == "ws://robot:9090"


def test_drive_dry_run_with_a_ros_camera(runner, cli):
    with RosbridgeServer(images={"/cam/compressed": compressed_msg(pattern_frame(240, 320), "jpeg")}) as server:
        res = runner.invoke(cli, ["--set", f"robot.backend={{type: ros2, url: '{server.url}'}}", "drive", "--robot", "ros2",
                                  "--camera", "ros:/cam/compressed", "--policy", "heuristic", "--pixel", "80,60",
                                  "--dry-run", "--max-steps", "3", "--json"])
        assert res.exit_code == 0, res.output
        assert [(m["topic"], m["type"]) for m in server.ops("subscribe")] == [("/cam/compressed", "sensor_msgs/msg/CompressedImage")]
        assert not server.ops("publish") and not server.ops("advertise")  # a dry run never moves the robot
    out = json.loads(res.stdout)
    assert out["steps"] >= 1
