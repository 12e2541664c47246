"""Camera sources and the adapter that turns their frames into what the policy was trained on.

A `Camera` yields RGB uint8 frames (H, W, 3); `read()` returns None when the stream ends (a replayed
video file). Backends sit in a registry keyed by `robot.camera.type`:

- `sim`: the simulated robot's own render (already at the policy's resolution and field of view);
- `opencv`: `cv2.VideoCapture` on a device index, a stream URL, or a video file (replayed frame by frame);
- `oakd`: the OAK-D colour camera through `depthai` (optional extra `oakd`); its field of view is that of the
  preview it delivers (`preview_hfov_deg`), not the sensor's.

`FrameAdapter` centre-crops a wider camera to the policy's horizontal FOV, crops to the policy's aspect
ratio and resizes to `camera.width x camera.height`. A narrower camera cannot be widened: the adapter
keeps the frame and `warning` says by how much the views differ.
"""

from __future__ import annotations

import math
import threading
from abc import ABC, abstractmethod
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from pixnav_cli.errors import ConfigError, InputError, RobotError, missing_extra, unknown_name

if TYPE_CHECKING:
    from pixnav_cli.robot.base import Robot


class CameraStalled(RobotError):
    """No new frame within robot.safety.frame_stall_s."""


class CameraEnded(RobotError):
    """A replayed video file ran out of frames (a normal end)."""


class CameraLost(RobotError):
    """A live camera stopped giving frames (unplugged, stream closed)."""


class Camera(ABC):
    type: ClassVar[str] = ""
    #: read() renders synchronously in this process (the sim): no reader thread, no stall possible
    in_process: ClassVar[bool] = False
    #: a recorded file: its end is a normal end of the run, not a lost camera
    replay: bool = False

    def __init__(self, cfg, camera_cfg) -> None:
        self.cfg = cfg
        self.ccfg = camera_cfg

    @property
    def hfov_deg(self) -> float:
        """The source's horizontal FOV in degrees (defaults to the policy's)."""
        value = getattr(self.ccfg, "hfov_deg", None)
        return float(value) if value is not None else float(self.cfg.camera.hfov_deg)

    def open(self) -> None:  # noqa: B027  (optional hook)
        pass

    @abstractmethod
    def read(self) -> np.ndarray | None:
        """The next RGB frame (H, W, 3) uint8, or None at the end of the stream."""

    def close(self) -> None:  # noqa: B027  (optional hook)
        pass

    def __enter__(self) -> Camera:
        self.open()
        return self

    def __exit__(self, *exc) -> None:
        self.close()


CAMERAS: dict[str, type[Camera]] = {}


def register_camera(type_: str) -> Callable[[type[Camera]], type[Camera]]:
    def deco(cls: type[Camera]) -> type[Camera]:
        cls.type = type_
        CAMERAS[type_] = cls
        return cls

    return deco


def make_camera(cfg, robot: Robot | None = None) -> Camera:
    ccfg = cfg.robot.camera
    if ccfg.type not in CAMERAS:
        raise ConfigError(unknown_name("camera type", ccfg.type, sorted(CAMERAS), source=" (--camera)"))
    cls = CAMERAS[ccfg.type]
    return cls(cfg, ccfg, robot=robot) if cls is SimCamera else cls(cfg, ccfg)


def camera_config_from_source(source: str) -> dict:
    """`--camera SOURCE` -> a `robot.camera` mapping: 'sim', 'oakd', 'ros:/TOPIC' (a ROS 2 image topic through
    rosbridge, robot/ros_camera.py), a device index, a URL or a file."""
    text = source.strip()
    if text in ("sim", "oakd"):
        return {"type": text}
    if text.startswith("ros:"):
        return {"type": "ros", "topic": text[len("ros:"):]}
    return {"type": "opencv", "source": text}


