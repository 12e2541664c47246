"""Config section for `pixnav drive`: which robot, which camera, and the safety limits.

`robot.backend` and `robot.camera` are discriminated unions keyed by `type`; the registries in
`pixnav_cli.robot` map each `type` to its backend class. Select them with `pixnav drive --robot ros2
--camera 0`, or in a config file:

    robot:
      backend: {type: ros2, url: "ws://192.168.186.2:9090", mode: cmd_vel}
      camera: {type: opencv, source: "0", hfov_deg: 69}
      safety: {max_steps: 100}
"""

from typing import Annotated, Literal

from pydantic import Field, model_validator

from pixnav_cli.config.sim import Section


class SimRobotConfig(Section):
    type: Literal["sim"] = Field("sim", description="A simulated robot in a procedural pybullet house")
    realtime: bool = Field(False, description="Pace actions like a real robot (one action per step_s seconds)")
    step_s: float = Field(0.5, gt=0.0, le=10.0, description="Seconds one action takes when realtime is on")
    start_x_m: float | None = Field(None, description="Start x, metres (null: a navigable start drawn from start_seed)")
    start_y_m: float | None = Field(None, description="Start y, metres (null: drawn from start_seed)")
    start_yaw_deg: float | None = Field(None, description="Start heading, degrees CCW from +x (null: drawn from start_seed)")
    start_seed: int = Field(0, ge=0, description="Seed for drawing the start pose when it is not given")


class Create3RobotConfig(Section):
    type: Literal["create3"] = Field("create3", description="iRobot Create 3 over Bluetooth (irobot-edu-sdk 0.6)")
    name: str | None = Field(None, description="Bluetooth name of the robot (null: the first Create 3 found)")
    address: str | None = Field(
        None, description="Bluetooth address of the robot (AA:BB:CC:DD:EE:FF): connect without scanning (null: scan by name)"
    )
    connect_timeout_s: float = Field(30.0, gt=0.0, le=600.0, description="Give up connecting after this many seconds")
    command_timeout_s: float = Field(
        15.0,
        gt=0.0,
        le=120.0,
        description="Seconds to wait for the SDK beyond its own move/turn timeout (3 s + |cm|/10, which is "
        "detected and ends the run) before giving up on a hung call",
    )
    min_battery_pct: float = Field(
        20.0, ge=0.0, le=100.0, description="Refuse to drive when the battery is below this charge, percent (0: skip the check)"
    )
    check_dock: bool = Field(True, description="Refuse to drive while the robot sits on its dock (its dock contacts are closed)")


class Ros2RobotConfig(Section):
    type: Literal["ros2"] = Field("ros2", description="Any ROS 2 robot through a rosbridge v2 websocket")
    url: str = Field("ws://localhost:9090", description="rosbridge websocket URL (ws://HOST:PORT)")
    mode: Literal["cmd_vel", "actions"] = Field(
        "cmd_vel",
        description="'cmd_vel': Twist commands closed on odometry, stoppable at any time (the default); 'actions': "
        "drive_distance/rotate_angle goals (Create 3), only with send_action_goals_in_new_thread: true",
    )
    send_action_goals_in_new_thread: bool = Field(
        False,
        description="Set true only when rosbridge was launched with send_action_goals_in_new_thread:=true: a stock "
        "server handles send_action_goal in its only message thread, so a cancel (Stop) waits until the goal ends; "
        "mode 'actions' is refused without it",
    )
    drive_distance_action: str = Field("/drive_distance", description="DriveDistance action name")
    drive_distance_type: str = Field("irobot_create_msgs/action/DriveDistance", description="DriveDistance action type")
    rotate_angle_action: str = Field("/rotate_angle", description="RotateAngle action name")
    rotate_angle_type: str = Field("irobot_create_msgs/action/RotateAngle", description="RotateAngle action type")
    cmd_vel_topic: str = Field("/cmd_vel", description="geometry_msgs/msg/Twist velocity topic")
    odom_topic: str = Field("/odom", description="nav_msgs/msg/Odometry topic (empty: no odometry, timed open-loop motion)")
    hazard_topic: str = Field(
        "/hazard_detection", description="irobot_create_msgs/msg/HazardDetectionVector topic (empty: no bump/cliff feedback)"
    )
    linear_speed_mps: float = Field(0.15, gt=0.0, le=1.0, description="Forward speed, metres per second")
    angular_speed_radps: float = Field(0.8, gt=0.0, le=3.0, description="Turning speed, radians per second")
    cmd_vel_rate_hz: float = Field(20.0, ge=1.0, le=100.0, description="Twist publish rate in cmd_vel mode, Hz")
    odom_stale_ms: float = Field(
        500.0, ge=50.0, le=10000.0, description="cmd_vel mode: no odometry for this many ms stops the robot and ends the run"
    )
    ping_interval_s: float = Field(0.25, gt=0.0, le=60.0, description="Websocket keepalive: ping rosbridge every this many seconds "
                                   "(with ping_timeout_s: a silent link is noticed within about 1 s)")
    ping_timeout_s: float = Field(
        0.5, gt=0.0, le=60.0, description="Websocket keepalive: no pong within this many seconds is a lost link (the run stops)"
    )
    connect_timeout_s: float = Field(5.0, gt=0.0, le=120.0, description="Give up connecting to rosbridge after this many seconds")
    action_timeout_s: float = Field(15.0, gt=0.0, le=120.0, description="Give up on one action goal after this many seconds")

    @model_validator(mode="after")
    def _actions_need_a_threaded_server(self) -> "Ros2RobotConfig":
        if self.mode == "actions" and not self.send_action_goals_in_new_thread:
            raise ValueError(
                "mode 'actions' cannot be stopped on a stock rosbridge (a cancel waits until the goal ends): launch it with "
                "send_action_goals_in_new_thread:=true and set robot.backend.send_action_goals_in_new_thread: true, "
                "or use mode 'cmd_vel'"
            )
        return self


