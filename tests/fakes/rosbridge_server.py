"""A loopback rosbridge v2 server (JSON over a websocket on 127.0.0.1) with a tiny simulated Create 3.

It mirrors rosbridge_suite 2.1.0 (github.com/RobotWebTools/rosbridge_suite, ROS 2 branch, read at c1bfc2f)
where pixnav's tests depend on it:

- one thread handles a client's messages in order (rosbridge_server/websocket_handler.py `IncomingQueue`);
  `send_action_goal` runs in that thread until the goal ends unless `send_action_goals_in_new_thread`
  (capabilities/send_action_goal.py `SendActionGoal.__init__`), so a cancel or a publish sent meanwhile
  waits; `cancel_action_goal` always runs in a new thread, and is dropped when the goal has no handle yet
  (internal/actions.py `SendGoal.cancel_goal`); a goal to an action server that does not exist never gets
  an answer (`SendGoal.send_goal` waits for a result forever after `wait_for_server` times out);
- no `status` op is ever sent: `Protocol.log` (protocol.py) writes to the server's log only. Errors go to
  `self.log`; an unknown op, a subscribe to a type whose package is not installed, or a type that conflicts
  with the topic's type (internal/subscribers.py `MultiSubscriber.__init__`) leave the client unanswered;
- call_service answers `service_response` with `result` false and "Service X does not exist" for a missing
  service (internal/services.py `InvalidServiceException`); rosapi's services (rosapi/scripts/rosapi_node):
  /rosapi/topics, /rosapi/topic_type ("" for an unknown topic), /rosapi/topics_and_raw_types (a type rosapi
  cannot load has "# failed to get full definition text for ..." as its text, rosapi/objectutils.py
  `get_typedef_full_text`), /rosapi/subscribers, /rosapi/action_servers, /rosapi/get_param (`<node>:<name>`,
  the value JSON-encoded, the default when the node or parameter is unknown, rosapi/params.py `get_param`);
- `action_result` carries the goal's `status` at the top level and its result in `values`
  (send_action_goal.py `_success`); `action_feedback` only when the goal asked for `feedback`;
- a message longer than `fragment_size` goes out as `fragment` ops (capabilities/fragmentation.py, `total`
  a float as there);
- image topics publish sensor_msgs/msg/CompressedImage and Image with `data` base64 (internal/
  message_conversion.py `_from_inst`: uint8[] is encoded with standard_b64encode).

Every message received is recorded in `received`. The robot integrates `cmd_vel` at 100 Hz, executes
drive_distance / rotate_angle goals over `goal_s` seconds, and publishes `/odom` (nav_msgs/Odometry, every
20 ms unless `odom_paused`) and `/hazard_detection`. `SilentLink` is a TCP relay that can go silent, as a
network that drops every packet does.
"""

from __future__ import annotations

import base64
import json
import math
import socket
import threading
import time
from dataclasses import dataclass, field

import numpy as np
from websockets.sync.server import serve

TWIST = "geometry_msgs/msg/Twist"
ODOMETRY = "nav_msgs/msg/Odometry"
HAZARDS = "irobot_create_msgs/msg/HazardDetectionVector"
COMPRESSED = "sensor_msgs/msg/CompressedImage"
IMAGE = "sensor_msgs/msg/Image"
NEW_THREAD_PARAM = "/rosbridge_websocket:send_action_goals_in_new_thread"


@dataclass
class SimBase:
    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0
    vx: float = 0.0
    wz: float = 0.0
    wall_x: float = math.inf  # a bumper-height wall at this x: driving into it bumps


@dataclass
class _Goal:
    id: str
    canceled: bool = False


def pattern_frame(height: int = 48, width: int = 64) -> np.ndarray:
    """(H, W, 3) uint8 RGB: red grows left to right, green top to bottom, blue constant."""
    r = np.linspace(0, 255, width, dtype=np.uint8)[None, :].repeat(height, 0)
    g = np.linspace(0, 255, height, dtype=np.uint8)[:, None].repeat(width, 1)
    return np.stack([r, g, np.full_like(r, 90)], axis=-1)


def image_msg(rgb: np.ndarray, encoding: str, pad: int = 0) -> dict:
    """sensor_msgs/msg/Image for an RGB frame in `encoding`, each row padded by `pad` bytes (step > width*ch)."""
    pixels = {"rgb8": rgb, "bgr8": rgb[..., ::-1], "mono8": rgb[..., 0], "rgba8": np.dstack([rgb, np.full(rgb.shape[:2], 255, np.uint8)])}[encoding]
    rows = np.ascontiguousarray(pixels).reshape(rgb.shape[0], -1)
    rows = np.hstack([rows, np.zeros((rows.shape[0], pad), np.uint8)])
    return {"header": {"frame_id": "camera"}, "height": rgb.shape[0], "width": rgb.shape[1], "encoding": encoding,
            "is_bigendian": 0, "step": rows.shape[1], "data": base64.standard_b64encode(rows.tobytes()).decode("ascii")}