@register_camera("sim")
class SimCamera(Camera):
    in_process = True

    def __init__(self, cfg, camera_cfg, robot: Robot | None = None) -> None:
        super().__init__(cfg, camera_cfg)
        self.robot = robot

    def open(self) -> None:
        if self.robot is None or not self.robot.capabilities.camera:
            raise ConfigError("--camera sim renders the simulated robot's view: use it with --robot sim, or pass --camera 0 (a webcam) / --camera oakd")

    def read(self) -> np.ndarray | None:
        return self.robot.observe()


def _is_url(text: str) -> bool:
    return "://" in text


@register_camera("opencv")
class OpenCVCamera(Camera):
    """A device or stream is read continuously in a thread (read() returns the newest frame, never a stale
    buffered one); a video file is replayed one frame per read()."""

    def __init__(self, cfg, camera_cfg) -> None:
        super().__init__(cfg, camera_cfg)
        src = camera_cfg.source.strip()
        self.is_file = not src.isdigit() and not _is_url(src)
        self.replay = self.is_file
        if self.is_file and not Path(src).is_file():
            raise InputError(f"camera source '{src}' is not a device index, a URL, or an existing video file: check --camera")
        self.source: int | str = int(src) if src.isdigit() else src
        self._cap: Any = None
        self._cond = threading.Condition()
        self._latest: np.ndarray | None = None
        self._seq = 0
        self._taken = 0
        self._ended = False
        self._thread: threading.Thread | None = None
        self.frames_read = 0

    def open(self) -> None:
        import cv2

        self._cap = cv2.VideoCapture(self.source)
        if not self._cap.isOpened():
            raise RobotError(f"cannot open camera source {self.source!r}: check the device index (ls /dev/video*), URL or file")
        for _ in range(self.ccfg.warmup_frames):
            self._cap.read()
        if not self.is_file:
            self._thread = threading.Thread(target=self._grab_loop, name="opencv-camera", daemon=True)
            self._thread.start()

    def _read_one(self) -> np.ndarray | None:
        import cv2

        ok, bgr = self._cap.read()
        if not ok or bgr is None:
            return None
        self.frames_read += 1
        return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)

    def _grab_loop(self) -> None:
        while not self._ended:
            frame = self._read_one()
            with self._cond:
                if frame is None:
                    self._ended = True
                else:
                    self._latest, self._seq = frame, self._seq + 1
                self._cond.notify_all()

    def read(self) -> np.ndarray | None:
        if self.is_file:
            return self._read_one()
        with self._cond:
            self._cond.wait_for(lambda: self._seq > self._taken or self._ended)
            if self._seq <= self._taken:
                return None
            self._taken = self._seq
            return self._latest

    def close(self) -> None:
        self._ended = True
        if self._thread is not None:
            self._thread.join(2.0)
        if self._cap is not None:
            self._cap.release()
            self._cap = None


#: the OAK-D colour sensor (Sony IMX378): its full width, and the width of the 4K window (3840x2160, centred)
#: that depthai 2.x's THE_1080_P mode scales by 1/2 (`video` and `preview` are cropped from that window;
#: Luxonis' ColorCamera docs, "isp -> video -> preview"; the 69 deg spec HFOV is for the full 4056 px)
IMX378_WIDTH_PX = 4056
IMX378_1080P_WINDOW_PX = 3840


def preview_hfov_deg(sensor_hfov_deg: float, window_frac: float, video_size: tuple[int, int],
                     preview_size: tuple[int, int], keep_aspect: bool) -> float:
    """Horizontal FOV of a depthai 2.x ColorCamera preview, degrees.

    The preview is the `video` frame (a `window_frac` part of the sensor's full width) downscaled to the
    preview size; with keep-aspect-ratio on (depthai's default) the video frame is first centre-cropped to the
    preview's aspect ratio. With `f` the fraction of the full sensor width the preview keeps,

        f = window_frac * min(1, video_h * preview_w / preview_h / video_w)     (keep_aspect; else window_frac)
        hfov = 2 * atan(f * tan(sensor_hfov / 2))

    (a pinhole: a centred crop keeping fraction f of the width spans tan(hfov/2) scaled by f). For the OAK-D's
    640x480 preview at 1080p: f = 3840/4056 * 1440/1920 = 0.710, hfov = 52.0 deg, not the sensor's 69 deg.
    """
    (vw, vh), (pw, ph) = video_size, preview_size
    f = window_frac * (min(1.0, vh * pw / ph / vw) if keep_aspect else 1.0)
    return math.degrees(2 * math.atan(f * math.tan(math.radians(sensor_hfov_deg) / 2)))


