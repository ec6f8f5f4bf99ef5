"""A ROS 2 robot (the AgileX Limo PRO under ``limo_base``) over rosbridge, via ``roslibpy``.

Two layers, like the serial adapter:

- :class:`RosbridgeClient`: the websocket link. It publishes ``geometry_msgs/Twist`` on
  ``/cmd_vel`` and subscribes to ``/odom`` (``nav_msgs/Odometry``: the position is
  projected on the odometry heading into a signed distance travelled), ``/imu``
  (``sensor_msgs/Imu``: orientation → yaw, preferred over the odometry yaw for turns and
  heading hold), optionally ``/limo_status`` (``limo_msgs/LimoStatus``: motion mode,
  battery) and the compressed colour images (``sensor_msgs/CompressedImage``, base64
  JPEG in rosbridge's JSON) on ``/camera/color/image_raw/compressed``. Every message is
  stamped with its arrival time (``time.monotonic``), so staleness is measured on this
  host's clock (the robot's ROS clock may differ). It implements
  :class:`~maconav.robots.motion.MotionBase`, with a watchdog that sends a zero Twist
  when the control loop stops streaming while moving.
- :class:`RosbridgeRobot`: the Robot protocol with the same closed-loop primitives as
  the serial adapter (:class:`~maconav.robots.motion.ClosedLoopDriver`: δ on odometry
  distance with heading hold, ±90° on IMU yaw with absolute targets). The pose the
  agents see is dead reckoning of (odometry distance, IMU yaw), origin at ``reset()``.
  Views: by default one forward camera turned four times
  (:class:`~maconav.robots.camera.CameraViewSource` on the image topic, subscribed only
  while views are grabbed; no detections unless you pass a detector).

Connection loss: when the websocket closes (rosbridge or the network went down) every
call raises a :class:`~maconav.robots.base.RobotError` naming it at once; when the link
goes silent without closing, the next feedback check does (``max_age_s``, 0.25 s).
roslibpy's automatic reconnection is switched off — commands queued while
disconnected would be replayed late — so build a new robot to reconnect. A zero Twist
is sent whenever the link still allows it; if it does not, the base stops on its own
command timeout (the Limo's is 0.5 s).

roslibpy and its event loop: the default ``twisted`` transport runs Twisted's reactor
in a daemon thread, and a reactor cannot be restarted once stopped. So ``close()``
ends this client's connection (close handshake, no reconnection, its log observer
removed) but leaves the shared reactor thread running, idle, until the process exits:
several clients, one after another or at once, work in one process. With
``transport="asyncio"`` (roslibpy ≥ 2.1) the shared loop thread is stopped when the
last client closes, and restarts for the next. One process can use only one of the two
transports (autobahn's txaio binds one framework per process).

>>> RosbridgeRobot  # doctest: +ELLIPSIS
<class 'maconav.robots.rosbridge.RosbridgeRobot'>
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import deque
from collections.abc import Callable
from typing import Any

from maconav.robots.base import RobotError
from maconav.robots.camera import CallbackFrames, CameraViewSource
from maconav.robots.motion import (
    ClosedLoopDriver,
    DeadReckoning,
    OdometrySample,
    unwrap_angle,
)
from maconav.robots.real_base import DrivenRobot
from maconav.types import Pose

log = logging.getLogger(__name__)

CMD_VEL = "/cmd_vel"
ODOM = "/odom"
IMU = "/imu"
STATUS = "/limo_status"
IMAGE = "/camera/color/image_raw/compressed"

#: ``LimoStatus.motion_mode`` values
MODE_DIFFERENTIAL, MODE_ACKERMANN, MODE_MECANUM = 0, 1, 2

_live_asyncio_clients = 0
_live_lock = threading.Lock()


def quaternion_yaw(q: dict[str, Any]) -> float:
    """Yaw (rotation about z) of a ``geometry_msgs/Quaternion`` dict, radians.

    >>> round(quaternion_yaw({"x": 0, "y": 0, "z": math.sin(0.5), "w": math.cos(0.5)}), 6)
    1.0
    """
    x, y = float(q.get("x", 0.0)), float(q.get("y", 0.0))
    z, w = float(q.get("z", 0.0)), float(q.get("w", 1.0))
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def twist(linear_mps: float, angular_radps: float) -> dict[str, Any]:
    """A ``geometry_msgs/Twist`` dict: forward speed and yaw rate only."""
    return {"linear": {"x": float(linear_mps), "y": 0.0, "z": 0.0},
            "angular": {"x": 0.0, "y": 0.0, "z": float(angular_radps)}}


class _TopicFrames(CallbackFrames):
    """The image topic's frames: subscribes when grabbed, unsubscribes when idle."""

    def __init__(self, client: RosbridgeClient, **options: Any) -> None:
        super().__init__(**options)
        self._client = client

    def grab(self) -> Any:
        self._client.image_subscription(True)
        return super().grab()

    def idle(self) -> None:
        self._client.image_subscription(False)