RobotBackendConfig = Annotated[
    SimRobotConfig | Create3RobotConfig | Ros2RobotConfig, Field(discriminator="type")
]


class SimCameraConfig(Section):
    type: Literal["sim"] = Field("sim", description="The simulated robot's own render (sim robot only)")


class OpenCVCameraConfig(Section):
    type: Literal["opencv"] = Field("opencv", description="cv2.VideoCapture: device index, stream URL, or video file")
    source: str = Field("0", description="Device index ('0'), URL (rtsp://, http://) or video file path (replay)")
    hfov_deg: float | None = Field(None, ge=20.0, le=170.0, description="The camera's horizontal FOV, degrees (null: same as camera.hfov_deg)")
    warmup_frames: int = Field(0, ge=0, le=100, description="Frames read and dropped after opening (auto exposure settles)")


class OakDCameraConfig(Section):
    type: Literal["oakd"] = Field("oakd", description="Luxonis OAK-D colour camera through depthai")
    hfov_deg: float | None = Field(
        None, ge=20.0, le=170.0,
        description="Horizontal FOV of the delivered preview, degrees (null: computed from sensor_hfov_deg and the crop the "
        "depthai 2.x pipeline makes, 52.0 deg for the 640x480 preview of an OAK-D; set it to a calibrated value to override)",
    )
    sensor_hfov_deg: float = Field(
        69.0, ge=20.0, le=170.0,
        description="Horizontal FOV of the colour sensor's full 4056 px width (IMX378: 69 deg on the OAK-D), degrees",
    )
    preview_width: int = Field(640, ge=64, le=1920, description="Preview width requested from the device, pixels")
    preview_height: int = Field(480, ge=48, le=1080, description="Preview height requested from the device, pixels")
    fps: float = Field(15.0, gt=0.0, le=60.0, description="Colour camera frame rate, Hz")


class RosCameraConfig(Section):
    type: Literal["ros"] = Field("ros", description="A ROS 2 image topic through rosbridge (--camera ros:/TOPIC)")
    topic: str = Field("/camera/image_raw/compressed", description="sensor_msgs/msg/CompressedImage or Image topic")
    msg_type: Literal["auto", "sensor_msgs/msg/CompressedImage", "sensor_msgs/msg/Image"] = Field(
        "auto", description="The topic's type ('auto': asked from rosapi's /rosapi/topic_type)"
    )
    url: str | None = Field(None, description="rosbridge websocket URL (null: robot.backend.url of a ros2 robot)")
    hfov_deg: float | None = Field(None, ge=20.0, le=170.0, description="The camera's horizontal FOV, degrees (null: same as camera.hfov_deg)")
    throttle_rate_ms: int = Field(0, ge=0, le=10000, description="rosbridge sends at most one frame per this many ms (0: every frame)")
    connect_timeout_s: float = Field(5.0, gt=0.0, le=120.0, description="Give up connecting, or waiting for the first frame, after this many seconds")


CameraSourceConfig = Annotated[
    SimCameraConfig | OpenCVCameraConfig | OakDCameraConfig | RosCameraConfig, Field(discriminator="type")
]


class SafetyConfig(Section):
    max_steps: int = Field(200, ge=1, le=100000, description="Stop after this many actions (--max-steps)")
    max_duration_s: float = Field(600.0, gt=0.0, le=86400.0, description="Stop after this many seconds of driving")
    frame_stall_s: float = Field(3.0, gt=0.0, le=120.0, description="Stop when no new camera frame arrives for this many seconds")
    confirm: bool = Field(True, description="Ask before the first motion (--yes turns it off)")


class RobotConfig(Section):
    backend: RobotBackendConfig = Field(default_factory=SimRobotConfig, description="The robot (--robot sim|create3|ros2)")
    camera: CameraSourceConfig = Field(default_factory=SimCameraConfig, description="The camera source (--camera SOURCE)")
    safety: SafetyConfig = Field(default_factory=SafetyConfig, description="Limits and confirmations for driving")