@register_camera("oakd")
class OakDCamera(Camera):
    """OAK-D colour preview through depthai (v2 ColorCamera/XLinkOut API, or the v3 Camera node).

    `hfov_deg` (unless set in the config) is the FOV of what the preview delivers, computed from the pipeline
    (`preview_hfov_deg`) on depthai 2.x; on 3.x, whose sensor-mode choice is not modelled here, it is the
    sensor's `sensor_hfov_deg`. A device that goes away mid-run (unplugged, USB reset) raises CameraLost."""

    def __init__(self, cfg, camera_cfg) -> None:
        super().__init__(cfg, camera_cfg)
        self._pipeline: Any = None
        self._device: Any = None
        self._queue: Any = None
        self.delivered_hfov_deg: float | None = None
        self.frames_read = 0

    @property
    def hfov_deg(self) -> float:
        if self.ccfg.hfov_deg is not None:
            return float(self.ccfg.hfov_deg)
        return self.delivered_hfov_deg if self.delivered_hfov_deg is not None else float(self.ccfg.sensor_hfov_deg)

    def open(self) -> None:
        try:
            import depthai as dai
        except ImportError:
            raise missing_extra("depthai", "oakd") from None
        try:
            if hasattr(dai.node, "XLinkOut"):  # depthai 2.x
                self._open_v2(dai)
            else:  # depthai 3.x
                self._open_v3(dai)
        except RuntimeError as exc:
            raise RobotError(f"cannot start the OAK-D ({exc}): check the USB cable (USB3 port) and that no other program holds it") from None

    def _open_v2(self, dai: Any) -> None:
        c = self.ccfg
        pipeline = dai.Pipeline()
        cam = pipeline.create(dai.node.ColorCamera)
        cam.setResolution(dai.ColorCameraProperties.SensorResolution.THE_1080_P)  # the mode the FOV below models
        cam.setPreviewSize(c.preview_width, c.preview_height)
        cam.setPreviewKeepAspectRatio(True)  # square pixels: crop to the preview's aspect, never stretch
        cam.setInterleaved(False)
        cam.setColorOrder(dai.ColorCameraProperties.ColorOrder.BGR)
        cam.setFps(c.fps)
        self.delivered_hfov_deg = preview_hfov_deg(c.sensor_hfov_deg, IMX378_1080P_WINDOW_PX / IMX378_WIDTH_PX,
                                                   tuple(cam.getVideoSize()), tuple(cam.getPreviewSize()),
                                                   bool(cam.getPreviewKeepAspectRatio()))
        xout = pipeline.create(dai.node.XLinkOut)
        xout.setStreamName("rgb")
        cam.preview.link(xout.input)
        self._device = dai.Device(pipeline)
        self._queue = self._device.getOutputQueue(name="rgb", maxSize=1, blocking=False)

    def _open_v3(self, dai: Any) -> None:
        c = self.ccfg
        pipeline = dai.Pipeline()
        cam = pipeline.create(dai.node.Camera).build()
        self._queue = cam.requestOutput((c.preview_width, c.preview_height), fps=c.fps).createOutputQueue(maxSize=1, blocking=False)
        pipeline.start()
        self._pipeline = pipeline

    def read(self) -> np.ndarray | None:
        import cv2

        try:
            frame = self._queue.get()  # blocks until the next frame; the drive loop's watchdog bounds the wait
        except RuntimeError as exc:  # depthai raises XLinkReadError / a RuntimeError once the device is gone
            raise CameraLost(
                f"lost the OAK-D after {self.frames_read} frames ({exc}): the robot was stopped; check the USB cable "
                "(a USB3 port, a cable that carries data) and rerun"
            ) from None
        if frame is None:
            return None  # a live camera with no frame: FrameSource reports camera_lost
        self.frames_read += 1
        return cv2.cvtColor(frame.getCvFrame(), cv2.COLOR_BGR2RGB)

    def close(self) -> None:
        try:
            if self._pipeline is not None:
                self._pipeline.stop()
            if self._device is not None:
                self._device.close()
        except RuntimeError:  # closing a device that was unplugged: nothing left to release
            pass


