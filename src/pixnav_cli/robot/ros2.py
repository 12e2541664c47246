"""Any ROS 2 robot through rosbridge: Create 3 natively, or anything that takes `cmd_vel` and gives `/odom`.

Two modes (`robot.backend.mode`):
- `actions`: each PixNav action is one goal to the Create 3's `drive_distance` / `rotate_angle` action
  servers; the robot's own controller closes the loop and aborts the goal on a bump or cliff.
- `cmd_vel`: each action publishes `geometry_msgs/msg/Twist` at `cmd_vel_rate_hz` until odometry says the
  step length or turn angle is covered (or, with no odometry, for the nominal duration).

Hazards come from `irobot_create_msgs/msg/HazardDetectionVector`: a cliff or wheel drop stops any motion
at once, a bump or stall stops a MoveAhead (not a turn, which may be what frees a pressed bumper). `stop()` cancels the goal in flight and publishes a zero Twist.
"""

from __future__ import annotations

import math
import threading
import time

from pixnav_cli.actions import Action
from pixnav_cli.errors import RobotError
from pixnav_cli.robot.base import BASE_ACTIONS, ActResult, Capabilities, Odometry, Robot, register_robot
from pixnav_cli.robot.rosbridge import (
    STATUS_ABORTED,
    STATUS_CANCELED,
    STATUS_SUCCEEDED,
    Pending,
    RosbridgeClient,
)

TWIST = "geometry_msgs/msg/Twist"
ODOMETRY = "nav_msgs/msg/Odometry"
HAZARDS = "irobot_create_msgs/msg/HazardDetectionVector"
#: irobot_create_msgs/msg/HazardDetection types that stop the robot (BACKUP_LIMIT=0 and OBJECT_PROXIMITY=5 do not)
STOPPING_HAZARDS = {1: "bump", 2: "cliff", 3: "stall", 4: "wheel_drop"}


def twist(linear_x: float = 0.0, angular_z: float = 0.0) -> dict:
    return {"linear": {"x": linear_x, "y": 0.0, "z": 0.0}, "angular": {"x": 0.0, "y": 0.0, "z": angular_z}}


def yaw_of(q: dict) -> float:
    """Yaw (rad) of a geometry_msgs/Quaternion."""
    x, y, z, w = (float(q.get(k, 0.0)) for k in ("x", "y", "z", "w"))
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


