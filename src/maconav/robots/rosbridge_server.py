"""A small rosbridge-compatible test server with a simulated differential-drive base.

For users without a robot, and for the tests of
:class:`~maconav.robots.rosbridge.RosbridgeRobot`: it speaks enough of the rosbridge
v2 JSON protocol over a websocket on 127.0.0.1 for ``roslibpy`` (``advertise``,
``unadvertise``, ``publish``, ``subscribe`` with ``throttle_rate``, ``unsubscribe``,
``call_service`` for a few ``/rosapi/*`` services; other ops are ignored), and it plays
the part of an AgileX Limo under ROS 2 (``limo_base`` + the camera driver):

- ``/cmd_vel`` (``geometry_msgs/Twist``) is integrated as a unicycle with acceleration
  and speed limits and a command timeout (no command for ``cmd_timeout_s`` → the base
  brakes to a stop, like the Limo's own 0.5 s timeout);
- ``/odom`` (``nav_msgs/Odometry``) and ``/imu`` (``sensor_msgs/Imu``, orientation =
  yaw with a power-on offset) at ``feedback_hz`` (50 Hz);
- ``/limo_status`` (``limo_msgs/LimoStatus``) at 10 Hz;
- ``/camera/color/image_raw/compressed`` (``sensor_msgs/CompressedImage``, base64 JPEG)
  at ``image_hz``: a flat colour whose hue encodes the true world heading
  (:func:`heading_hue`), with a frame counter, so tests can tell which way a view
  looked and whether it is stale.

An optional ``world`` (the Limo emulator's :class:`~maconav.robots.limo.emulator.World`)
adds walls and objects that stall the wheels, for whole episodes with
:class:`~maconav.robots.views.SyntheticViewSource` views (the images stay
synthetic colours). Fault switches live on :attr:`RosbridgeTestServer.faults`
(:class:`Faults`), and
:meth:`RosbridgeTestServer.drop` cuts every connection; the ground truth (world pose)
is :meth:`RosbridgeTestServer.ground_truth`. The server runs its own asyncio loop in a
background thread and binds 127.0.0.1 only. Use it as a context manager::

    with RosbridgeTestServer(port=0) as server:      # port 0: any free port
        robot = RosbridgeRobot("127.0.0.1", server.port)

Run it stand-alone with ``python -m maconav.robots.rosbridge_server [--port 9090]
[--world demo]``:
it prints ``ws://127.0.0.1:PORT`` and serves until Ctrl-C. Needs ``websockets``
(``pip install 'maconav[limo]'``) and OpenCV for the images.
"""

from __future__ import annotations

import argparse
import asyncio
import base64
import contextlib
import json
import logging
import math
import sys
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any

log = logging.getLogger(__name__)

#: topic names and types of a Limo PRO under ROS 2 (limo_base + the DaBai camera)
CMD_VEL = "/cmd_vel"
ODOM = "/odom"
IMU = "/imu"
STATUS = "/limo_status"
IMAGE = "/camera/color/image_raw/compressed"
TOPIC_TYPES = {
    CMD_VEL: "geometry_msgs/msg/Twist",
    ODOM: "nav_msgs/msg/Odometry",
    IMU: "sensor_msgs/msg/Imu",
    STATUS: "limo_msgs/msg/LimoStatus",
    IMAGE: "sensor_msgs/msg/CompressedImage",
}


def wrap(angle: float) -> float:
    """``angle`` wrapped to [-π, π)."""
    return (angle + math.pi) % (2 * math.pi) - math.pi


def yaw_to_quaternion(yaw: float) -> dict[str, float]:
    return {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2), "w": math.cos(yaw / 2)}


def heading_hue(world_yaw: float) -> int:
    """The OpenCV hue (0..179) the synthetic camera paints for a world heading: 2° of
    heading per hue step, 0 (red) facing +x, 45 facing +y, 90 facing −x, 135 facing −y."""
    return int(round(math.degrees(world_yaw) % 360 / 2)) % 180


def _stamp() -> dict[str, int]:
    now = time.time()
    sec = int(now)
    return {"sec": sec, "nanosec": int((now - sec) * 1e9)}