class RosbridgeClient:
    """The rosbridge link to a ROS 2 base: subscriptions, latest feedback, commands.

    Implements :class:`~maconav.robots.motion.MotionBase`. ``imu_topic=None`` uses the
    odometry yaw instead of an IMU; ``image_topic=None`` subscribes to no camera;
    ``status_topic=None`` for robots without ``limo_msgs``. Images: with
    ``image_on_demand`` (the default) the image topic is subscribed only while a view is
    being grabbed (a 640×480 JPEG stream is ~0.5–1 MB/s of JSON on the wireless link),
    otherwise all the time; ``image_throttle_ms`` asks rosbridge for at most one image
    per that many milliseconds. ``transport`` is roslibpy's (``None``: its default,
    ``"twisted"``; or ``"asyncio"``).
    """

    def __init__(
        self,
        host: str,
        port: int = 9090,
        *,
        cmd_vel_topic: str = CMD_VEL,
        odom_topic: str = ODOM,
        imu_topic: str | None = IMU,
        image_topic: str | None = IMAGE,
        status_topic: str | None = STATUS,
        image_throttle_ms: int = 100,
        image_on_demand: bool = True,
        max_age_s: float = 0.25,
        connect_timeout_s: float = 5.0,
        feedback_timeout_s: float = 3.0,
        watchdog_s: float = 0.3,
        max_odom_jump_m: float = 0.5,
        low_battery_v: float = 10.0,
        transport: str | None = None,
        frame_timeout_s: float = 3.0,
    ) -> None:
        try:
            import roslibpy
        except ImportError as exc:  # pragma: no cover - depends on the install
            raise RobotError("the rosbridge adapter needs roslibpy: "
                             "pip install 'maconav[limo]'") from exc
        self._roslibpy = roslibpy
        self.host, self.port = host, port
        self.url = f"ws://{host}:{port}"
        self.topics = {"cmd_vel": cmd_vel_topic, "odom": odom_topic, "imu": imu_topic,
                       "image": image_topic, "status": status_topic}
        self.max_age_s = max_age_s
        self.image_throttle_ms = image_throttle_ms
        self.image_on_demand = image_on_demand
        self._image_sub: Any | None = None
        self._image_lock = threading.Lock()
        self.watchdog_s = watchdog_s
        self.max_odom_jump_m = max_odom_jump_m
        self.low_battery_v = low_battery_v
        self._lock = threading.Lock()
        self._send_lock = threading.Lock()
        self._distance: float | None = None
        self._odom_xy_yaw: tuple[float, float, float] | None = None  # (x, y, unwrapped)
        self._odom_t = -math.inf
        self._imu_yaw: float | None = None
        self._imu_t = -math.inf
        self._status: dict[str, Any] | None = None
        self._status_t = -math.inf
        self._dead = DeadReckoning()
        self.odom_messages = 0
        self.imu_messages = 0
        #: the camera frames from ``image_topic`` (fed by the subscription)
        self.frames = _TopicFrames(self, name=f"camera on {image_topic}",
                                   timeout_s=frame_timeout_s)
        #: (monotonic time, linear, angular) of every Twist published (or attempted)
        self.commands_sent: deque[tuple[float, float, float]] = deque(maxlen=5000)
        self.last_command: tuple[float, float] | None = None
        self._last_command_t = -math.inf
        self.watchdog_stops = 0
        #: whether close() could send its zero Twist (False if the link was already gone)
        self.closed_with_zero = False
        self._lost: str | None = None
        self._lost_t = -math.inf
        self._closing = threading.Event()
        self._closed = False
        self._disconnected = threading.Event()
        self._transport = transport
        self._counted_asyncio = False
        self._warned: set[str] = set()
        self.ros = self._connect(connect_timeout_s, transport)
        try:
            self._subscribe()
            self.wait_for_feedback(feedback_timeout_s)
        except BaseException:
            self.close()
            raise
        self._watchdog = threading.Thread(target=self._watch, name=f"rosbridge-watchdog {self.url}",
                                          daemon=True)
        self._watchdog.start()

    # -- connecting -----------------------------------------------------------------------

    def _connect(self, timeout_s: float, transport: str | None) -> Any:
        global _live_asyncio_clients
        roslibpy = self._roslibpy
        try:
            ros = roslibpy.Ros(self.host, self.port, transport=transport)
        except RuntimeError as exc:  # e.g. the other transport already bound txaio
            raise RobotError(f"cannot create a roslibpy client: {exc}") from exc
        self.ros = ros
        if _is_asyncio(ros):
            with _live_lock:
                _live_asyncio_clients += 1
            self._counted_asyncio = True
        try:
            ros.run(timeout=timeout_s)
        except Exception as exc:
            self._shutdown_ros()
            raise RobotError(
                f"cannot connect to rosbridge at {self.url} within {timeout_s:.1f} s "
                f"({type(exc).__name__}: {exc}); is rosbridge running on the robot "
                "(`ros2 launch rosbridge_server rosbridge_websocket_launch.xml`), and is "
                "the address reachable from here?") from exc
        ros.on("close", self._on_close)
        if not ros.is_connected:  # closed between run() and on("close")
            self._on_close(None)
        return ros

    def _subscribe(self) -> None:
        roslibpy, ros, topics = self._roslibpy, self.ros, self.topics
        options = dict(queue_length=1, reconnect_on_close=False)
        self._cmd = roslibpy.Topic(ros, topics["cmd_vel"], "geometry_msgs/Twist",
                                   reconnect_on_close=False)
        self._cmd.advertise()
        self._subs = [roslibpy.Topic(ros, topics["odom"], "nav_msgs/Odometry", **options)]
        self._subs[-1].subscribe(self._on_odom)
        if topics["imu"]:
            self._subs.append(roslibpy.Topic(ros, topics["imu"], "sensor_msgs/Imu", **options))
            self._subs[-1].subscribe(self._on_imu)
        if topics["status"]:
            self._subs.append(roslibpy.Topic(ros, topics["status"], "limo_msgs/LimoStatus",
                                             **options))
            self._subs[-1].subscribe(self._on_status)
        if topics["image"]:
            self._image_sub = roslibpy.Topic(ros, topics["image"], "sensor_msgs/CompressedImage",
                                             throttle_rate=int(self.image_throttle_ms),
                                             **options)
            if not self.image_on_demand:
                self._image_sub.subscribe(self._on_image)

    def image_subscription(self, active: bool) -> None:
        """Subscribe to (or, on demand, unsubscribe from) the image topic."""
        topic = self._image_sub
        if topic is None:
            raise RobotError("no image topic configured (client_options['image_topic'])")
        with self._image_lock:
            if active and not topic.is_subscribed:
                self.check_alive()
                topic.subscribe(self._on_image)
            elif not active and self.image_on_demand and topic.is_subscribed \
                    and self.connected:
                topic.unsubscribe()

    def wait_for_feedback(self, timeout_s: float) -> None:
        """Block (sleeping) until /odom (and /imu) have arrived; RobotError otherwise."""
        deadline = time.monotonic() + timeout_s
        while True:
            self.check_alive()
            missing = self._missing()
            if not missing:
                return
            if time.monotonic() > deadline:
                raise RobotError(
                    f"connected to rosbridge at {self.url}, but no {' or '.join(missing)} "
                    f"message within {timeout_s:.1f} s (is the base driver running, e.g. "
                    f"`ros2 launch limo_bringup limo_start.launch.py`?); {self._topic_hint()}")
            time.sleep(0.02)

    def _missing(self) -> list[str]:
        with self._lock:
            missing = [] if self._distance is not None else [str(self.topics["odom"])]
            if self.topics["imu"] and self._imu_yaw is None:
                missing.append(str(self.topics["imu"]))
        return missing

    def _topic_hint(self) -> str:
        try:
            service = self._roslibpy.Service(self.ros, "/rosapi/topics", "rosapi/Topics")
            result = service.call(self._roslibpy.ServiceRequest(), timeout=1.0)
            return "the robot publishes: " + ", ".join(result["topics"])
        except Exception as exc:  # noqa: BLE001 - only a hint
            return f"(the topic list is unavailable: {type(exc).__name__})"

    # -- callbacks (roslibpy's event-loop thread) -----------------------------------------

    def _on_odom(self, msg: dict[str, Any]) -> None:
        try:
            pose = msg["pose"]["pose"]
            x, y = float(pose["position"]["x"]), float(pose["position"]["y"])
            yaw = quaternion_yaw(pose["orientation"])
        except (KeyError, TypeError, ValueError) as exc:
            self._warn_once("odom", f"malformed {self.topics['odom']} message: {exc!r}")
            return
        now = time.monotonic()
        with self._lock:
            if self._odom_xy_yaw is None:
                self._distance = 0.0
                self._odom_xy_yaw = (x, y, yaw)
            else:
                lx, ly, lyaw = self._odom_xy_yaw
                yaw = unwrap_angle(lyaw, yaw)
                dx, dy = x - lx, y - ly
                if math.hypot(dx, dy) > self.max_odom_jump_m:  # the odometry was reset
                    log.warning("%s jumped %.2f m in one message (odometry reset?); "
                                "ignoring the jump", self.topics["odom"], math.hypot(dx, dy))
                else:
                    mid = 0.5 * (lyaw + yaw)
                    assert self._distance is not None
                    self._distance += dx * math.cos(mid) + dy * math.sin(mid)
                self._odom_xy_yaw = (x, y, yaw)
            self._odom_t = now
            self.odom_messages += 1
            self._update_pose()

    def _on_imu(self, msg: dict[str, Any]) -> None:
        try:
            yaw = quaternion_yaw(msg["orientation"])
        except (KeyError, TypeError, ValueError) as exc:
            self._warn_once("imu", f"malformed {self.topics['imu']} message: {exc!r}")
            return
        with self._lock:
            self._imu_yaw = yaw
            self._imu_t = time.monotonic()
            self.imu_messages += 1
            self._update_pose()

    def _on_status(self, msg: dict[str, Any]) -> None:
        with self._lock:
            self._status = dict(msg)
            self._status_t = time.monotonic()

    def _on_image(self, msg: dict[str, Any]) -> None:
        import base64

        data = msg.get("data")
        if isinstance(data, str):
            self.frames.push(base64.b64decode(data))
        elif isinstance(data, list):  # some bridges send uint8[] as a list
            self.frames.push(bytes(data))

    def _on_close(self, _proto: Any) -> None:
        self._disconnected.set()
        _stop_reconnecting(self.ros)
        if self._closing.is_set() or self._lost is not None:
            return
        self._lost = "the websocket closed (rosbridge stopped, or the network dropped)"
        self._lost_t = time.monotonic()
        log.error("rosbridge connection to %s lost", self.url)
        self.frames.fail(f"the rosbridge connection to {self.url} was lost")

    def _update_pose(self) -> None:  # holds self._lock
        yaw = self._yaw_locked()
        if self._distance is not None and yaw is not None:
            self._dead.update(self._distance, yaw)

    def _yaw_locked(self) -> float | None:
        if self.topics["imu"]:
            return self._imu_yaw
        return None if self._odom_xy_yaw is None else self._odom_xy_yaw[2]

    def _warn_once(self, key: str, text: str) -> None:
        if key not in self._warned:
            self._warned.add(key)
            log.warning(text)

    # -- health ---------------------------------------------------------------------------

    @property
    def connected(self) -> bool:
        return self._lost is None and not self._closed and bool(self.ros.is_connected)

    def check_alive(self) -> None:
        """RobotError if the link is lost or closed."""
        if self._lost is not None:
            raise RobotError(
                f"the rosbridge connection to {self.url} was lost "
                f"{time.monotonic() - self._lost_t:.2f} s ago: {self._lost}; the base "
                "stops on its own command timeout. Create a new robot to reconnect.")
        if self._closed:
            raise RobotError(f"the rosbridge client for {self.url} is closed")

    def status(self, max_age_s: float = 2.0) -> dict[str, Any] | None:
        """The latest ``LimoStatus`` as a dict, if one arrived within ``max_age_s``."""
        with self._lock:
            if self._status is None or time.monotonic() - self._status_t > max_age_s:
                return None
            return dict(self._status)

    def motion_mode(self) -> int | None:
        status = self.status()
        return None if status is None else int(status.get("motion_mode", 0))

    def check_health(self) -> None:
        """RobotError on a flat battery or a base error state (when a status arrives)."""
        self.check_alive()
        status = self.status()
        if status is None:
            return
        battery = float(status.get("battery_voltage", 0.0) or 0.0)
        if 0.0 < battery < self.low_battery_v:
            raise RobotError(f"the base reports a battery of {battery:.1f} V (below "
                             f"{self.low_battery_v:.1f} V); charge it before driving")
        if int(status.get("vehicle_state", 0) or 0) == 1:
            raise RobotError("the base reports an emergency stop (vehicle_state 1)")
        error = int(status.get("error_code", 0) or 0)
        if error:
            self._warn_once(f"error {error}", f"the base reports error code {error:#06x}")

    # -- feedback -------------------------------------------------------------------------

    def odometry(self) -> OdometrySample:
        self.check_alive()
        now = time.monotonic()
        with self._lock:
            distance, odom_t, imu_t = self._distance, self._odom_t, self._imu_t
            yaw = self._yaw_locked()
        if distance is None or yaw is None:
            raise RobotError(f"stale feedback: no {' or '.join(self._missing())} message yet")
        for topic, stamp in ((self.topics["odom"], odom_t),
                             (self.topics["imu"], imu_t if self.topics["imu"] else None)):
            if stamp is not None and now - stamp > self.max_age_s:
                raise RobotError(
                    f"stale feedback: the last {topic} message arrived {now - stamp:.2f} s "
                    f"ago (limit {self.max_age_s:.2f} s): the rosbridge link to {self.url} "
                    "or the robot's driver stalled")
        return OdometrySample(distance_m=distance, yaw_rad=yaw, stamp_s=odom_t,
                              yaw_stamp_s=imu_t if self.topics["imu"] else None)

    def pose(self) -> Pose:
        self.check_alive()
        with self._lock:
            if not self._dead.ready:
                raise RobotError("no odometry yet")
            return self._dead.pose()

    def reset_pose(self) -> Pose:
        """Make the present position the origin (θ = 0 along the present heading)."""
        sample = self.odometry()
        with self._lock:
            self._dead.reset(sample.distance_m, sample.yaw_rad)
            return self._dead.pose()

    # -- MotionBase -----------------------------------------------------------------------

    def send_velocity(self, linear_mps: float, angular_radps: float) -> None:
        with self._send_lock:  # nothing is published after close()'s final zero
            self.check_alive()
            self._publish(linear_mps, angular_radps)

    def stop(self) -> None:
        self.send_velocity(0.0, 0.0)

    def _publish(self, linear: float, angular: float) -> None:
        now = time.monotonic()
        self.last_command = (linear, angular)
        self._last_command_t = now
        self.commands_sent.append((now, linear, angular))
        try:
            self._cmd.publish(self._roslibpy.Message(twist(linear, angular)))
        except Exception as exc:
            raise RobotError(f"cannot publish to {self.topics['cmd_vel']} on {self.url}: "
                             f"{exc}") from exc

    def _try_zero(self) -> bool:
        """Best effort: publish a zero Twist if the link allows; never raises."""
        with self._send_lock:
            return self._zero_locked()

    def _zero_locked(self) -> bool:
        if self._closed or self._lost is not None or not self.ros.is_connected:
            return False
        try:
            self._publish(0.0, 0.0)
            return True
        except BaseException:  # noqa: BLE001
            return False

    def _watch(self) -> None:
        """Publish zero when non-zero commands stop coming (the host side stalled)."""
        period = min(0.05, self.watchdog_s / 3)
        while not self._closing.wait(period):
            command = self.last_command
            if command is None or command == (0.0, 0.0):
                continue
            stalled = time.monotonic() - self._last_command_t
            if stalled > self.watchdog_s:
                self.watchdog_stops += 1
                log.warning("rosbridge watchdog: no command for %.2f s while moving; "
                            "stopping", stalled)
                if not self._try_zero():
                    self.last_command = (0.0, 0.0)

    # -- closing --------------------------------------------------------------------------

    def close(self) -> None:
        """Zero Twist (best effort), end the connection, stop the watchdog. Idempotent."""
        if self._closed:
            return
        with self._send_lock:  # the final zero is the last command
            self.closed_with_zero = self._zero_locked()
            self._closing.set()
            self._closed = True
        self.frames.close()
        watchdog = getattr(self, "_watchdog", None)
        if watchdog is not None and watchdog.is_alive() and \
                watchdog is not threading.current_thread():
            watchdog.join(timeout=1.0)
        self._shutdown_ros()

    def _shutdown_ros(self) -> None:
        global _live_asyncio_clients
        ros = getattr(self, "ros", None)
        if ros is None:
            return
        _stop_reconnecting(ros)
        try:
            if ros.is_connected:
                ros.close(timeout=1.0)
                if not self._disconnected.wait(1.5):
                    _abort(ros)
        except Exception as exc:  # noqa: BLE001 - closing must not fail
            log.debug("closing the rosbridge connection: %r", exc)
            _abort(ros)
        manager = getattr(ros.factory, "_manager", None)
        observer = getattr(manager, "_log_observer", None)
        if observer is not None:  # twisted: one logging observer per client
            try:
                observer.stop()
            except Exception:  # noqa: BLE001 - already stopped
                pass
        if self._counted_asyncio:
            self._counted_asyncio = False
            with _live_lock:
                _live_asyncio_clients -= 1
                last = _live_asyncio_clients == 0
            if last and manager is not None:
                manager.terminate()  # asyncio's loop thread restarts for the next client


