"""A loopback rosbridge v2 server (JSON over a websocket on 127.0.0.1) with a tiny simulated Create 3.

It speaks the ops the ros2 backend uses: advertise / unadvertise / publish / subscribe / unsubscribe /
call_service / send_action_goal / cancel_action_goal, answering with publish, service_response,
action_feedback, action_result and status messages in rosbridge's format. Every message received is
recorded in `received`. The robot integrates `cmd_vel` at 100 Hz, executes drive_distance / rotate_angle
goals, and publishes `/odom` (nav_msgs/Odometry) and `/hazard_detection` to subscribers.
"""

from __future__ import annotations

import json
import math
import threading
import time
from dataclasses import dataclass, field

from websockets.sync.server import serve


@dataclass
class SimBase:
    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0
    vx: float = 0.0
    wz: float = 0.0
    wall_x: float = math.inf  # a bumper-height wall at this x: driving into it bumps


@dataclass
class RosbridgeServer:
    odom_topic: str = "/odom"
    hazard_topic: str = "/hazard_detection"
    odom_origin: tuple[float, float, float] = (1.0, 2.0, 0.5)  # the odom frame is not the start frame
    goal_s: float = 0.02
    received: list[dict] = field(default_factory=list)
    base: SimBase = field(default_factory=SimBase)

    def __post_init__(self) -> None:
        self._subs: dict[str, list] = {}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._canceled: set[str] = set()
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

    # -- protocol ----------------------------------------------------------------------------------
    def _send(self, ws, msg: dict) -> None:
        try:
            ws.send(json.dumps(msg))
        except Exception:
            pass

    def _publish(self, topic: str, msg: dict) -> None:
        with self._lock:
            subs = list(self._subs.get(topic, []))
        for ws, _sid in subs:
            self._send(ws, {"op": "publish", "topic": topic, "msg": msg})

    def _handle(self, ws) -> None:
        try:
            for raw in ws:
                msg = json.loads(raw)
                self.received.append(msg)
                op = msg.get("op")
                if op == "subscribe":
                    with self._lock:
                        self._subs.setdefault(msg["topic"], []).append((ws, msg.get("id")))
                elif op == "unsubscribe":
                    with self._lock:
                        self._subs[msg["topic"]] = [s for s in self._subs.get(msg["topic"], []) if s[1] != msg.get("id")]
                elif op == "publish" and msg.get("topic") == "/cmd_vel":
                    self.base.vx = float(msg["msg"]["linear"]["x"])
                    self.base.wz = float(msg["msg"]["angular"]["z"])
                elif op == "call_service":
                    ok = msg["service"] == "/reset_pose"
                    self._send(ws, {"op": "service_response", "id": msg.get("id"), "service": msg["service"],
                                    "values": {} if ok else f"service {msg['service']} does not exist", "result": ok})
                elif op == "send_action_goal":
                    threading.Thread(target=self._run_goal, args=(ws, msg), daemon=True).start()
                elif op == "cancel_action_goal":
                    self._canceled.add(msg.get("id"))
                elif op not in ("advertise", "unadvertise", "publish"):
                    self._send(ws, {"op": "status", "level": "error", "id": msg.get("id"), "msg": f"unknown op {op}"})
        except Exception:
            pass
        finally:
            with self._lock:
                for topic in self._subs:
                    self._subs[topic] = [s for s in self._subs[topic] if s[0] is not ws]

    def _run_goal(self, ws, msg: dict) -> None:
        action, gid, args = msg["action"], msg.get("id"), msg.get("args", {})
        if action not in ("/drive_distance", "/rotate_angle"):
            self._send(ws, {"op": "action_result", "id": gid, "action": action, "values": f"action server {action} not found",
                            "status": 0, "result": False})
            return
        self._send(ws, {"op": "action_feedback", "id": gid, "action": action, "values": {"remaining": 1.0}})
        time.sleep(self.goal_s)
        b, status = self.base, 4
        if action == "/drive_distance":
            dist = float(args["distance"])
            nx = b.x + dist * math.cos(b.yaw)
            if nx > b.wall_x:  # bump: stop at the wall and abort, as the Create 3's safety override does
                dist = max(0.0, (b.wall_x - b.x) / max(math.cos(b.yaw), 1e-6))
                self._publish(self.hazard_topic, {"detections": [{"type": 1, "header": {"frame_id": "bump_front_center"}}]})
                status = 6
            b.x += dist * math.cos(b.yaw)
            b.y += dist * math.sin(b.yaw)
        else:
            b.yaw += float(args["angle"])
        if gid in self._canceled:
            status = 5
        self._publish_odom()
        self._send(ws, {"op": "action_result", "id": gid, "action": action, "values": {"pose": {}}, "status": status,
                        "result": True})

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
        self._publish(self.odom_topic, self._odom_msg())

    def _physics(self) -> None:
        dt, tick = 0.01, 0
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
