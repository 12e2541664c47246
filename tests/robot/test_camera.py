import numpy as np
import pytest

from pixnav_cli.config import PixnavConfig, with_overrides
from pixnav_cli.errors import InputError, RobotError
from pixnav_cli.robot.camera import (
    IMX378_1080P_WINDOW_PX,
    IMX378_WIDTH_PX,
    FrameAdapter,
    OpenCVCamera,
    camera_config_from_source,
    frame_adapter,
    make_camera,
    preview_hfov_deg,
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


@pytest.fixture
def dai(monkeypatch):
    import sys

    from tests.fakes import depthai_v2

    depthai_v2.Device.plugged.clear()
    monkeypatch.setitem(sys.modules, "depthai", depthai_v2)
    yield depthai_v2
    depthai_v2.Device.plugged.clear()


def test_preview_hfov_formula():
    # full sensor width, no crop: the sensor's own FOV
    assert preview_hfov_deg(69.0, 1.0, (4056, 3040), (4056, 3040), True) == pytest.approx(69.0)
    # OAK-D 1080p (the 3840 px 4K window of 4056) -> 640x480 keeps 1440 of 1920 px: 52.0 deg
    frac = IMX378_1080P_WINDOW_PX / IMX378_WIDTH_PX
    assert preview_hfov_deg(69.0, frac, (1920, 1080), (640, 480), True) == pytest.approx(52.03, abs=0.01)
    assert preview_hfov_deg(69.0, frac, (1920, 1080), (640, 360), True) == pytest.approx(66.10, abs=0.01)  # 16:9: no crop
    assert preview_hfov_deg(69.0, frac, (1920, 1080), (640, 480), False) == pytest.approx(66.10, abs=0.01)  # stretched


def test_oakd_backend_builds_a_preview_pipeline_and_reports_the_delivered_fov(dai):
    bgr = np.zeros((480, 640, 3), np.uint8)
    bgr[..., 0] = 255  # blue in BGR
    oak = dai.FakeOak([bgr]).plug()
    cfg = with_overrides(PixnavConfig(), **{"robot.camera": {"type": "oakd"}})
    with make_camera(cfg) as cam:
        rgb = cam.read()
        device = cam._device
        assert cam.hfov_deg == pytest.approx(52.03, abs=0.01)  # not the sensor's 69 deg
        adapter = frame_adapter(cfg, cam)
        assert "52.0 deg is narrower than the policy's 79.0 deg" in adapter.warning
    assert rgb.shape == (480, 640, 3) and rgb[0, 0].tolist() == [0, 0, 255]  # converted to RGB
    camnode = next(n for n in device.pipeline.nodes if isinstance(n, dai.ColorCamera))
    assert camnode.preview_size == (640, 480) and camnode.fps == 15.0 and camnode.keep_aspect
    assert camnode.resolution == dai.ColorCameraProperties.SensorResolution.THE_1080_P and not camnode.interleaved
    xout = next(n for n in device.pipeline.nodes if isinstance(n, dai.XLinkOut))
    assert camnode.preview.links == [xout.input] and xout.stream_name == "rgb"
    assert device.queue_args == ("rgb", 1, False) and device.closed and oak.frames == []
    # a calibrated value in the config wins
    cfg = with_overrides(PixnavConfig(), **{"robot.camera": {"type": "oakd", "hfov_deg": 55.5}})
    dai.FakeOak([bgr]).plug()
    with make_camera(cfg) as cam:
        assert cam.hfov_deg == 55.5


def test_unplugged_oakd_is_camera_lost_and_stops_the_robot(dai):
    """The device goes away mid-run: depthai's queue raises XLinkReadError; the run ends camera_lost (not a
    generic error), with a message naming the cable, and the robot gets Stop."""
    from pixnav_cli.actions import Action
    from pixnav_cli.policy.baselines import ScriptedPolicy
    from pixnav_cli.robot.drive import drive
    from tests.robot.fake_robot import FakeRobot

    frames = [np.zeros((480, 640, 3), np.uint8) for _ in range(3)]
    oak = dai.FakeOak(frames).plug()
    cfg = with_overrides(PixnavConfig(), **{"robot.camera": {"type": "oakd"}})

    class UnplugAfter3(FakeRobot):
        def act(self, action):
            res = super().act(action)
            if self.calls.count("MOVE_AHEAD") == 3:
                oak.unplug()
            return res

    robot = UnplugAfter3()
    with robot, make_camera(cfg) as cam:
        src = FrameSource(cam, frame_adapter(cfg, cam), stall_s=5.0)
        result = drive(robot, src, ScriptedPolicy([Action.MOVE_AHEAD] * 10), (80.0, 60.0), cfg.robot.safety)
        src.close()
    assert result.reason == "camera_lost" and not result.ok
    assert "lost the OAK-D after 3 frames" in result.message and "X_LINK_ERROR" in result.message and "USB cable" in result.message
    assert robot.calls.count("MOVE_AHEAD") == 3 and "stop" in robot.calls[robot.calls.index("MOVE_AHEAD") + 3:]


def test_no_oakd_plugged_in_names_the_fix(dai):
    cfg = with_overrides(PixnavConfig(), **{"robot.camera": {"type": "oakd"}})
    with pytest.raises(RobotError, match=r"cannot start the OAK-D \(No available devices\): check the USB cable"):
        make_camera(cfg).open()