@dataclass
class Faults:
    """Switches for what can go wrong; flip them from any thread while serving."""

    #: /imu keeps publishing, but the orientation it had when frozen
    frozen_imu: bool = False
    #: a network stall: nothing is sent, everything received is ignored, sockets stay open
    silent: bool = False
    #: new connections are closed right after the websocket handshake
    refuse: bool = False
    #: the wheels are blocked: commands are accepted but the base does not move
    stuck: bool = False
    #: topics that are not published at all (e.g. ``{"/imu"}``)
    muted: set[str] = field(default_factory=set)
    #: ``LimoStatus.motion_mode``: 0 differential, 1 Ackermann (cannot turn in place),
    #: 2 mecanum; the simulated base follows it
    motion_mode: int = 0
    #: ``LimoStatus.battery_voltage``
    battery_v: float = 12.1


@dataclass
class ServerStats:
    connections: int = 0
    received: int = 0
    sent: int = 0
    dropped: int = 0
    errors: int = 0
    service_calls: int = 0
    ops: dict[str, int] = field(default_factory=dict)


@dataclass
class _Subscription:
    sid: str | None
    throttle_s: float
    last_sent: float = -math.inf


class _Client:
    """One websocket connection: its subscriptions, adverts and an outgoing queue."""

    def __init__(self, ws: Any, queue_size: int) -> None:
        self.ws = ws
        self.subs: dict[str, _Subscription] = {}
        self.adverts: dict[str, str] = {}
        self.queue: asyncio.Queue[str] = asyncio.Queue(maxsize=queue_size)

    def offer(self, text: str, stats: ServerStats) -> None:
        if self.queue.full():  # a slow client: drop its oldest message, like rosbridge
            with contextlib.suppress(asyncio.QueueEmpty):
                self.queue.get_nowait()
                stats.dropped += 1
        self.queue.put_nowait(text)


