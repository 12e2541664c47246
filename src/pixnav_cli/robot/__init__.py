"""Robots and cameras behind small interfaces, and the drive loop that runs a policy on them.

Importing this package registers the built-in backends (their SDKs are imported only when used).
"""

from pixnav_cli.robot import create3 as _create3  # noqa: F401
from pixnav_cli.robot import ros2 as _ros2  # noqa: F401
from pixnav_cli.robot import ros_camera as _ros_camera  # noqa: F401  (registers the 'ros' camera)
from pixnav_cli.robot import sim as _sim  # noqa: F401
from pixnav_cli.robot.base import ActResult, Capabilities, Robot, make_robot, register_robot
from pixnav_cli.robot.camera import Camera, FrameAdapter, make_camera, register_camera
from pixnav_cli.robot.drive import DriveResult, StepInfo, drive
from pixnav_cli.robot.session import run_drive

__all__ = [
    "ActResult",
    "Capabilities",
    "Robot",
    "make_robot",
    "register_robot",
    "Camera",
    "FrameAdapter",
    "make_camera",
    "register_camera",
    "DriveResult",
    "StepInfo",
    "drive",
    "run_drive",
]
