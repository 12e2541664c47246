import numpy as np
import pytest

from pixnav_cli.config import PixnavConfig, with_overrides
from pixnav_cli.errors import InputError
from pixnav_cli.robot.camera import (
    FrameAdapter,
    OpenCVCamera,
    camera_config_from_source,
    frame_adapter,
    make_camera,
)
from pixnav_cli.robot.safety import CameraEnded, FrameSource


def write_video(path, n=6, w=320, h=240):
    import cv2

    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (w, h))
    assert vw.isOpened()
    for i in range(n):
        frame = np.zeros((h, w, 3), np.uint8)
        frame[:, :, 2] = min(40 * i, 255)  # red channel (BGR) encodes the frame index
        frame[h // 2 - 10 : h // 2 + 10, w // 2 - 10 : w // 2 + 10, 1] = 255  # a green centre square
        vw.write(frame)
    vw.release()


def test_camera_source_parsing():
    assert camera_config_from_source("sim") == {"type": "sim"}
    assert camera_config_from_source("oakd") == {"type": "oakd"}
    assert camera_config_from_source("0") == {"type": "opencv", "source": "0"}
    assert camera_config_from_source("rtsp://cam/1") == {"type": "opencv", "source": "rtsp://cam/1"}


def test_replay_video_file_through_adapter(tmp_path):
    video = tmp_path / "run.avi"
    write_video(video)
    cfg = with_overrides(PixnavConfig(), **{"robot.camera": {"type": "opencv", "source": str(video), "hfov_deg": 100.0}})
    cam = make_camera(cfg)
    assert isinstance(cam, OpenCVCamera) and cam.is_file
    with cam:
        adapter = frame_adapter(cfg, cam)
        assert adapter.warning is None
        # 100 deg camera -> 79 deg policy: keep tan(39.5)/tan(50) = 0.692 of the width, then 4:3
        assert adapter.crop_box(240, 320) == (49, 37, 270, 203)
        frames = FrameSource(cam, adapter, stall_s=5.0)
        got = []
        with pytest.raises(CameraEnded, match="after 6 frames"):
            while True:
                got.append(frames.read())
        frames.close()
    assert len(got) == 6
    assert all(f.shape == (120, 160, 3) and f.dtype == np.uint8 for f in got)
    reds = [int(np.median(f[5:20, 5:20, 0])) for f in got]  # RGB now: red first
    assert reds == sorted(reds) and reds[-1] - reds[0] > 150
    # the centre square (20 px of 221 cropped -> about 14.5 px of 160) stays centred and green
    centre = got[0][55:65, 75:85]
    assert centre[..., 1].mean() > 200 and centre[..., 0].mean() < 60


def test_narrower_camera_warns_with_numbers():
    a = FrameAdapter(60.0, 79.0, 160, 120)
    assert "60.0 deg" in a.warning and "79.0 deg" in a.warning and "1.43x" in a.warning
    assert a.crop_box(480, 640) == (0, 0, 640, 480)
    assert a(np.zeros((480, 640, 3), np.uint8)).shape == (120, 160, 3)
    # a 16:9 camera with the policy's hfov is cropped to 4:3 (it then spans less than 79 deg: no widening)
    b = FrameAdapter(79.0, 79.0, 160, 120)
    assert b.crop_box(720, 1280) == (160, 0, 1120, 720)


def test_missing_video_file_names_the_flag(tmp_path):
    cfg = with_overrides(PixnavConfig(), **{"robot.camera": {"type": "opencv", "source": str(tmp_path / "nope.mp4")}})
    with pytest.raises(InputError, match="--camera"):
        make_camera(cfg)


def test_wide_aspect_camera_warns_about_the_narrower_view():
    b = FrameAdapter(79.0, 79.0, 160, 120)
    b(np.zeros((720, 1280, 3), np.uint8))
    assert "1280x720" in b.warning and "instead of 79.0 deg" in b.warning


def _fake_depthai_v2(frames):
    """A stand-in for the depthai 2.x API surface the oakd backend uses."""
    import types

    calls = []

    class Node:
        def __init__(self, kind):
            self.kind, self.input, self.preview = kind, object(), types.SimpleNamespace(link=lambda inp: calls.append("link"))

        def __getattr__(self, name):  # setPreviewSize, setInterleaved, setColorOrder, setFps, setStreamName
            return lambda *a: calls.append((name, *a))

    class Pipeline:
        def create(self, kind):
            return Node(kind)

    class Frame:
        def __init__(self, bgr):
            self.bgr = bgr

        def getCvFrame(self):  # noqa: N802 (depthai's name)
            return self.bgr

    class Queue:
        def get(self):
            return Frame(frames.pop(0))

    class Device:
        def __init__(self, pipeline):
            calls.append("device")

        def getOutputQueue(self, name, maxSize, blocking):  # noqa: N802, N803
            calls.append(("queue", name, maxSize, blocking))
            return Queue()

        def close(self):
            calls.append("close")

    node = types.SimpleNamespace(ColorCamera="ColorCamera", XLinkOut="XLinkOut")
    order = types.SimpleNamespace(BGR="BGR")
    dai = types.SimpleNamespace(Pipeline=Pipeline, node=node, Device=Device,
                                ColorCameraProperties=types.SimpleNamespace(ColorOrder=order))
    return dai, calls


def test_oakd_backend_builds_a_preview_pipeline(monkeypatch):
    import sys

    bgr = np.zeros((480, 640, 3), np.uint8)
    bgr[..., 0] = 255  # blue in BGR
    dai, calls = _fake_depthai_v2([bgr])
    monkeypatch.setitem(sys.modules, "depthai", dai)
    cfg = with_overrides(PixnavConfig(), **{"robot.camera": {"type": "oakd"}})
    with make_camera(cfg) as cam:
        rgb = cam.read()
        assert frame_adapter(cfg, cam).warning is not None  # 69 deg OAK-D < the policy's 79 deg
    assert rgb.shape == (480, 640, 3) and rgb[0, 0].tolist() == [0, 0, 255]  # converted to RGB
    assert ("setPreviewSize", 640, 480) in calls and ("setFps", 15.0) in calls and ("queue", "rgb", 1, False) in calls
    assert calls[-1] == "close"