class RosbridgeTestServer:
    """A rosbridge v2 websocket server on 127.0.0.1 with a simulated Limo-like base.

    ``start=(x, y, yaw)`` is the true world pose at start (the /odom frame starts
    there at (0, 0, 0)). ``world`` (optional, e.g. a
    :class:`maconav.robots.limo.emulator.World`: anything with ``clearance(x, y)`` and
    ``start_pose()``) adds walls and objects that stall the wheels of a base of radius
    ``robot_radius_m`` pushing into them, and gives the default start pose.
    ``imu_offset_rad`` is the IMU's power-on heading offset (its
    yaw is world yaw + offset). ``odom_yaw_scale`` ≠ 1 makes the /odom heading drift
    during turns (skid-steer wheel odometry), which an IMU-based client does not
    notice. Speeds are clamped to ``max_linear`` / ``max_angular`` and changed at most
    by ``linear_accel`` / ``angular_accel`` per second.
    """

    def __init__(
        self,
        port: int = 0,
        *,
        host: str = "127.0.0.1",
        start: tuple[float, float, float] | None = None,
        world: Any | None = None,
        robot_radius_m: float = 0.1,
        imu_offset_rad: float = 0.0,
        odom_yaw_scale: float = 1.0,
        max_linear: float = 1.0,
        max_angular: float = 3.0,
        linear_accel: float = 1.5,
        angular_accel: float = 6.0,
        cmd_timeout_s: float = 0.5,
        physics_hz: float = 200.0,
        feedback_hz: float = 50.0,
        status_hz: float = 10.0,
        image_hz: float = 5.0,
        image_size: tuple[int, int] = (320, 240),
        queue_size: int = 200,
    ) -> None:
        if host not in ("127.0.0.1", "localhost", "::1"):
            raise ValueError("the test server binds the loopback interface only")
        self.host = "127.0.0.1" if host == "localhost" else host
        self._requested_port = port
        self.port: int | None = None
        self.world = world
        self.robot_radius_m = robot_radius_m
        if start is None:
            start = world.start_pose() if world is not None else (0.0, 0.0, 0.0)
        self.start_pose = start
        #: the base is pushing into an obstacle of ``world`` (its wheels stall)
        self.blocked = False
        self.imu_offset_rad = imu_offset_rad
        self.odom_yaw_scale = odom_yaw_scale
        self.max_linear = max_linear
        self.max_angular = max_angular
        self.linear_accel = linear_accel
        self.angular_accel = angular_accel
        self.cmd_timeout_s = cmd_timeout_s
        self.physics_period = 1.0 / physics_hz
        self.feedback_period = 1.0 / feedback_hz
        self.status_period = 1.0 / status_hz if status_hz > 0 else math.inf
        self.image_period = 1.0 / image_hz if image_hz > 0 else math.inf
        self.image_size = image_size
        self.queue_size = queue_size
        self.faults = Faults()
        self.stats = ServerStats()
        #: (monotonic arrival time, linear.x, angular.z) of every /cmd_vel received
        self.cmd_log: deque[tuple[float, float, float]] = deque(maxlen=5000)
        self.images_sent = 0
        self._lock = threading.Lock()
        x, y, yaw = start
        self._truth = [x, y, yaw]  # world frame
        self._odom = [0.0, 0.0, 0.0]  # odom frame (origin = start pose)
        self._v = 0.0
        self._w = 0.0
        self._cmd = (0.0, 0.0, -math.inf)  # (linear, angular, arrival)
        self._frozen_imu_yaw: float | None = None
        self._clients: set[_Client] = set()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._stop: asyncio.Event | None = None
        self._thread: threading.Thread | None = None
        self._ready = threading.Event()
        self._error: BaseException | None = None

    # -- lifecycle ------------------------------------------------------------------------

    @property
    def url(self) -> str:
        return f"ws://{self.host}:{self.port}"

    def start(self, timeout_s: float = 5.0) -> RosbridgeTestServer:
        """Start serving in a background thread; returns once the port is bound."""
        if self._thread is not None:
            return self
        self._thread = threading.Thread(target=self._run, name="rosbridge-test-server",
                                        daemon=True)
        self._thread.start()
        if not self._ready.wait(timeout_s):
            raise RuntimeError("the rosbridge test server did not start")
        if self._error is not None:
            raise RuntimeError(f"the rosbridge test server failed: {self._error}") \
                from self._error
        return self

    def close(self) -> None:
        """Close every connection and stop the loop thread. Idempotent."""
        loop, stop = self._loop, self._stop
        if loop is not None and stop is not None and not loop.is_closed():
            with contextlib.suppress(RuntimeError):
                loop.call_soon_threadsafe(stop.set)
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=5.0)
        self._thread = None

    def __enter__(self) -> RosbridgeTestServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _run(self) -> None:
        try:
            asyncio.run(self._main())
        except BaseException as exc:  # noqa: BLE001 - reported to start() or logged
            self._error = exc
            log.exception("rosbridge test server stopped")
        finally:
            self._ready.set()

    async def _main(self) -> None:
        from websockets.asyncio.server import serve

        self._loop = asyncio.get_running_loop()
        self._stop = asyncio.Event()
        async with serve(self._handle, self.host, self._requested_port, compression=None,
                         max_size=2**22, close_timeout=1.0, ping_interval=None) as server:
            self.port = server.sockets[0].getsockname()[1]
            self._ready.set()
            physics = asyncio.create_task(self._physics())
            try:
                await self._stop.wait()
            finally:
                physics.cancel()
                with contextlib.suppress(asyncio.CancelledError):
                    await physics
                for client in list(self._clients):
                    transport = getattr(client.ws, "transport", None)
                    if transport is not None:
                        transport.abort()

    # -- the simulated base ---------------------------------------------------------------

    def ground_truth(self) -> tuple[float, float, float]:
        """The true world pose (x, y, yaw) of the base."""
        with self._lock:
            x, y, yaw = self._truth
        return x, y, wrap(yaw)

    def odom_pose(self) -> tuple[float, float, float]:
        """What /odom reports (odom frame: origin and yaw 0 at the start pose)."""
        with self._lock:
            x, y, yaw = self._odom
        return x, y, wrap(yaw)

    def velocity(self) -> tuple[float, float]:
        """The base's actual (linear, angular) velocity."""
        with self._lock:
            return self._v, self._w

    def last_command(self) -> tuple[float, float] | None:
        """(linear.x, angular.z) of the last /cmd_vel received, if any."""
        return self.cmd_log[-1][1:] if self.cmd_log else None

    @property
    def client_count(self) -> int:
        return len(self._clients)

    def subscriptions(self) -> list[str]:
        """The topics some client is subscribed to (sorted)."""
        return sorted({t for c in list(self._clients) for t in c.subs})

    def drop(self) -> None:
        """Cut every open connection now (TCP abort), like a rosbridge crash."""
        loop = self._loop
        if loop is None:
            return

        def _abort() -> None:
            for client in list(self._clients):
                transport = getattr(client.ws, "transport", None)
                if transport is not None:
                    transport.abort()

        loop.call_soon_threadsafe(_abort)

    def _step(self, dt: float, now: float) -> None:
        lin, ang, at = self._cmd
        if now - at > self.cmd_timeout_s:
            lin, ang = 0.0, 0.0
        lin = max(-self.max_linear, min(self.max_linear, lin))
        ang = max(-self.max_angular, min(self.max_angular, ang))
        if self.faults.motion_mode == 1:  # Ackermann: turns only while rolling
            ang = max(-abs(lin) / 0.4, min(abs(lin) / 0.4, ang))
        dv, dw = self.linear_accel * dt, self.angular_accel * dt
        self._v += max(-dv, min(dv, lin - self._v))
        self._w += max(-dw, min(dw, ang - self._w))
        if self.faults.stuck:
            self._v = self._w = 0.0
        if self.world is not None and self._v != 0.0:
            probe = list(self._truth)
            _advance(probe, self._v, self._w, dt)
            here = self.world.clearance(self._truth[0], self._truth[1])
            there = self.world.clearance(probe[0], probe[1])
            # pushing into a wall or an object: the wheels stall (odometry agrees)
            self.blocked = there < self.robot_radius_m and there < here
            if self.blocked:
                self._v = 0.0
        v, w = self._v, self._w
        _advance(self._truth, v, w, dt)
        _advance(self._odom, v, w * self.odom_yaw_scale, dt)

    async def _physics(self) -> None:
        loop = asyncio.get_running_loop()
        last = loop.time()
        next_feedback = next_status = next_image = last
        tick = last
        while True:
            tick += self.physics_period
            delay = tick - loop.time()
            if delay > 0:
                await asyncio.sleep(delay)
            else:
                tick = loop.time()
            now = loop.time()
            with self._lock:
                self._step(now - last, time.monotonic())
            last = now
            if now >= next_feedback:
                next_feedback = max(next_feedback + self.feedback_period, now)
                self._publish_feedback()
            if now >= next_status:
                next_status = max(next_status + self.status_period, now)
                self._publish(STATUS, self._status_msg())
            if now >= next_image:
                next_image = max(next_image + self.image_period, now)
                if self._wants(IMAGE):
                    msg = await loop.run_in_executor(None, self._image_msg)
                    if msg is not None:
                        self.images_sent += 1
                        self._publish(IMAGE, msg)

    def _publish_feedback(self) -> None:
        with self._lock:
            ox, oy, oyaw = self._odom
            v, w = self._v, self._w
            imu_yaw = wrap(self._truth[2] + self.imu_offset_rad)
        if self.faults.frozen_imu:
            if self._frozen_imu_yaw is None:
                self._frozen_imu_yaw = imu_yaw
            imu_yaw = self._frozen_imu_yaw
        else:
            self._frozen_imu_yaw = None
        imu_yaw = round(math.degrees(imu_yaw), 2)  # the Limo's IMU reports 0.01°
        header = {"stamp": _stamp(), "frame_id": "odom"}
        self._publish(ODOM, {
            "header": header, "child_frame_id": "base_link",
            "pose": {"pose": {"position": {"x": ox, "y": oy, "z": 0.0},
                              "orientation": yaw_to_quaternion(oyaw)},
                     "covariance": [0.0] * 36},
            "twist": {"twist": {"linear": {"x": v, "y": 0.0, "z": 0.0},
                                "angular": {"x": 0.0, "y": 0.0, "z": w}},
                      "covariance": [0.0] * 36},
        })
        self._publish(IMU, {
            "header": {"stamp": header["stamp"], "frame_id": "imu_link"},
            "orientation": yaw_to_quaternion(math.radians(imu_yaw)),
            "orientation_covariance": [1e-6, 0, 0, 0, 1e-6, 0, 0, 0, 1e-6],
            "angular_velocity": {"x": 0.0, "y": 0.0, "z": w},
            "angular_velocity_covariance": [1e-6, 0, 0, 0, 1e-6, 0, 0, 0, 1e-6],
            "linear_acceleration": {"x": 0.0, "y": 0.0, "z": 9.8},
            "linear_acceleration_covariance": [1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0],
        })

    def _status_msg(self) -> dict[str, Any]:
        return {"header": {"stamp": _stamp(), "frame_id": ""}, "vehicle_state": 0,
                "control_mode": 1, "battery_voltage": self.faults.battery_v,
                "error_code": 0, "motion_mode": self.faults.motion_mode}

    def _image_msg(self) -> dict[str, Any] | None:
        try:
            import cv2
            import numpy as np
        except ImportError:  # pragma: no cover - depends on the install
            return None
        yaw = self.ground_truth()[2]
        width, height = self.image_size
        hsv = np.zeros((height, width, 3), dtype=np.uint8)
        hsv[:] = (heading_hue(yaw), 220, 220)
        frame = cv2.cvtColor(hsv, cv2.COLOR_HSV2BGR)
        cv2.putText(frame, f"#{self.images_sent} {math.degrees(yaw):.0f}deg", (8, 24),
                    cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 255), 1)
        ok, jpeg = cv2.imencode(".jpg", frame, [cv2.IMWRITE_JPEG_QUALITY, 85])
        if not ok:  # pragma: no cover
            return None
        return {"header": {"stamp": _stamp(), "frame_id": "camera_color_optical_frame"},
                "format": "jpeg", "data": base64.b64encode(jpeg.tobytes()).decode("ascii")}

    # -- the protocol ---------------------------------------------------------------------

    def _wants(self, topic: str) -> bool:
        return not self.faults.silent and topic not in self.faults.muted and any(
            topic in c.subs for c in self._clients)

    def _publish(self, topic: str, msg: dict[str, Any], exclude: _Client | None = None) -> None:
        if not self._wants(topic):
            return
        now = time.monotonic()
        text: str | None = None
        for client in list(self._clients):
            sub = client.subs.get(topic)
            if sub is None or client is exclude:
                continue
            if now - sub.last_sent < sub.throttle_s:
                continue
            sub.last_sent = now
            if text is None:
                text = json.dumps({"op": "publish", "topic": topic, "msg": msg})
            client.offer(text, self.stats)

    async def _handle(self, ws: Any) -> None:
        if self.faults.refuse:
            await ws.close(1013, "the rosbridge test server refuses connections")
            return
        client = _Client(ws, self.queue_size)
        self._clients.add(client)
        self.stats.connections += 1
        writer = asyncio.create_task(self._writer(client))
        try:
            async for text in ws:
                if self.faults.silent:
                    continue
                self._on_message(client, text)
        except Exception as exc:  # noqa: BLE001 - a dropped connection ends the handler
            log.debug("rosbridge test server: connection ended: %r", exc)
        finally:
            self._clients.discard(client)
            writer.cancel()
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await writer

    async def _writer(self, client: _Client) -> None:
        while True:
            text = await client.queue.get()
            if self.faults.silent:
                continue
            await client.ws.send(text)
            self.stats.sent += 1

    def _on_message(self, client: _Client, text: str | bytes) -> None:
        self.stats.received += 1
        try:
            message = json.loads(text)
            op = message["op"]
        except (ValueError, KeyError, TypeError):
            self.stats.errors += 1
            log.debug("rosbridge test server: malformed message %r", text[:200])
            return
        self.stats.ops[op] = self.stats.ops.get(op, 0) + 1
        topic = message.get("topic")
        if op == "subscribe" and isinstance(topic, str):
            throttle_ms = float(message.get("throttle_rate") or 0)
            client.subs[topic] = _Subscription(message.get("id"), throttle_ms / 1000.0)
        elif op == "unsubscribe" and isinstance(topic, str):
            client.subs.pop(topic, None)
        elif op == "advertise" and isinstance(topic, str):
            client.adverts[topic] = str(message.get("type", ""))
        elif op == "unadvertise" and isinstance(topic, str):
            client.adverts.pop(topic, None)
        elif op == "publish" and isinstance(topic, str):
            msg = message.get("msg") or {}
            if topic == CMD_VEL:
                self._on_cmd_vel(msg)
            self._publish(topic, msg, exclude=None)  # rosbridge relays to subscribers
        elif op == "call_service":
            self._on_service(client, message)
        else:  # set_level, auth, status, fragments, actions: not simulated
            log.debug("rosbridge test server: ignoring op %r", op)

    def _on_cmd_vel(self, msg: dict[str, Any]) -> None:
        try:
            lin = float(msg.get("linear", {}).get("x", 0.0))
            ang = float(msg.get("angular", {}).get("z", 0.0))
        except (TypeError, ValueError, AttributeError):
            self.stats.errors += 1
            return
        if not (math.isfinite(lin) and math.isfinite(ang)):
            self.stats.errors += 1
            return
        now = time.monotonic()
        with self._lock:
            self._cmd = (lin, ang, now)
        self.cmd_log.append((now, lin, ang))

    def _on_service(self, client: _Client, message: dict[str, Any]) -> None:
        self.stats.service_calls += 1
        service = message.get("service")
        args = message.get("args") or {}
        topics = sorted({*TOPIC_TYPES, *(t for c in self._clients for t in c.adverts)})
        types = [TOPIC_TYPES.get(t) or next(
            (c.adverts[t] for c in self._clients if t in c.adverts), "") for t in topics]
        values: Any
        result = True
        if service == "/rosapi/topics":
            values = {"topics": topics, "types": types}
        elif service == "/rosapi/topic_type":
            values = {"type": dict(zip(topics, types, strict=True)).get(str(args.get("topic")), "")}
        elif service == "/rosapi/get_time":
            stamp = _stamp()
            values = {"time": {"sec": stamp["sec"], "nanosec": stamp["nanosec"],
                               "secs": stamp["sec"], "nsecs": stamp["nanosec"]}}
        elif service == "/rosapi/nodes":
            values = {"nodes": ["/rosbridge_websocket", "/limo_base_node", "/camera"]}
        elif service == "/rosapi/services":
            values = {"services": ["/rosapi/topics", "/rosapi/topic_type",
                                   "/rosapi/get_time", "/rosapi/nodes", "/rosapi/services"]}
        else:
            result, values = False, f"the rosbridge test server has no service {service!r}"
        reply = {"op": "service_response", "service": service, "values": values,
                 "result": result}
        if "id" in message:
            reply["id"] = message["id"]
        client.offer(json.dumps(reply), self.stats)


