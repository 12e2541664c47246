"""A small synchronous rosbridge v2 client over `websockets` (the rosbridge JSON protocol).

Why not roslibpy: on CPython it depends on twisted + autobahn (+ cryptography, pyOpenSSL, service-identity,
...), about 15 packages for a handful of JSON messages. This client speaks the ops pixnav needs:
advertise/unadvertise, publish, subscribe/unsubscribe, call_service, and the rosbridge 2.x action ops
send_action_goal / cancel_action_goal.

What a ROS 2 rosbridge server sends back (rosbridge_suite 2.x, `rosbridge_library/capabilities/`): `publish`
(subscribe.py), `service_response` (call_service.py), `action_feedback` / `action_result`
(send_action_goal.py), and `fragment` for a message over its `max_message_size` (fragmentation.py). It never
sends `status`: `Protocol.log` (protocol.py) only writes to the server's own ROS log, so an unknown op, a
subscription to a type the server cannot load, or a type conflict fail silently on the wire. That is why
`robot/ros2.py` asks rosapi what exists before it drives.

Threads: one receiver dispatches incoming messages (subscription callbacks run on it); one sender drains a
`queue.SimpleQueue` (reentrant: `send()` is safe from a signal handler). websockets' keepalive pings every
`ping_interval_s` and closes the connection when no pong comes within `ping_timeout_s`, so a silent network
loss is noticed in about a second instead of websockets' default 40 s.
"""

from __future__ import annotations

import inspect
import itertools
import json
import logging
import queue
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from pixnav_cli.errors import PixnavError, RobotError, missing_extra

#: action_msgs/msg/GoalStatus
STATUS_SUCCEEDED, STATUS_CANCELED, STATUS_ABORTED = 4, 5, 6

LAUNCH = "ros2 launch rosbridge_server rosbridge_websocket_launch.xml"
#: after a keepalive timeout websockets waits this long for a close frame a dead link never brings
CLOSE_TIMEOUT_S = 0.25
#: websockets logs a keepalive timeout with a traceback; the client reports it as `close_reason` instead
_QUIET = logging.getLogger("pixnav.rosbridge.websockets")
_QUIET.addHandler(logging.NullHandler())
_QUIET.propagate = False


@dataclass
class Pending:
    """A call_service or send_action_goal waiting for its answer."""

    id: str
    done: threading.Event = field(default_factory=threading.Event)
    reply: dict | None = None
    feedback: list[dict] = field(default_factory=list)

    def wait(self, timeout_s: float) -> dict | None:
        return self.reply if self.done.wait(timeout_s) else None


@dataclass
class _Outgoing:
    text: str
    written: threading.Event | None = None  # set by the sender once the frame is on the socket