@register_robot("ros2")
class Ros2Robot(Robot):
    def __init__(self, cfg, backend_cfg, client: RosbridgeClient | None = None) -> None:
        self.cfg = cfg
        self.bcfg = backend_cfg
        self.client = client or RosbridgeClient(backend_cfg.url, backend_cfg.connect_timeout_s)
        self._lock = threading.Lock()
        self._odom_raw: tuple[float, float, float] | None = None  # x, y, yaw in the odom frame
        self._odom_origin: tuple[float, float, float] | None = None
        self._odom_event = threading.Event()
        self._hazard: str | None = None
        self._hazard_event = threading.Event()
        self._goal: tuple[str, Pending] | None = None
        self._action: Action | None = None  # the motion in progress
        self._connected = False

    @property
    def capabilities(self) -> Capabilities:
        return Capabilities(actions=BASE_ACTIONS, odometry=bool(self.bcfg.odom_topic), camera=False)

    # -- lifecycle ---------------------------------------------------------------------------------
    def connect(self) -> None:
        b = self.bcfg
        self.client.connect()
        self._connected = True
        self.client.advertise(b.cmd_vel_topic, TWIST)
        if b.odom_topic:
            self.client.subscribe(b.odom_topic, ODOMETRY, self._on_odom)
        if b.hazard_topic:
            self.client.subscribe(b.hazard_topic, HAZARDS, self._on_hazards)
        if b.odom_topic and not self._odom_event.wait(b.connect_timeout_s):
            self.disconnect()
            raise RobotError(
                f"no odometry on {b.odom_topic} within {b.connect_timeout_s:g} s: check `ros2 topic echo {b.odom_topic}`, "
                "or set --set robot.backend.odom_topic='' to drive without odometry"
            )

    def disconnect(self) -> None:
        if not self._connected:
            return
        self._connected = False
        try:
            self.client.unadvertise(self.bcfg.cmd_vel_topic)
        except RobotError:
            pass
        self.client.close()

    # -- feedback ----------------------------------------------------------------------------------
    def _on_odom(self, msg: dict) -> None:
        pose = msg.get("pose", {}).get("pose", {})
        p, q = pose.get("position", {}), pose.get("orientation", {"w": 1.0})
        raw = (float(p.get("x", 0.0)), float(p.get("y", 0.0)), yaw_of(q))
        with self._lock:
            self._odom_raw = raw
            if self._odom_origin is None:
                self._odom_origin = raw
        self._odom_event.set()

    def _on_hazards(self, msg: dict) -> None:
        for det in msg.get("detections", []) or []:
            kind = STOPPING_HAZARDS.get(int(det.get("type", -1)))
            if kind in ("bump", "stall") and self._action != Action.MOVE_AHEAD:
                continue  # a bumper still pressed against a wall must not stop the turn that frees it
            if kind is not None:
                self._hazard = kind
                self._hazard_event.set()
                self.stop()
                return

    def odometry(self) -> Odometry | None:
        with self._lock:
            raw, origin = self._odom_raw, self._odom_origin
        if raw is None or origin is None:
            return None
        dx, dy = raw[0] - origin[0], raw[1] - origin[1]
        c, s = math.cos(-origin[2]), math.sin(-origin[2])
        return (c * dx - s * dy, s * dx + c * dy, wrap(raw[2] - origin[2]), 0.0)

    # -- actions -----------------------------------------------------------------------------------
    def act(self, action: Action) -> ActResult:
        action = Action(action)
        if (done := self._stop_or_refuse(action, "this ROS 2 robot")) is not None:
            return done
        if self.client.closed.is_set():
            raise RobotError(f"lost rosbridge at {self.bcfg.url} ({self.client.close_reason}): check the network, then rerun")
        self._hazard = None
        self._hazard_event.clear()
        self._action = action
        try:
            info = self._act_with_goal(action) if self.bcfg.mode == "actions" else self._act_with_cmd_vel(action)
        finally:
            self._action = None
        hazard = self._hazard or info.pop("hazard", None)
        return ActResult(action, bumped=hazard is not None, hazard=hazard, pose=self.odometry(), info=info)

    def _act_with_goal(self, action: Action) -> dict:
        b, a = self.bcfg, self.cfg.actions
        if action == Action.MOVE_AHEAD:
            name, type_ = b.drive_distance_action, b.drive_distance_type
            args = {"distance": a.forward_m, "max_translation_speed": b.linear_speed_mps}
        else:
            sign = 1.0 if action == Action.TURN_LEFT else -1.0
            name, type_ = b.rotate_angle_action, b.rotate_angle_type
            args = {"angle": sign * math.radians(a.turn_deg), "max_rotation_speed": b.angular_speed_radps}
        pending = self.client.send_action_goal(name, type_, args)
        self._goal = (name, pending)
        try:
            reply = pending.wait(b.action_timeout_s)
        finally:
            self._goal = None
            self.client.forget(pending)
        if reply is None:
            self.stop_goal(name, pending)
            raise RobotError(self.client._no_answer(f"action {name}", b.action_timeout_s))
        status = int(reply.get("status", -1))
        if not reply.get("result", False) and status not in (STATUS_ABORTED, STATUS_CANCELED):
            raise RobotError(
                f"rosbridge could not run action {name} ({reply.get('values')}): check `ros2 action list` shows it, "
                "or use --set robot.backend.mode=cmd_vel"
            )
        info = {"status": status, "feedback_messages": len(pending.feedback)}
        if status == STATUS_ABORTED:
            info["hazard"] = "aborted"  # the Create 3 aborts drive goals on a hazard (safety override)
        elif status != STATUS_SUCCEEDED and self._hazard is None:
            info["hazard"] = "canceled"
        return info

    def _act_with_cmd_vel(self, action: Action) -> dict:
        b, a = self.bcfg, self.cfg.actions
        if action == Action.MOVE_AHEAD:
            cmd, target, nominal_s = twist(b.linear_speed_mps, 0.0), a.forward_m, a.forward_m / b.linear_speed_mps
        else:
            sign = 1.0 if action == Action.TURN_LEFT else -1.0
            turn = math.radians(a.turn_deg)
            cmd, target, nominal_s = twist(0.0, sign * b.angular_speed_radps), turn, turn / b.angular_speed_radps
        start = self.odometry()
        use_odom = start is not None
        deadline = time.monotonic() + (2.0 * nominal_s + 1.0 if use_odom else nominal_s)
        period = 1.0 / b.cmd_vel_rate_hz
        covered = 0.0
        try:
            while time.monotonic() < deadline:
                if use_odom:
                    now = self.odometry()
                    covered = math.hypot(now[0] - start[0], now[1] - start[1]) if action == Action.MOVE_AHEAD else abs(wrap(now[2] - start[2]))
                    if covered >= target:
                        break
                self.client.publish(b.cmd_vel_topic, cmd)
                if self._hazard_event.wait(period):
                    break
        finally:
            self.client.publish(b.cmd_vel_topic, twist())
        info: dict = {"covered": covered if use_odom else None}
        if use_odom and covered < target * 0.5 and self._hazard is None:
            info["hazard"] = "stall"  # commanded but barely moved: blocked
        return info

    def stop_goal(self, name: str, pending: Pending) -> None:
        try:
            self.client.cancel_action_goal(name, pending.id)
        except RobotError:
            pass

    def stop(self) -> None:
        if not self._connected:
            return
        goal = self._goal
        try:
            if goal is not None:
                self.client.cancel_action_goal(*(goal[0], goal[1].id))
            self.client.publish(self.bcfg.cmd_vel_topic, twist())
        except Exception:  # never raise from stop
            pass
