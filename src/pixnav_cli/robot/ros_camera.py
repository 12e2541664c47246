"""A camera on a ROS 2 image topic, through rosbridge: `--camera ros:/camera/image_raw/compressed`.

Most ROS robots carry their camera on the robot, published as `sensor_msgs/msg/CompressedImage` (JPEG or PNG,
what `image_transport`'s compressed plugin sends) or raw `sensor_msgs/msg/Image`. rosbridge sends a message's
uint8[] `data` as base64 (rosbridge_library/internal/message_conversion.py), decoded here with numpy (raw) or
cv2.imdecode (compressed).

The camera opens its own websocket to rosbridge, even when the robot is the ros2 backend on the same server:
a frame is tens to hundreds of kilobytes, and on a shared socket it would sit in front of a Stop. Only the
newest frame is kept and it is decoded when `read()` takes it (a 30 Hz stream costs nothing between steps).
A lost link ends the stream: `read()` returns None, which the drive loop reports as `camera_lost`.
"""

from __future__ import annotations

import base64
import threading

import numpy as np

from pixnav_cli.errors import ConfigError, RobotError
from pixnav_cli.robot.camera import Camera, register_camera
from pixnav_cli.robot.rosbridge import RosbridgeClient

COMPRESSED = "sensor_msgs/msg/CompressedImage"
IMAGE = "sensor_msgs/msg/Image"
#: Image encodings (sensor_msgs/image_encodings.hpp names) -> (channels, the channel order to get RGB)
ENCODINGS = {"rgb8": (3, [0, 1, 2]), "bgr8": (3, [2, 1, 0]), "rgba8": (4, [0, 1, 2]), "bgra8": (4, [2, 1, 0]), "mono8": (1, [0, 0, 0])}


def decode_image(msg: dict) -> np.ndarray:
    """sensor_msgs/msg/Image (8-bit encodings) -> (H, W, 3) uint8 RGB; rows may be padded (`step`)."""
    encoding = str(msg.get("encoding", "")).lower()
    if encoding not in ENCODINGS:
        raise RobotError(
            f"image encoding '{msg.get('encoding')}' is not supported (use one of {', '.join(ENCODINGS)}): republish the "
            "camera as rgb8/bgr8, or use its compressed topic (--camera ros:/TOPIC/compressed)"
        )
    channels, order = ENCODINGS[encoding]
    h, w, step = int(msg["height"]), int(msg["width"]), int(msg.get("step") or int(msg["width"]) * channels)
    data = np.frombuffer(base64.standard_b64decode(msg["data"]), dtype=np.uint8)
    if data.size < h * step or step < w * channels:
        raise RobotError(f"a {w}x{h} {encoding} image came with {data.size} bytes (step {step}): check the camera driver")
    pixels = data[: h * step].reshape(h, step)[:, : w * channels].reshape(h, w, channels)
    return np.ascontiguousarray(pixels[..., order])


def decode_compressed(msg: dict) -> np.ndarray:
    """sensor_msgs/msg/CompressedImage (JPEG or PNG) -> (H, W, 3) uint8 RGB."""
    import cv2

    fmt = str(msg.get("format", ""))
    if "compressedDepth" in fmt:
        raise RobotError(f"'{fmt}' is a depth image: point --camera ros:/TOPIC at the colour camera's compressed topic")
    buf = np.frombuffer(base64.standard_b64decode(msg["data"]), dtype=np.uint8)
    bgr = cv2.imdecode(buf, cv2.IMREAD_COLOR)
    if bgr is None:
        raise RobotError(f"cannot decode a CompressedImage of format '{fmt}' ({buf.size} bytes): check the camera's image_transport")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


DECODERS = {COMPRESSED: decode_compressed, IMAGE: decode_image}


def rosbridge_url(cfg, camera_cfg) -> str:
    if camera_cfg.url:
        return camera_cfg.url
    if cfg.robot.backend.type == "ros2":
        return cfg.robot.backend.url
    raise ConfigError(
        "a ros camera needs a rosbridge URL: --set 'robot.camera={type: ros, topic: \"/camera/image_raw/compressed\", "
        "url: \"ws://HOST:9090\"}' (or drive a --robot ros2, whose url it uses)"
    )


@register_camera("ros")
class RosImageCamera(Camera):
    def __init__(self, cfg, camera_cfg) -> None:
        super().__init__(cfg, camera_cfg)
        b = cfg.robot.backend
        keepalive = (b.ping_interval_s, b.ping_timeout_s) if b.type == "ros2" else (0.25, 0.5)
        self.client = RosbridgeClient(rosbridge_url(cfg, camera_cfg), camera_cfg.connect_timeout_s, *keepalive)
        self.msg_type = ""
        self._cond = threading.Condition()
        self._latest: dict | None = None
        self._seq = 0
        self._taken = 0
        self.frames_received = 0

    def open(self) -> None:
        c = self.ccfg
        self.client.connect()
        try:
            self.msg_type = self._resolve_type()
            self.client.subscribe(c.topic, self.msg_type, self._on_image, throttle_rate_ms=c.throttle_rate_ms)
            threading.Thread(target=self._wake_on_close, name="ros-camera-watch", daemon=True).start()
            with self._cond:
                if not self._cond.wait_for(lambda: self._seq > 0 or self.client.closed.is_set(), c.connect_timeout_s):
                    raise RobotError(
                        f"no image on {c.topic} within {c.connect_timeout_s:g} s: check `ros2 topic hz {c.topic}` on the robot"
                    )
        except BaseException:
            self.client.close()
            raise

    def _resolve_type(self) -> str:
        c = self.ccfg
        try:
            have = str(self.client.call_service("/rosapi/topic_type", {"topic": c.topic}).get("type") or "")
        except RobotError as exc:
            raise RobotError(f"cannot ask rosapi for {c.topic}'s type ({exc}): start rosbridge with its launch file, which starts rosapi") from None
        if not have:
            raise RobotError(f"no topic {c.topic} on the robot: check `ros2 topic list | grep image` and pass --camera ros:/THAT_TOPIC")
        if have not in DECODERS:
            raise RobotError(f"{c.topic} is {have}, not an image: pass a {COMPRESSED} or {IMAGE} topic to --camera ros:/TOPIC")
        if c.msg_type != "auto" and c.msg_type != have:
            raise RobotError(f"{c.topic} is {have} on the robot, the config says {c.msg_type}: set robot.camera.msg_type to auto")
        return have

    def _on_image(self, msg: dict) -> None:
        with self._cond:
            self._latest, self._seq = msg, self._seq + 1
            self.frames_received += 1
            self._cond.notify_all()

    def _wake_on_close(self) -> None:
        self.client.closed.wait()
        with self._cond:
            self._cond.notify_all()

    def read(self) -> np.ndarray | None:
        """The newest frame not read yet (waits for one); None once the link to rosbridge is gone."""
        with self._cond:
            self._cond.wait_for(lambda: self._seq > self._taken or self.client.closed.is_set())
            if self._seq <= self._taken:
                return None
            self._taken, msg = self._seq, self._latest
        return DECODERS[self.msg_type](msg)

    def close(self) -> None:
        self.client.close()