def compressed_msg(rgb: np.ndarray, fmt: str = "jpeg") -> dict:
    import cv2

    ok, buf = cv2.imencode(".png" if fmt == "png" else ".jpg", rgb[..., ::-1])
    assert ok
    return {"header": {"frame_id": "camera"}, "format": fmt, "data": base64.standard_b64encode(buf.tobytes()).decode("ascii")}


@dataclass
class RosbridgeServer:
    odom_topic: str = "/odom"
    hazard_topic: str = "/hazard_detection"
    odom_origin: tuple[float, float, float] = (1.0, 2.0, 0.5)  # the odom frame is not the start frame
    goal_s: float = 0.05
    accept_s: float = 0.005  # until the action server accepted a goal; a cancel before that is dropped
    send_action_goals_in_new_thread: bool = False
    rosapi: bool = True
    missing_packages: set[str] = field(default_factory=set)  # message packages the server cannot load
    action_servers: list[str] = field(default_factory=lambda: ["/drive_distance", "/rotate_angle", "/undock"])
    images: dict[str, dict] = field(default_factory=dict)  # topic -> the message published every image_s
    image_s: float = 0.05
    fragment_size: int | None = None
    received: list[dict] = field(default_factory=list)
    log: list[str] = field(default_factory=list)
    base: SimBase = field(default_factory=SimBase)

    def __post_init__(self) -> None:
        self.topics: dict[str, str] = {"/cmd_vel": TWIST, self.odom_topic: ODOMETRY, self.hazard_topic: HAZARDS}
        self.topic_subscribers: dict[str, list[str]] = {"/cmd_vel": ["/motion_control"]}
        for topic, msg in self.images.items():
            self.topics[topic] = COMPRESSED if "format" in msg else IMAGE
        self.odom_paused = False
        self._subs: dict[str, list] = {}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._goals: dict[str, _Goal] = {}
        self._frag_seed = 0
        self._server = serve(self._handle, "127.0.0.1", 0)
        self.port = self._server.socket.getsockname()[1]
        self.url = f"ws://127.0.0.1:{self.port}"
        self._threads = [threading.Thread(target=self._server.serve_forever, daemon=True),
                         threading.Thread(target=self._physics, daemon=True)]

    def __enter__(self) -> RosbridgeServer:
        for t in self._threads:
            t.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._server.shutdown()
        for t in self._threads:
            t.join(5)

    def wait_ops(self, op: str, enough=bool, timeout_s: float = 5.0) -> list[dict]:
        """`ops(op)` once `enough(ops)` holds (or after timeout_s): the client's last messages may still
        be on their way when its `close()` returns."""
        deadline = time.monotonic() + timeout_s
        while not enough(self.ops(op)) and time.monotonic() < deadline:
            time.sleep(0.01)
        return self.ops(op)

    def ops(self, op: str) -> list[dict]:
        return [m for m in list(self.received) if m.get("op") == op]

    def subscribers(self, topic: str) -> int:
        with self._lock:
            return len(self._subs.get(topic, []))

    # -- protocol ----------------------------------------------------------------------------------
    def _send(self, ws, msg: dict) -> None:
        text = json.dumps(msg)
        try:
            if self.fragment_size is not None and len(text) > self.fragment_size:
                mid = msg.get("id")
                if mid is None:
                    mid, self._frag_seed = self._frag_seed, self._frag_seed + 1
                total = ((len(text) - 1) / self.fragment_size) + 1  # a float, as in fragmentation.py
                for n, i in enumerate(range(0, len(text), self.fragment_size)):
                    ws.send(json.dumps({"op": "fragment", "id": mid, "data": text[i:i + self.fragment_size], "num": n, "total": total}))
            else:
                ws.send(text)
        except Exception:
            pass

    def _publish(self, topic: str, msg: dict) -> None:
        with self._lock:
            subs = list(self._subs.get(topic, []))
        for ws, _sid in subs:
            self._send(ws, {"op": "publish", "topic": topic, "msg": msg})

    def _loadable(self, msg_type: str) -> bool:
        return msg_type.split("/")[0] not in self.missing_packages

    def _handle(self, ws) -> None:
        try:
            for raw in ws:  # one message at a time, in order, as IncomingQueue.run does
                msg = json.loads(raw)
                self.received.append(msg)
                self._incoming(ws, msg)
        except Exception:
            pass
        finally:
            with self._lock:
                for topic in self._subs:
                    self._subs[topic] = [s for s in self._subs[topic] if s[0] is not ws]

    def _incoming(self, ws, msg: dict) -> None:
        op = msg.get("op")
        if op == "subscribe":
            self._subscribe(ws, msg)
        elif op == "unsubscribe":
            with self._lock:
                self._subs[msg["topic"]] = [s for s in self._subs.get(msg["topic"], []) if s[1] != msg.get("id")]
        elif op == "advertise":
            if self.topics.setdefault(msg["topic"], msg["type"]) != msg["type"]:
                self.log.append(f"advertise: type conflict on {msg['topic']}")
        elif op == "publish":
            if msg.get("topic") == "/cmd_vel":
                self.base.vx = float(msg["msg"]["linear"]["x"])
                self.base.wz = float(msg["msg"]["angular"]["z"])
        elif op == "call_service":
            self._call_service(ws, msg)  # call_services_in_new_thread is false by default: inline too
        elif op == "send_action_goal":
            if self.send_action_goals_in_new_thread:
                threading.Thread(target=self._run_goal, args=(ws, msg), daemon=True).start()
            else:
                self._run_goal(ws, msg)  # blocks this client's message thread until the goal ends
        elif op == "cancel_action_goal":
            threading.Thread(target=self._cancel_goal, args=(msg,), daemon=True).start()
        elif op != "unadvertise":
            self.log.append(f"Unknown operation: {op}")  # logged on the server, nothing sent back

    def _subscribe(self, ws, msg: dict) -> None:
        topic, want = msg["topic"], msg.get("type") or self.topics.get(msg["topic"])
        if want is None:
            self.log.append(f"subscribe: topic {topic} not established")
            return
        if not self._loadable(want):
            self.log.append(f"subscribe: cannot load {want}")
            return
        if self.topics.setdefault(topic, want) != want:
            self.log.append(f"subscribe: type conflict on {topic}: {self.topics[topic]} != {want}")
            return
        with self._lock:
            self._subs.setdefault(topic, []).append((ws, msg.get("id")))

    def _rosapi(self, service: str, args: dict) -> dict | None:
        graph = sorted(self.topics.items())
        if service == "/rosapi/topics":
            return {"topics": [t for t, _ in graph], "types": [ty for _, ty in graph]}
        if service == "/rosapi/topics_and_raw_types":
            texts = [f"# failed to get full definition text for {ty}: No module named '{ty.split('/')[0]}'"
                     if not self._loadable(ty) else f"# {ty}\n..." for _, ty in graph]
            return {"topics": [t for t, _ in graph], "types": [ty for _, ty in graph], "typedefs_full_text": texts}
        if service == "/rosapi/topic_type":
            return {"type": self.topics.get(args.get("topic", ""), "")}
        if service == "/rosapi/subscribers":
            return {"subscribers": list(self.topic_subscribers.get(args.get("topic", ""), []))}
        if service == "/rosapi/action_servers":
            return {"action_servers": list(self.action_servers)}
        if service == "/rosapi/get_param":
            if args.get("name") == NEW_THREAD_PARAM:
                return {"value": json.dumps(self.send_action_goals_in_new_thread)}
            return {"value": json.dumps(args.get("default_value", ""))}
        return None

    def _call_service(self, ws, msg: dict) -> None:
        service, args = msg["service"], msg.get("args") or {}
        values = self._rosapi(service, args) if self.rosapi else None
        if values is None and service == "/reset_pose":
            values = {}
        ok = values is not None
        self._send(ws, {"op": "service_response", "id": msg.get("id"), "service": service,
                        "values": values if ok else f"Service {service} does not exist", "result": ok})

    def _cancel_goal(self, msg: dict) -> None:
        with self._lock:
            goal = self._goals.get(msg.get("id"))
        if goal is not None:  # no handle yet (not accepted): SendGoal.cancel_goal returns, the cancel is lost
            goal.canceled = True

    def _run_goal(self, ws, msg: dict) -> None:
        action, gid, args = msg["action"], msg.get("id"), msg.get("args", {})
        if action not in self.action_servers:
            self.log.append(f"send_action_goal: waiting for {action} forever")
            self._stop.wait()
            return
        time.sleep(self.accept_s)
        goal = _Goal(gid)
        with self._lock:
            self._goals[gid] = goal
        if msg.get("feedback"):
            self._send(ws, {"op": "action_feedback", "id": gid, "action": action, "values": {"remaining": 1.0}})
        status = self._execute(action, args, goal)
        with self._lock:
            self._goals.pop(gid, None)
        self._publish_odom()
        self._send(ws, {"op": "action_result", "id": gid, "action": action, "values": {"pose": {}}, "status": status,
                        "result": True})

    def _execute(self, action: str, args: dict, goal: _Goal) -> int:
        """Run a goal over goal_s in small steps; -> GoalStatus (4 succeeded, 5 canceled, 6 aborted by a bump)."""
        steps = max(1, round(self.goal_s / 0.005))
        b = self.base
        for _ in range(steps):
            if goal.canceled:
                return 5
            if action == "/drive_distance":
                d = float(args["distance"]) / steps
                nx = b.x + d * math.cos(b.yaw)
                if nx > b.wall_x:  # bump: stop at the wall and abort, as the Create 3's safety override does
                    d = max(0.0, (b.wall_x - b.x) / max(math.cos(b.yaw), 1e-6))
                    b.x += d * math.cos(b.yaw)
                    b.y += d * math.sin(b.yaw)
                    self._publish(self.hazard_topic, {"detections": [{"type": 1, "header": {"frame_id": "bump_front_center"}}]})
                    return 6
                b.x, b.y = nx, b.y + d * math.sin(b.yaw)
            else:
                b.yaw += float(args["angle"]) / steps
            time.sleep(self.goal_s / steps)
        return 4

    # -- physics -----------------------------------------------------------------------------------
    def _odom_msg(self) -> dict:
        ox, oy, oyaw = self.odom_origin
        b = self.base
        x = ox + math.cos(oyaw) * b.x - math.sin(oyaw) * b.y
        y = oy + math.sin(oyaw) * b.x + math.cos(oyaw) * b.y
        yaw = oyaw + b.yaw
        return {"header": {"frame_id": "odom"}, "child_frame_id": "base_link",
                "pose": {"pose": {"position": {"x": x, "y": y, "z": 0.0},
                                  "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2), "w": math.cos(yaw / 2)}}},
                "twist": {"twist": {"linear": {"x": b.vx}, "angular": {"z": b.wz}}}}

    def _publish_odom(self) -> None:
        if not self.odom_paused:
            self._publish(self.odom_topic, self._odom_msg())

    def _physics(self) -> None:
        dt, tick, next_image = 0.01, 0, 0.0
        while not self._stop.wait(dt):
            b = self.base
            if b.vx or b.wz:
                nx = b.x + b.vx * math.cos(b.yaw) * dt
                if nx > b.wall_x:
                    b.vx = 0.0
                    self._publish(self.hazard_topic, {"detections": [{"type": 1, "header": {"frame_id": "bump_front_center"}}]})
                else:
                    b.x = nx
                    b.y += b.vx * math.sin(b.yaw) * dt
                b.yaw += b.wz * dt
            tick += 1
            if tick % 2 == 0:
                self._publish_odom()
            if self.images and time.monotonic() >= next_image:
                next_image = time.monotonic() + self.image_s
                for topic, msg in list(self.images.items()):
                    self._publish(topic, msg)


class SilentLink:
    """A TCP relay in front of a server: `cut()` makes it swallow every byte both ways while both sockets
    stay open, as a Wi-Fi link that drops out does (no FIN, no RST: only a keepalive can tell)."""

    def __init__(self, port: int) -> None:
        self.target = port
        self.silent = threading.Event()
        self._listener = socket.create_server(("127.0.0.1", 0))
        self.url = f"ws://127.0.0.1:{self._listener.getsockname()[1]}"
        self._socks: list[socket.socket] = []
        threading.Thread(target=self._accept, daemon=True).start()

    def cut(self) -> None:
        self.silent.set()

    def _accept(self) -> None:
        while True:
            try:
                client, _ = self._listener.accept()
            except OSError:
                return
            upstream = socket.create_connection(("127.0.0.1", self.target))
            self._socks += [client, upstream]
            for a, b in ((client, upstream), (upstream, client)):
                threading.Thread(target=self._pump, args=(a, b), daemon=True).start()

    def _pump(self, src: socket.socket, dst: socket.socket) -> None:
        while True:
            try:
                data = src.recv(65536)
            except OSError:
                return
            if not data:
                return
            if not self.silent.is_set():
                try:
                    dst.sendall(data)
                except OSError:
                    return

    def close(self) -> None:
        self._listener.close()
        for s in self._socks:
            try:
                s.close()
            except OSError:
                pass
