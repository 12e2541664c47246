"""Any ROS 2 robot through rosbridge: anything that takes `cmd_vel` and gives `/odom`, the Create 3 included.

Two modes (`robot.backend.mode`):
- `cmd_vel` (the default): each action publishes `geometry_msgs/msg/Twist` at `cmd_vel_rate_hz` until odometry
  says the step length or turn angle is covered (or, with no odometry, for the nominal duration). Every
  message is a `publish`, which a rosbridge server handles at once, so a Stop always gets through.
- `actions` (opt-in): each action is one goal to the Create 3's `drive_distance` / `rotate_angle` action
  servers. A stock rosbridge server runs `send_action_goal` in the client's only message thread until the
  goal ends (rosbridge_library/capabilities/send_action_goal.py; rosbridge_server/websocket_handler.py
  `IncomingQueue`; rosbridge_suite issue #909), so a cancel or a zero Twist sent meanwhile waits for the goal
  to finish. This mode is refused unless the config says the server runs with
  `send_action_goals_in_new_thread:=true`, and refused too when rosapi reports the server setting false.

Before the first motion `connect()` asks rosapi (`/rosapi/topics_and_raw_types`, `/rosapi/subscribers`,
`/rosapi/action_servers`, `/rosapi/get_param`) whether what pixnav needs is there, because rosbridge ignores a
subscription it cannot serve without a word on the wire. Hazards come from
`irobot_create_msgs/msg/HazardDetectionVector`: a cliff or wheel drop stops any motion at once, a bump or
stall stops a MoveAhead (not a turn, which may be what frees a pressed bumper). `stop()` cancels the goal in
flight and publishes a zero Twist; it returns whether both were written.
"""

from __future__ import annotations

import math
import threading
import time

from pixnav_cli.actions import Action
from pixnav_cli.errors import RobotError
from pixnav_cli.robot.base import BASE_ACTIONS, ActResult, Capabilities, Odometry, Robot, register_robot
from pixnav_cli.robot.rosbridge import (
    LAUNCH,
    STATUS_ABORTED,
    STATUS_CANCELED,
    STATUS_SUCCEEDED,
    Pending,
    RosbridgeClient,
    cancel_op,
    publish_op,
)

TWIST = "geometry_msgs/msg/Twist"
ODOMETRY = "nav_msgs/msg/Odometry"
HAZARDS = "irobot_create_msgs/msg/HazardDetectionVector"
#: irobot_create_msgs/msg/HazardDetection types that stop the robot (BACKUP_LIMIT=0 and OBJECT_PROXIMITY=5 do not)
STOPPING_HAZARDS = {1: "bump", 2: "cliff", 3: "stall", 4: "wheel_drop"}
#: the node rosbridge_websocket_launch.xml starts; rosapi reads its parameters as "<node>:<name>"
ROSBRIDGE_NODE = "/rosbridge_websocket"
STOP_WRITE_TIMEOUT_S = 0.5
CANCEL_RESEND_S = 0.25


def twist(linear_x: float = 0.0, angular_z: float = 0.0) -> dict:
    return {"linear": {"x": linear_x, "y": 0.0, "z": 0.0}, "angular": {"x": 0.0, "y": 0.0, "z": angular_z}}


def yaw_of(q: dict) -> float:
    """Yaw (rad) of a geometry_msgs/Quaternion."""
    x, y, z, w = (float(q.get(k, 0.0)) for k in ("x", "y", "z", "w"))
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


# -- the pre-flight check over rosapi ----------------------------------------------------------------
def _rosapi(client: RosbridgeClient, service: str, args: dict | None = None, timeout_s: float = 5.0) -> dict:
    try:
        return client.call_service(service, args or {}, timeout_s=timeout_s)
    except RobotError as exc:
        if client.closed.is_set():
            raise
        raise RobotError(
            f"cannot check the robot's topics: {service} did not answer ({exc}); start rosbridge with `{LAUNCH}`, "
            "which starts rosapi too"
        ) from None


def required_topics(bcfg) -> list[tuple[str, str, str]]:
    """(topic, type, config field) pixnav needs on the robot; empty odom/hazard topics are not needed."""
    needs = [(bcfg.cmd_vel_topic, TWIST, "cmd_vel_topic")]
    if bcfg.odom_topic:
        needs.append((bcfg.odom_topic, ODOMETRY, "odom_topic"))
    if bcfg.hazard_topic:
        needs.append((bcfg.hazard_topic, HAZARDS, "hazard_topic"))
    return needs


