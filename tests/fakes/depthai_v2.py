"""A stand-in for the part of depthai 2.x the `oakd` camera uses, checked against depthai 2.30.0.0.

Mirrors (names and signatures from the wheel's `depthai/__init__.pyi` and `depthai/node.pyi`; behaviour
from depthai-core `src/pipeline/node/ColorCamera.cpp` and `src/device/DataQueue.cpp`):

- `Pipeline.create(dai.node.ColorCamera | dai.node.XLinkOut)`; `ColorCamera.preview.link(xout.input)`;
- `ColorCamera` setters record the properties; `getVideoSize()` is AUTO -> 1920x1080 at THE_1080_P (3840x2160
  at THE_4_K / THE_12_MP), as `ColorCamera::getVideoSize`; `getPreviewKeepAspectRatio()` defaults to True;
- `Device(pipeline)` raises RuntimeError("No available devices") with no device plugged in;
- `DataOutputQueue.get()` blocks for the next frame; once the device is gone (`unplug()`) it raises
  `XLinkReadError` (a RuntimeError subclass), whose message names the stream, as the real queue does;
- `ImgFrame.getCvFrame()` gives the BGR planar preview as an interleaved BGR (H, W, 3) uint8 array.
"""

from __future__ import annotations

import threading
import types


class XLinkError(RuntimeError):
    pass


class XLinkReadError(XLinkError):
    pass


class _SensorResolution:
    THE_1080_P = "THE_1080_P"
    THE_4_K = "THE_4_K"
    THE_12_MP = "THE_12_MP"


class _ColorOrder:
    BGR = "BGR"
    RGB = "RGB"


ColorCameraProperties = types.SimpleNamespace(SensorResolution=_SensorResolution, ColorOrder=_ColorOrder)


class _Output:
    def __init__(self, node, name):
        self.node, self.name, self.links = node, name, []

    def link(self, inp) -> None:
        self.links.append(inp)


class _Input:
    def __init__(self, node):
        self.node = node


class ColorCamera:
    def __init__(self):
        self.resolution = _SensorResolution.THE_1080_P
        self.preview_size = (300, 300)  # depthai's default preview size
        self.video_size = None  # AUTO
        self.keep_aspect = True
        self.interleaved = True
        self.color_order = _ColorOrder.BGR
        self.fps = 30.0
        self.preview = _Output(self, "preview")

    def setResolution(self, resolution):  # noqa: N802 (depthai's names)
        self.resolution = resolution

    def setPreviewSize(self, width, height):  # noqa: N802
        self.preview_size = (int(width), int(height))

    def getPreviewSize(self):  # noqa: N802
        return self.preview_size

    def setPreviewKeepAspectRatio(self, keep):  # noqa: N802
        self.keep_aspect = bool(keep)

    def getPreviewKeepAspectRatio(self):  # noqa: N802
        return self.keep_aspect

    def setVideoSize(self, width, height):  # noqa: N802
        self.video_size = (int(width), int(height))

    def getVideoSize(self):  # noqa: N802
        if self.video_size is not None:
            return self.video_size
        big = self.resolution in (_SensorResolution.THE_4_K, _SensorResolution.THE_12_MP)
        return (3840, 2160) if big else (1920, 1080)

    def setInterleaved(self, interleaved):  # noqa: N802
        self.interleaved = bool(interleaved)

    def setColorOrder(self, order):  # noqa: N802
        self.color_order = order

    def setFps(self, fps):  # noqa: N802
        self.fps = float(fps)


class XLinkOut:
    def __init__(self):
        self.stream_name = ""
        self.input = _Input(self)

    def setStreamName(self, name):  # noqa: N802
        self.stream_name = name


node = types.SimpleNamespace(ColorCamera=ColorCamera, XLinkOut=XLinkOut)


class Pipeline:
    def __init__(self):
        self.nodes = []

    def create(self, kind):
        n = kind()
        self.nodes.append(n)
        return n


class ImgFrame:
    def __init__(self, bgr):
        self._bgr = bgr

    def getCvFrame(self):  # noqa: N802
        return self._bgr


class DataOutputQueue:
    def __init__(self, device, name):
        self.device, self.name = device, name

    def get(self):
        oak = self.device.oak
        with oak.cond:
            oak.cond.wait_for(lambda: oak.frames or oak.gone)
            if oak.gone:
                raise XLinkReadError(
                    f"Communication exception - possible device error/misconfiguration. Original message "
                    f"'Couldn't read data from stream: '{self.name}' (X_LINK_ERROR)'"
                )
            return ImgFrame(oak.frames.pop(0))


class Device:
    """`Device(pipeline)`; the test plugs one in with `FakeOak.plug(frames)` first."""

    plugged: list[FakeOak] = []

    def __init__(self, pipeline):
        if not Device.plugged:
            raise RuntimeError("No available devices")
        self.oak = Device.plugged.pop(0)
        self.pipeline = pipeline
        self.closed = False
        cams = [n for n in pipeline.nodes if isinstance(n, ColorCamera)]
        self.preview_size = cams[0].preview_size if cams else None

    def getOutputQueue(self, name, maxSize=4, blocking=True):  # noqa: N802, N803
        self.queue_args = (name, maxSize, blocking)
        return DataOutputQueue(self, name)

    def close(self):
        self.closed = True


class FakeOak:
    """One OAK-D: `plug()` it before `Device(pipeline)`, `unplug()` it mid-stream."""

    def __init__(self, frames):
        self.cond = threading.Condition()
        self.frames = list(frames)
        self.gone = False

    def plug(self):
        Device.plugged.append(self)
        return self

    def unplug(self):
        with self.cond:
            self.gone = True
            self.cond.notify_all()


def module():
    """The fake as a `depthai` module object (monkeypatch it into sys.modules)."""
    import sys

    return sys.modules[__name__]