class RosbridgeClient:
    def __init__(
        self, url: str, connect_timeout_s: float = 5.0, ping_interval_s: float | None = 0.25, ping_timeout_s: float | None = 0.5
    ) -> None:
        self.url = url
        self.connect_timeout_s = connect_timeout_s
        self.ping_interval_s = ping_interval_s
        self.ping_timeout_s = ping_timeout_s
        self._ws: Any = None
        self._ids = itertools.count(1)
        self._subs: dict[str, list[tuple[str, Callable[[dict], None]]]] = {}
        self._pending: dict[str, Pending] = {}
        self._fragments: dict[Any, dict[int, str]] = {}
        self._outbox: queue.SimpleQueue = queue.SimpleQueue()
        self._threads: list[threading.Thread] = []
        self.closed = threading.Event()
        self.close_reason: str = ""

    # -- connection --------------------------------------------------------------------------------
    def connect(self) -> None:
        try:
            from websockets.sync.client import connect
        except ImportError:
            raise missing_extra("websockets", "ros2") from None
        params = inspect.signature(connect).parameters
        if "ping_interval" not in params:  # the threading client has keepalive since websockets 15
            raise PixnavError("websockets is too old for a keepalive on the rosbridge link: pip install 'websockets>=15'")
        extra: dict[str, Any] = {}
        if "legacy" in params:  # websockets >= 17: a connection held outside a `with` block
            extra["legacy"] = True
        if "proxy" in params:  # never route a robot link through an HTTP proxy from the environment
            extra["proxy"] = None
        try:
            self._ws = connect(
                self.url,
                open_timeout=self.connect_timeout_s,
                ping_interval=self.ping_interval_s,
                ping_timeout=self.ping_timeout_s,
                close_timeout=CLOSE_TIMEOUT_S,
                logger=_QUIET,
                max_size=None,
                compression=None,
                **extra,
            )
        except Exception as exc:
            raise RobotError(
                f"cannot reach rosbridge at {self.url} ({exc.__class__.__name__}: {exc}): start it on the robot with "
                f"`{LAUNCH}`, or point to it with --set 'robot.backend={{type: ros2, url: \"ws://HOST:9090\"}}'"
            ) from None
        self._threads = [
            threading.Thread(target=self._receive_loop, name="rosbridge-rx", daemon=True),
            threading.Thread(target=self._send_loop, name="rosbridge-tx", daemon=True),
        ]
        for t in self._threads:
            t.start()

    def close(self, flush_timeout_s: float = 2.0) -> None:
        if self._ws is None:
            return
        self._outbox.put(None)  # the sender exits after everything queued before it
        if len(self._threads) > 1:
            self._threads[1].join(flush_timeout_s)
        try:
            self._ws.close()
        except Exception:
            pass
        for t in self._threads:
            t.join(flush_timeout_s)
        self._fail("closed by pixnav")
        self._ws = None

    def _fail(self, reason: str) -> None:
        if not self.closed.is_set():
            self.close_reason = reason
            self.closed.set()
        for p in list(self._pending.values()):
            p.done.set()

    def _send_loop(self) -> None:
        while True:
            item = self._outbox.get()
            if item is None:
                return
            try:
                self._ws.send(item.text)
            except Exception as exc:
                self._fail(f"send failed: {exc.__class__.__name__}")
                return
            if item.written is not None:
                item.written.set()

    def _receive_loop(self) -> None:
        try:
            for raw in self._ws:
                try:
                    msg = json.loads(raw)
                except ValueError:
                    continue
                self._dispatch(msg)
        except Exception as exc:
            self._fail(f"connection lost: {exc.__class__.__name__}: {exc}")
            return
        rcvd = getattr(self._ws, "close_rcvd", None)
        self._fail(f"connection closed ({rcvd})" if rcvd is not None else "connection lost (no close frame: keepalive ping timeout)")

    def _dispatch(self, msg: dict) -> None:
        op = msg.get("op")
        if op == "publish":
            for _sid, cb in list(self._subs.get(msg.get("topic", ""), [])):
                try:
                    cb(msg.get("msg", {}))
                except Exception:  # a bad callback must not kill the receiver
                    pass
        elif op in ("service_response", "action_result"):
            p = self._pending.pop(str(msg.get("id")), None)
            if p is not None:
                p.reply = msg
                p.done.set()
        elif op == "action_feedback":
            p = self._pending.get(str(msg.get("id")))
            if p is not None:
                p.feedback.append(msg.get("values", {}))
        elif op == "fragment":
            whole = self._defragment(msg)
            if whole is not None:
                self._dispatch(whole)

    def _defragment(self, msg: dict) -> dict | None:
        """Collect `fragment` ops (fragmentation.py: `total` is sent as a float, ceil of the part count)."""
        parts = self._fragments.setdefault(msg.get("id"), {})
        parts[int(msg.get("num", 0))] = str(msg.get("data", ""))
        total = int(float(msg.get("total", 1)))
        if len(parts) < total:
            return None
        del self._fragments[msg.get("id")]
        try:
            return json.loads("".join(parts[i] for i in range(total)))
        except (KeyError, ValueError):
            return None

    def send(self, message: dict) -> None:
        """Queue one protocol message (never blocks; safe from a signal handler)."""
        if self._ws is None or self.closed.is_set():
            raise RobotError(f"rosbridge at {self.url} is not connected ({self.close_reason or 'never connected'}): rerun once it is back")
        self._outbox.put(_Outgoing(json.dumps(message)))

    def send_and_confirm(self, messages: list[dict], timeout_s: float = 0.5) -> bool:
        """Queue `messages` and wait until the last is written to the socket: True when all were, False when
        the connection is gone or the write did not finish within timeout_s. Never raises."""
        if self._ws is None or self.closed.is_set() or not messages:
            return False
        written = threading.Event()
        try:
            for m in messages[:-1]:
                self._outbox.put(_Outgoing(json.dumps(m)))
            self._outbox.put(_Outgoing(json.dumps(messages[-1]), written))
        except Exception:
            return False
        return written.wait(timeout_s) and not self.closed.is_set()

    def _new_id(self, prefix: str) -> str:
        return f"pixnav_{prefix}_{next(self._ids)}"

    # -- topics ------------------------------------------------------------------------------------
    def advertise(self, topic: str, msg_type: str) -> None:
        self.send({"op": "advertise", "id": self._new_id("adv"), "topic": topic, "type": msg_type})

    def unadvertise(self, topic: str) -> None:
        self.send({"op": "unadvertise", "topic": topic})

    def publish(self, topic: str, msg: dict) -> None:
        self.send(publish_op(topic, msg))

    def subscribe(self, topic: str, msg_type: str, callback: Callable[[dict], None], throttle_rate_ms: int = 0) -> str:
        sid = self._new_id("sub")
        self._subs.setdefault(topic, []).append((sid, callback))
        self.send({"op": "subscribe", "id": sid, "topic": topic, "type": msg_type, "throttle_rate": throttle_rate_ms, "queue_length": 1})
        return sid

    def unsubscribe(self, topic: str, sid: str) -> None:
        self._subs[topic] = [(s, cb) for s, cb in self._subs.get(topic, []) if s != sid]
        self.send({"op": "unsubscribe", "id": sid, "topic": topic})

    # -- services and actions ----------------------------------------------------------------------
    def call_service(self, service: str, args: dict | None = None, srv_type: str | None = None, timeout_s: float = 5.0) -> dict:
        p = Pending(self._new_id("srv"))
        self._pending[p.id] = p
        msg = {"op": "call_service", "id": p.id, "service": service, "args": args or {}}
        if srv_type:
            msg["type"] = srv_type
        self.send(msg)
        reply = p.wait(timeout_s)
        self._pending.pop(p.id, None)
        if reply is None:
            raise RobotError(self.no_answer(f"service {service}", timeout_s))
        if not reply.get("result", False):
            raise RobotError(f"service {service} failed: {reply.get('values')}; check it exists with `ros2 service list`")
        return reply.get("values") or {}

    def send_action_goal(self, action: str, action_type: str, args: dict, feedback: bool = True) -> Pending:
        p = Pending(self._new_id("goal"))
        self._pending[p.id] = p
        self.send({"op": "send_action_goal", "id": p.id, "action": action, "action_type": action_type, "args": args, "feedback": feedback})
        return p

    def forget(self, pending: Pending) -> None:
        self._pending.pop(pending.id, None)

    def no_answer(self, what: str, timeout_s: float) -> str:
        if self.closed.is_set():
            return f"lost rosbridge at {self.url} while waiting for {what} ({self.close_reason}): check the network, then rerun"
        return f"no answer from {what} within {timeout_s:g} s: check the robot's ROS 2 side is running (ros2 action list)"


def publish_op(topic: str, msg: dict) -> dict:
    return {"op": "publish", "topic": topic, "msg": msg}


def cancel_op(action: str, goal_id: str) -> dict:
    """send_action_goal.py `cancel_action_goal`: the goal is named by the id its send_action_goal carried."""
    return {"op": "cancel_action_goal", "id": goal_id, "action": action}