class FrameAdapter:
    """Crop and resize source frames to the policy's camera (cfg.camera width, height, hfov_deg)."""

    def __init__(self, source_hfov_deg: float, policy_hfov_deg: float, width: int, height: int) -> None:
        self.source_hfov_deg = float(source_hfov_deg)
        self.policy_hfov_deg = float(policy_hfov_deg)
        self.width, self.height = int(width), int(height)
        self.warning: str | None = None
        if self.source_hfov_deg + 0.5 < self.policy_hfov_deg:
            self.warning = (
                f"camera hfov {self.source_hfov_deg:.1f} deg is narrower than the policy's {self.policy_hfov_deg:.1f} deg: "
                f"frames are used uncropped, so objects look {self.zoom:.2f}x larger than in training; use a wider "
                "camera or train with --set camera.hfov_deg to match"
            )
        self._box: tuple[int, int, int, int] | None = None
        self._box_for: tuple[int, int] | None = None

    @property
    def zoom(self) -> float:
        """How much larger the source shows things than the policy's camera (> 1: narrower source)."""
        return math.tan(math.radians(self.policy_hfov_deg) / 2) / math.tan(math.radians(self.source_hfov_deg) / 2)

    def crop_box(self, src_h: int, src_w: int) -> tuple[int, int, int, int]:
        """(x0, y0, x1, y1) of the centre crop for a source frame of this size."""
        keep_w = src_w * min(1.0, self.zoom)  # the wider source's central part that spans the policy's hfov
        keep_h = keep_w * self.height / self.width  # the policy's aspect ratio (square pixels)
        if keep_h > src_h:  # the source is too short for that: keep its full height, narrow the width
            keep_h = float(src_h)
            keep_w = keep_h * self.width / self.height
            spans = 2 * math.degrees(math.atan(keep_w / src_w * math.tan(math.radians(self.source_hfov_deg) / 2)))
            self.warning = (
                f"camera frames are {src_w}x{src_h}, wider than the policy's {self.width}:{self.height}: the centre "
                f"crop spans {spans:.1f} deg instead of {self.policy_hfov_deg:.1f} deg (objects look "
                f"{math.tan(math.radians(self.policy_hfov_deg) / 2) / math.tan(math.radians(spans) / 2):.2f}x larger than in training)"
            )
        w, h = max(1, round(keep_w)), max(1, round(keep_h))
        x0, y0 = (src_w - w) // 2, (src_h - h) // 2
        return x0, y0, x0 + w, y0 + h

    def __call__(self, rgb: np.ndarray) -> np.ndarray:
        import cv2

        if rgb.ndim != 3 or rgb.shape[2] != 3:
            raise RobotError(f"camera gave a frame of shape {rgb.shape}, expected (H, W, 3): check the camera source")
        h, w = rgb.shape[:2]
        if self._box_for != (h, w):
            self._box, self._box_for = self.crop_box(h, w), (h, w)
        x0, y0, x1, y1 = self._box
        crop = rgb[y0:y1, x0:x1]
        if crop.shape[:2] == (self.height, self.width):
            return np.ascontiguousarray(crop, dtype=np.uint8)
        shrink = crop.shape[1] > self.width
        out = cv2.resize(crop, (self.width, self.height), interpolation=cv2.INTER_AREA if shrink else cv2.INTER_LINEAR)
        return np.ascontiguousarray(out, dtype=np.uint8)


def frame_adapter(cfg, camera: Camera) -> FrameAdapter:
    return FrameAdapter(camera.hfov_deg, cfg.camera.hfov_deg, cfg.camera.width, cfg.camera.height)