def _topic_problem(topic: str, want: str, field: str, graph: dict[str, tuple[str, str]]) -> str | None:
    optional = field != "cmd_vel_topic"
    off = f", or set robot.backend.{field}='' to drive without it" if optional else ""
    if topic not in graph:
        return f"no topic {topic} ({want}) on the robot: check `ros2 topic list` and set robot.backend.{field}{off}"
    have, definition = graph[topic]
    if have != want:
        return f"{topic} is {have} on the robot, pixnav needs {want}: set robot.backend.{field} to a {want} topic{off}"
    if definition.startswith("# failed"):  # rosapi objectutils.get_typedef_full_text could not load the type
        package = want.split("/")[0]
        return (
            f"rosbridge's machine cannot load {want}, so it would silently ignore {topic}: install "
            f"ros-$ROS_DISTRO-{package.replace('_', '-')} there and relaunch rosbridge{off}"
        )
    return None


def check_robot_graph(client: RosbridgeClient, bcfg) -> None:
    """Refuse to drive blind: every topic pixnav needs exists with its type, something listens to cmd_vel,
    and in actions mode the action servers exist and rosbridge sends goals in their own threads."""
    v = _rosapi(client, "/rosapi/topics_and_raw_types")
    topics, types = v.get("topics") or [], v.get("types") or []
    texts = v.get("typedefs_full_text") or [""] * len(topics)
    graph = {t: (ty, tx) for t, ty, tx in zip(topics, types, texts, strict=False)}
    for topic, want, field in required_topics(bcfg):
        if (problem := _topic_problem(topic, want, field, graph)) is not None:
            raise RobotError(problem)
    subscribers = _rosapi(client, "/rosapi/subscribers", {"topic": bcfg.cmd_vel_topic}).get("subscribers") or []
    if not subscribers:
        raise RobotError(
            f"nothing on the robot subscribes to {bcfg.cmd_vel_topic}, so no motion command would reach a motor: start "
            f"the robot's driver (`ros2 topic info {bcfg.cmd_vel_topic}`) or set robot.backend.cmd_vel_topic"
        )
    if bcfg.mode == "actions":
        _check_action_mode(client, bcfg)


def _check_action_mode(client: RosbridgeClient, bcfg) -> None:
    servers = set(_rosapi(client, "/rosapi/action_servers").get("action_servers") or [])
    for name, field in ((bcfg.drive_distance_action, "drive_distance_action"), (bcfg.rotate_angle_action, "rotate_angle_action")):
        if name not in servers:
            raise RobotError(f"no action server {name} on the robot: check `ros2 action list` and set robot.backend.{field}, or use mode cmd_vel")
    try:
        value = client.call_service(
            "/rosapi/get_param", {"name": f"{ROSBRIDGE_NODE}:send_action_goals_in_new_thread", "default_value": ""}
        ).get("value")
    except RobotError:
        return  # rosapi could not read it (params_glob, another node name): the config's word stands
    if str(value).strip().lower() == "false":
        raise RobotError(
            f"rosbridge at {bcfg.url} runs with send_action_goals_in_new_thread false, so a Stop would wait until a goal "
            f"ends: relaunch it with `{LAUNCH} send_action_goals_in_new_thread:=true`, or use mode cmd_vel"
        )