def _advance(pose: list[float], v: float, w: float, dt: float) -> None:
    """Exact unicycle motion for constant (v, w) over dt."""
    x, y, yaw = pose
    if abs(w) > 1e-9:
        x += v / w * (math.sin(yaw + w * dt) - math.sin(yaw))
        y -= v / w * (math.cos(yaw + w * dt) - math.cos(yaw))
    else:
        x += v * dt * math.cos(yaw)
        y += v * dt * math.sin(yaw)
    pose[:] = [x, y, yaw + w * dt]


def main(argv: list[str] | None = None) -> int:
    """Serve until Ctrl-C; print the URL on the first line of stdout."""
    parser = argparse.ArgumentParser(
        prog="python -m maconav.robots.rosbridge_server",
        description="A rosbridge-compatible websocket server on 127.0.0.1 with a simulated "
                    "Limo-like base (/cmd_vel, /odom, /imu, /limo_status, camera images).")
    parser.add_argument("--port", type=int, default=9090, help="0 picks a free port")
    parser.add_argument("--image-hz", type=float, default=5.0)
    parser.add_argument("--imu-offset-deg", type=float, default=0.0)
    parser.add_argument("--world", choices=("none", "demo"), default="none",
                        help="demo: the Limo emulator's demo room (walls and three objects "
                             "that block the base; pair it with SyntheticViewSource)")
    args = parser.parse_args(argv)
    world = None
    if args.world == "demo":
        from maconav.robots.views import demo_world

        world = demo_world()
    server = RosbridgeTestServer(args.port, image_hz=args.image_hz, world=world,
                                 imu_offset_rad=math.radians(args.imu_offset_deg))
    try:
        server.start()
    except RuntimeError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print(server.url, flush=True)
    print("serving a simulated base over rosbridge; Ctrl-C to stop", file=sys.stderr,
          flush=True)
    try:
        while server._thread is not None and server._thread.is_alive():
            server._thread.join(timeout=0.5)
    except KeyboardInterrupt:
        print("Ctrl-C: stopping", file=sys.stderr)
    finally:
        server.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
