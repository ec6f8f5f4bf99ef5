"""The AgileX Limo PRO as a :class:`~maconav.robots.base.Robot`, over its serial port.

Two layers:

- :class:`LimoSerialClient`: our own small replacement for ``pylimo``. It opens the
  port exclusively (460800 8N1), hands control to the link (``EnableSerialControl``),
  and runs one reader thread that blocks on the port with a timeout (it never spins a
  core), decodes every frame (resynchronising after line noise), keeps the newest
  frame of each type with its arrival time and integrates the odometry pose. The
  thread never dies silently: whatever stops it is raised, as a
  :class:`~maconav.robots.base.RobotError`, by the next call. It implements
  :class:`~maconav.robots.motion.MotionBase`, with freshness and health checks on
  every sample, and a watchdog thread that sends zero velocity when the host stops
  streaming commands (a stalled control loop).
- :class:`LimoSerialRobot`: the Robot protocol. MoveForward / TurnLeft / TurnRight /
  Stop run as closed-loop primitives (:class:`~maconav.robots.motion.ClosedLoopDriver`,
  25 Hz): δ on the mean wheel distance with heading hold, ±90° on IMU yaw with
  absolute targets. The pose the agents see is the odometry (origin at ``reset()``,
  θ counter-clockwise from the start heading). Views come from a pluggable
  :class:`ViewSource`; ``close()`` always leaves the base stopped.

In-place turns are refused in Ackermann mode (the base cannot do them).

>>> LimoSerialRobot  # doctest: +ELLIPSIS
<class 'maconav.robots.limo.serial.LimoSerialRobot'>
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import deque
from collections.abc import Callable
from typing import Any, Protocol, runtime_checkable

from maconav.robots.base import RobotError
from maconav.robots.limo.protocol import (
    BAUDRATE,
    FATAL_ERRORS,
    ControlMode,
    EnableSerialControl,
    ErrorBits,
    FrameDecoder,
    FrameId,
    ImuEuler,
    MotionCommand,
    MotionMode,
    SystemState,
    WheelOdometry,
    describe_errors,
    encode,
)
from maconav.robots.motion import ClosedLoopDriver, DeadReckoning, OdometrySample
from maconav.robots.real_base import DrivenRobot
from maconav.types import Pose, Views

log = logging.getLogger(__name__)

_STREAM_NAMES = {
    FrameId.SYSTEM_STATE: "system state (0x211)",
    FrameId.MOTION_STATE: "motion state (0x221)",
    FrameId.WHEEL_ODOMETRY: "wheel odometry (0x311)",
    FrameId.IMU_ACCEL: "IMU acceleration (0x321)",
    FrameId.IMU_GYRO: "IMU gyro (0x322)",
    FrameId.IMU_EULER: "IMU yaw/pitch/roll (0x323)",
}


@runtime_checkable
class ViewSource(Protocol):
    """Where ``observe()`` gets its four cardinal views.

    ``capture`` may move the robot in place (a single forward camera turns four times:
    use ``robot.rotate_for_view(±1)``, which does not count as a navigation action, and
    report the turns in ``Views.turns_used``); it must return the views in the order
    front, right, back, left with ``Views.pose`` = the odometry pose they were taken at.
    The synthetic source for the emulator is
    :class:`maconav.robots.views.SyntheticViewSource`; a camera source (OpenCV
    on the DaBai's UVC colour stream) plugs in here. ``capture_front`` returns the front
    view alone without turning (the on-demand view policy); ``panorama_turns`` says how
    many turns ``capture`` costs.
    """

    panorama_turns: int

    def capture(self, robot: LimoSerialRobot) -> Views: ...

    def capture_front(self, robot: LimoSerialRobot) -> Views: ...


class LimoSerialClient:
    """The serial link to a Limo base: reader thread, latest feedback, commands, watchdog.

    Implements :class:`~maconav.robots.motion.MotionBase`. ``serial_factory`` builds
    the port (default: ``serial.Serial``); tests may pass their own.
    """

    def __init__(
        self,
        port: str,
        *,
        baudrate: int = BAUDRATE,
        max_age_s: float = 0.25,
        watchdog_s: float = 0.3,
        connect_timeout_s: float = 2.0,
        low_battery_v: float = 10.0,
        wheelbase_m: float = 0.2,
        max_steering_rad: float = 0.488,
        serial_factory: Callable[..., Any] | None = None,
    ) -> None:
        self.port = port
        self.max_age_s = max_age_s
        self.watchdog_s = watchdog_s
        self.low_battery_v = low_battery_v
        self.wheelbase_m = wheelbase_m
        self.max_steering_rad = max_steering_rad
        self.decoder = FrameDecoder()
        self._lock = threading.Lock()
        self._write_lock = threading.Lock()
        self._latest: dict[int, tuple[Any, float]] = {}
        self._odometry = DeadReckoning()
        self._distance: float | None = None
        self._yaw: float | None = None
        self._fault: BaseException | None = None
        self._closing = threading.Event()
        self._closed = False
        self._warned: set[str] = set()
        #: (monotonic time, command) of every motion command written (or attempted)
        self.commands_sent: deque[tuple[float, MotionCommand]] = deque(maxlen=2000)
        self.last_command: MotionCommand | None = None
        self._last_command_t = -math.inf
        #: how often the watchdog had to stop a stalled control loop
        self.watchdog_stops = 0
        self._serial = self._open(port, baudrate, serial_factory)
        self._reader = threading.Thread(target=self._read_loop, name=f"limo-reader {port}",
                                        daemon=True)
        self._watchdog = threading.Thread(target=self._watch, name=f"limo-watchdog {port}",
                                          daemon=True)
        self._reader.start()
        try:
            self.enable_serial_control()
            self.wait_for_feedback(connect_timeout_s)
        except BaseException:
            self.close()
            raise
        self._watchdog.start()

    # -- opening --------------------------------------------------------------------------

    @staticmethod
    def _open(port: str, baudrate: int, factory: Callable[..., Any] | None) -> Any:
        if factory is None:
            try:
                import serial  # pyserial
            except ImportError as exc:  # pragma: no cover - depends on the install
                raise RobotError("the Limo serial adapter needs pyserial: "
                                 "pip install 'maconav[limo]'") from exc
            factory = serial.Serial
        try:
            link = factory(port=port, baudrate=baudrate, bytesize=8, parity="N", stopbits=1,
                           timeout=0.05, write_timeout=0.2, exclusive=True)
        except Exception as exc:
            raise RobotError(
                f"cannot open the Limo serial port {port}: {exc} (is it the right device, "
                "and is no other process — e.g. the vendor's limo_base node — using it?)"
            ) from exc
        try:
            link.reset_input_buffer()
        except Exception:  # noqa: BLE001 - a pty may not support it; stale bytes resync
            pass
        return link

    def enable_serial_control(self) -> None:
        self._write(encode(EnableSerialControl(1)))

    def wait_for_feedback(self, timeout_s: float) -> None:
        """Block (sleeping) until every feedback stream has arrived and the base reports
        serial control; RobotError naming what is missing otherwise."""
        deadline = time.monotonic() + timeout_s
        resent = time.monotonic()
        while True:
            self.check_alive()
            missing = [name for fid, name in _STREAM_NAMES.items() if fid not in self._latest]
            state = self.system_state(required=False)
            serial_ok = state is not None and state.control_mode == ControlMode.SERIAL
            if not missing and serial_ok:
                return
            now = time.monotonic()
            if now > deadline:
                if missing:
                    raise RobotError(
                        f"no feedback from the Limo on {self.port} within {timeout_s:.1f} s: "
                        f"missing {', '.join(missing)} (is the base on, the cable in, the "
                        f"baud rate {BAUDRATE}?); decoder: {self.decoder.stats.frames} frames, "
                        f"{self.decoder.stats.checksum_errors} checksum errors")
                raise RobotError(
                    "the Limo did not accept serial control (it reports control mode "
                    f"{state.control_mode if state else '?'}): release the remote control "
                    "and try again")
            if not serial_ok and now - resent > 0.25:
                self.enable_serial_control()
                resent = now
            time.sleep(0.02)

    # -- the reader thread ----------------------------------------------------------------

    def _read_loop(self) -> None:
        link = self._serial
        try:
            while not self._closing.is_set():
                chunk = link.read(max(1, link.in_waiting))  # blocks up to the timeout
                if not chunk:
                    continue
                now = time.monotonic()
                frames = self.decoder.feed(chunk)
                if frames:
                    with self._lock:
                        for frame in frames:
                            self._on_frame(frame, now)
        except BaseException as exc:  # noqa: BLE001 - surfaced by the next call
            if not self._closing.is_set():
                self._fault = exc
                log.error("Limo reader on %s stopped: %r", self.port, exc)
                self._try_zero()

    def _on_frame(self, frame: Any, now: float) -> None:
        self._latest[frame.frame_id] = (frame, now)
        if isinstance(frame, WheelOdometry):
            self._distance = frame.mean_m
        elif isinstance(frame, ImuEuler):
            self._yaw = frame.yaw_rad
        else:
            return
        if self._distance is not None and self._yaw is not None:
            self._odometry.update(self._distance, self._yaw)

    @property
    def reader_alive(self) -> bool:
        return self._reader.is_alive()

    def check_alive(self) -> None:
        """RobotError if the link failed (reader died, port closed)."""
        if self._fault is not None:
            raise RobotError(f"the Limo link on {self.port} failed: "
                             f"{type(self._fault).__name__}: {self._fault}") from self._fault
        if self._closed:
            raise RobotError(f"the Limo link on {self.port} is closed")
        if not self._reader.is_alive():
            raise RobotError(f"the Limo reader thread on {self.port} is not running")

    # -- feedback -------------------------------------------------------------------------

    def latest(self, frame_id: int) -> tuple[Any, float] | None:
        """The newest frame of ``frame_id`` and its arrival time (monotonic)."""
        with self._lock:
            return self._latest.get(frame_id)

    def fresh(self, frame_id: int, max_age_s: float | None = None) -> Any:
        """The newest frame of ``frame_id``; RobotError naming the stream if stale."""
        self.check_alive()
        limit = self.max_age_s if max_age_s is None else max_age_s
        entry = self.latest(frame_id)
        name = _STREAM_NAMES.get(FrameId(frame_id), hex(frame_id))
        if entry is None:
            raise RobotError(f"stale feedback: no {name} frame received yet")
        age = time.monotonic() - entry[1]
        if age > limit:
            raise RobotError(f"stale feedback: the last {name} frame is {age:.2f} s old "
                             f"(limit {limit:.2f} s)")
        return entry[0]

    def system_state(self, required: bool = True) -> SystemState | None:
        if not required:
            entry = self.latest(FrameId.SYSTEM_STATE)
            return entry[0] if entry else None
        return self.fresh(FrameId.SYSTEM_STATE)

    def motion_mode(self) -> MotionMode:
        state = self.system_state()
        assert state is not None
        try:
            return MotionMode(state.motion_mode)
        except ValueError as exc:
            raise RobotError(f"the base reports an unknown motion mode {state.motion_mode}") \
                from exc

    def check_health(self) -> SystemState:
        """RobotError on fatal error bits or a flat battery; warns once on warnings."""
        state = self.system_state()
        assert state is not None
        if state.error_bits & int(FATAL_ERRORS):
            raise RobotError(f"the Limo reports errors: {describe_errors(state.error_bits)} "
                             f"(battery {state.battery_v:.1f} V); refusing to drive")
        if state.battery_v < self.low_battery_v:
            raise RobotError(f"the Limo battery is at {state.battery_v:.1f} V (below "
                             f"{self.low_battery_v:.1f} V); charge it before driving")
        warnings = state.error_bits & ~int(FATAL_ERRORS)
        if warnings and describe_errors(warnings) not in self._warned:
            self._warned.add(describe_errors(warnings))
            log.warning("Limo warning: %s", describe_errors(warnings))
        if state.control_mode != ControlMode.SERIAL:
            self.enable_serial_control()
        return state

    def pose(self) -> Pose:
        self.check_alive()
        with self._lock:
            if not self._odometry.ready:
                raise RobotError("no odometry yet: wheel odometry and IMU yaw frames needed")
            return self._odometry.pose()

    def reset_pose(self) -> Pose:
        """Make the present position the odometry origin (θ = 0 along the present heading)."""
        self.fresh(FrameId.WHEEL_ODOMETRY)
        self.fresh(FrameId.IMU_EULER)
        with self._lock:
            assert self._distance is not None and self._yaw is not None
            self._odometry.reset(self._distance, self._yaw)
            return self._odometry.pose()

    # -- MotionBase -----------------------------------------------------------------------

    def odometry(self) -> OdometrySample:
        odom = self.latest(FrameId.WHEEL_ODOMETRY)
        euler = self.latest(FrameId.IMU_EULER)
        self.check_alive()
        if odom is None or euler is None:
            raise RobotError("stale feedback: no wheel odometry or IMU yaw frame yet")
        state = self.fresh(FrameId.SYSTEM_STATE, max(self.max_age_s, 0.5))
        if state.error_bits & int(FATAL_ERRORS):
            raise RobotError(f"the Limo reports errors: {describe_errors(state.error_bits)}")
        return OdometrySample(distance_m=odom[0].mean_m, yaw_rad=euler[0].yaw_rad,
                              stamp_s=odom[1], yaw_stamp_s=euler[1])

    def send_velocity(self, linear_mps: float, angular_radps: float) -> None:
        """Stream one command, in the form the base's motion mode needs."""
        entry = self.latest(FrameId.SYSTEM_STATE)
        mode = entry[0].motion_mode if entry else MotionMode.DIFFERENTIAL
        if mode == MotionMode.ACKERMANN:
            if abs(linear_mps) > 1e-3:
                steer = math.atan(self.wheelbase_m * angular_radps / linear_mps)
            else:
                steer = 0.0
            steer = max(-self.max_steering_rad, min(self.max_steering_rad, steer))
            command = MotionCommand.from_si(linear_mps=linear_mps, steering_rad=steer)
        else:
            command = MotionCommand.from_si(linear_mps=linear_mps, angular_radps=angular_radps)
        self.send(command)

    def send(self, command: MotionCommand) -> None:
        now = time.monotonic()
        self.last_command = command
        self._last_command_t = now
        self.commands_sent.append((now, command))
        self._write(encode(command))

    def stop(self) -> None:
        self.send(MotionCommand())

    def _write(self, data: bytes) -> None:
        with self._write_lock:
            try:
                self._serial.write(data)
            except Exception as exc:
                if self._fault is None and not self._closing.is_set():
                    self._fault = exc
                raise RobotError(f"cannot write to the Limo on {self.port}: {exc}") from exc

    def _try_zero(self) -> None:
        """Best effort: command zero velocity; never raises."""
        try:
            now = time.monotonic()
            command = MotionCommand()
            self.last_command = command
            self._last_command_t = now
            self.commands_sent.append((now, command))
            with self._write_lock:
                self._serial.write(encode(command))
        except BaseException:  # noqa: BLE001 - the link may be gone; nothing else to do
            pass

    # -- watchdog -------------------------------------------------------------------------

    def _watch(self) -> None:
        """Stop the base when non-zero commands stop coming (the host side stalled)."""
        period = min(0.05, self.watchdog_s / 3)
        while not self._closing.wait(period):
            command = self.last_command
            if command is None or command.is_zero and command.steering_mrad == 0:
                continue
            stalled = time.monotonic() - self._last_command_t
            if stalled > self.watchdog_s:
                self.watchdog_stops += 1
                log.warning("Limo watchdog: no command for %.2f s while moving; stopping",
                            stalled)
                self._try_zero()

    # -- closing --------------------------------------------------------------------------

    def close(self) -> None:
        """Stop the base (best effort), stop the threads and close the port. Idempotent."""
        if self._closed:
            return
        self._try_zero()
        self._closing.set()
        self._closed = True
        for thread in (self._reader, self._watchdog):
            if thread.is_alive() and thread is not threading.current_thread():
                thread.join(timeout=1.0)
        try:
            self._serial.close()
        except Exception:  # noqa: BLE001
            pass


class LimoSerialRobot(DrivenRobot):
    """The Robot protocol on an AgileX Limo over its serial port.

    ``LimoSerialRobot("/dev/ttyTHS1", step_m=0.25, view_source=...)``. Driver gains and
    limits can be overridden with ``driver_options`` (see
    :class:`~maconav.robots.motion.ClosedLoopDriver`); link options with
    ``client_options`` (see :class:`LimoSerialClient`).
    """

    NO_VIEWS = ("pass view_source=... (the emulator's SyntheticViewSource, or a camera "
                "source implementing ViewSource)")

    def __init__(
        self,
        port: str,
        step_m: float = 0.25,
        *,
        view_source: ViewSource | None = None,
        rate_hz: float = 25.0,
        driver_options: dict[str, Any] | None = None,
        client_options: dict[str, Any] | None = None,
    ) -> None:
        if not 20.0 <= rate_hz <= 50.0:
            raise ValueError(f"stream commands at 20–50 Hz, got {rate_hz}")
        client = LimoSerialClient(port, **(client_options or {}))
        options = {"max_age_s": client.max_age_s, **(driver_options or {})}
        driver = ClosedLoopDriver(client, step_m=step_m, rate_hz=rate_hz, **options)
        super().__init__(client, driver, step_m, view_source)

    def _check_link(self) -> None:
        self.client.check_alive()

    def _in_ackermann(self) -> bool:
        return bool(self.client.motion_mode() is MotionMode.ACKERMANN)

    def _stop_link(self) -> None:
        try:
            if self.client._fault is None and not self.client._closed:
                self.client.stop()
        except Exception:  # noqa: BLE001 - closing must not fail; the client retries zero
            log.debug("no zero command on close: the link is gone", exc_info=True)


__all__ = ["ErrorBits", "LimoSerialClient", "LimoSerialRobot", "ViewSource"]