@register_robot("ros2")
class Ros2Robot(Robot):
    def __init__(self, cfg, backend_cfg, client: RosbridgeClient | None = None) -> None:
        self.cfg = cfg
        self.bcfg = b = backend_cfg
        self.client = client or RosbridgeClient(b.url, b.connect_timeout_s, b.ping_interval_s, b.ping_timeout_s)
        self._lock = threading.Lock()
        self._odom_raw: tuple[float, float, float] | None = None  # x, y, yaw in the odom frame
        self._odom_origin: tuple[float, float, float] | None = None
        self._odom_at = 0.0  # time.monotonic() of the last odometry message
        self._odom_event = threading.Event()
        self._hazard: str | None = None
        self._hazard_event = threading.Event()
        self._stop_requested = threading.Event()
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
        try:
            check_robot_graph(self.client, b)  # before we advertise or subscribe: those add topics of our own
            self.client.advertise(b.cmd_vel_topic, TWIST)
            if b.odom_topic:
                self.client.subscribe(b.odom_topic, ODOMETRY, self._on_odom)
            if b.hazard_topic:
                self.client.subscribe(b.hazard_topic, HAZARDS, self._on_hazards)
            if b.odom_topic and not self._odom_event.wait(b.connect_timeout_s):
                raise RobotError(
                    f"no odometry on {b.odom_topic} within {b.connect_timeout_s:g} s: check `ros2 topic echo {b.odom_topic}`, "
                    "or set --set robot.backend.odom_topic='' to drive without odometry"
                )
        except BaseException:
            self.disconnect()
            raise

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
            self._odom_at = time.monotonic()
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

    def _check_link(self) -> None:
        """Raise (after a best-effort stop) when the link is down or, with odometry, odometry went stale."""
        b = self.bcfg
        if self.client.closed.is_set():
            raise RobotError(f"lost rosbridge at {b.url} ({self.client.close_reason}): check the network, then rerun")
        if b.odom_topic:
            age_ms = (time.monotonic() - self._odom_at) * 1000.0
            if age_ms > b.odom_stale_ms:
                self.stop()
                raise RobotError(
                    f"no odometry on {b.odom_topic} for {age_ms:.0f} ms (robot.backend.odom_stale_ms={b.odom_stale_ms:g}): "
                    "stopped; check the robot and the network, then rerun"
                )

    # -- actions -----------------------------------------------------------------------------------
    def act(self, action: Action) -> ActResult:
        action = Action(action)
        if (done := self._stop_or_refuse(action, "this ROS 2 robot")) is not None:
            return done
        self._check_link()
        self._hazard = None
        self._hazard_event.clear()
        self._stop_requested.clear()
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
            reply = self._wait_goal(name, pending)
            if reply is None:
                self.stop()  # while self._goal is set: the stop cancels the goal, not only a zero Twist
        finally:
            self._goal = None
            self.client.forget(pending)
        if reply is None:
            self._check_link()
            raise RobotError(self.client.no_answer(f"action {name}", b.action_timeout_s))
        status = int(reply.get("status", -1))
        if not reply.get("result", False):
            raise RobotError(
                f"rosbridge could not run action {name} ({reply.get('values')}): check `ros2 action list` shows it, "
                "or use --set robot.backend.mode=cmd_vel"
            )
        info = {"status": status, "feedback_messages": len(pending.feedback)}
        if status == STATUS_ABORTED:
            info["hazard"] = "aborted"  # the Create 3 aborts drive goals on a hazard (safety override)
        elif status == STATUS_CANCELED and self._stop_requested.is_set() and self._hazard is None:
            info["stopped"] = True  # our own stop() canceled it (the e-stop key, a signal): not a collision
        elif status != STATUS_SUCCEEDED and self._hazard is None:
            info["hazard"] = "canceled" if status == STATUS_CANCELED else f"status_{status}"
        return info

    def _wait_goal(self, name: str, pending: Pending) -> dict | None:
        """The goal's action_result, or None (timeout, lost link). After a Stop the cancel is sent again every
        CANCEL_RESEND_S: rosbridge drops a cancel that arrives before the action server accepted the goal
        (rosbridge_library/internal/actions.py, `SendGoal.cancel_goal` returns without a goal handle)."""
        deadline = time.monotonic() + self.bcfg.action_timeout_s
        while time.monotonic() < deadline and not self.client.closed.is_set():
            if (reply := pending.wait(CANCEL_RESEND_S)) is not None:
                return reply
            if self._stop_requested.is_set():
                self.client.send_and_confirm([cancel_op(name, pending.id)], STOP_WRITE_TIMEOUT_S)
        return pending.reply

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
            while time.monotonic() < deadline and not self._stop_requested.is_set():
                self._check_link()
                if use_odom:
                    now = self.odometry()
                    covered = math.hypot(now[0] - start[0], now[1] - start[1]) if action == Action.MOVE_AHEAD else abs(wrap(now[2] - start[2]))
                    if covered >= target:
                        break
                self.client.publish(b.cmd_vel_topic, cmd)
                if self._hazard_event.wait(period):
                    break
        finally:
            self.client.send_and_confirm([publish_op(b.cmd_vel_topic, twist())], STOP_WRITE_TIMEOUT_S)
        info: dict = {"covered": covered if use_odom else None}
        if self._stop_requested.is_set() and self._hazard is None:
            info["stopped"] = True  # stop() from another thread (the e-stop key, a signal) ended the motion
        elif use_odom and covered < target * 0.5 and self._hazard is None:
            info["hazard"] = "stall"  # commanded but barely moved: blocked
        return info

    def stop(self) -> bool:
        """Cancel the goal in flight (actions mode) and publish a zero Twist. True when both were written to
        the websocket, False when the link is gone; never raises."""
        self._stop_requested.set()
        if not self._connected:
            return False
        try:
            goal = self._goal
            messages = [cancel_op(goal[0], goal[1].id)] if goal is not None else []
            messages.append(publish_op(self.bcfg.cmd_vel_topic, twist()))
            return self.client.send_and_confirm(messages, STOP_WRITE_TIMEOUT_S)
        except Exception:  # never raise from stop
            return False