def _is_asyncio(ros: Any) -> bool:
    return type(ros.factory).__name__.startswith("Asyncio")


def _stop_reconnecting(ros: Any) -> None:
    factory = getattr(ros, "factory", None)
    if factory is None:
        return
    if hasattr(factory, "stopTrying"):  # twisted's ReconnectingClientFactory
        try:
            factory.stopTrying()
        except Exception:  # noqa: BLE001 - called from the reactor thread or after close
            pass
    if hasattr(factory, "_stop"):  # the asyncio factory's own reconnect loop
        factory._stop = True


def _abort(ros: Any) -> None:
    """Drop the TCP connection without a close handshake (last resort)."""
    proto = getattr(ros.factory, "_proto", None)
    if proto is None:
        return
    try:
        if _is_asyncio(ros):
            loop = ros.factory.manager.loop
            if loop is not None and not loop.is_closed() and proto.transport is not None:
                loop.call_soon_threadsafe(proto.transport.abort)
        else:
            from twisted.internet import reactor

            reactor.callFromThread(proto.dropConnection, abort=True)
    except Exception as exc:  # noqa: BLE001
        log.debug("aborting the rosbridge connection: %r", exc)


class RosbridgeRobot(DrivenRobot):
    """The Robot protocol on a ROS 2 base over rosbridge (an AgileX Limo by default).

    ``RosbridgeRobot("192.168.1.10", 9090, step_m=0.25)``. Topics and link options go
    in ``client_options`` (see :class:`RosbridgeClient`; ``status_topic=None`` for a
    robot without ``limo_msgs``), driver gains in ``driver_options`` (see
    :class:`~maconav.robots.motion.ClosedLoopDriver`). Views: ``view_source`` (anything
    with ``capture(robot) -> Views``), by default the camera on the image topic turned
    four times (:class:`~maconav.robots.camera.CameraViewSource`, built with
    ``detector`` and ``camera_options``). ``close()`` always sends a zero Twist when the
    link allows and ends the roslibpy client.
    """

    NO_VIEWS = "keep client_options['image_topic'] set for the camera, or pass view_source=..."

    def __init__(
        self,
        host: str,
        port: int = 9090,
        step_m: float = 0.25,
        *,
        view_source: Any | None = None,
        detector: Callable[..., Any] | None = None,
        camera_options: dict[str, Any] | None = None,
        rate_hz: float = 25.0,
        driver_options: dict[str, Any] | None = None,
        client_options: dict[str, Any] | None = None,
    ) -> None:
        if not 20.0 <= rate_hz <= 50.0:
            raise ValueError(f"stream commands at 20–50 Hz, got {rate_hz}")
        client = RosbridgeClient(host, port, **(client_options or {}))
        options = {"max_age_s": client.max_age_s, **(driver_options or {})}
        try:
            driver = ClosedLoopDriver(client, step_m=step_m, rate_hz=rate_hz, **options)
        except BaseException:
            client.close()
            raise
        if view_source is None and client.topics["image"]:
            view_source = CameraViewSource(client.frames, detector=detector,
                                           **(camera_options or {}))
        super().__init__(client, driver, step_m, view_source)

    def _in_ackermann(self) -> bool:
        # the client's close() sends the last zero Twist, so no _stop_link here
        return bool(self.client.motion_mode() == MODE_ACKERMANN)


__all__ = ["RosbridgeClient", "RosbridgeRobot", "quaternion_yaw", "twist"]
