"""A fake Limo base on a pseudo-terminal, speaking the real serial protocol.

:class:`LimoEmulator` opens a pty (``os.openpty``), and one thread integrates the
velocity commands it receives (acceleration limits, per-mode kinematics: Ackermann
cannot turn in place), drops to zero 0.5 s after the last command, and sends all six
feedback frames at 50 Hz. ``emulator.faults`` switches line-noise bursts, dropped
frames, a frozen IMU, a silent line, low battery and error bits on and off while it
runs; :meth:`LimoEmulator.disconnect` closes the line like a pulled cable.

The emulator owns the ground truth (:meth:`LimoEmulator.ground_truth`, world frame).
The robot adapter never sees it: it reads the pty like a real serial port.

The room is a :class:`maconav.robots.views.World` (collisions); the robot's views come
from :class:`maconav.robots.views.SyntheticViewSource`, which computes what is visible
from the robot's ODOMETRY pose — never from the emulator's ground truth.

Run it standalone with ``python -m maconav.robots.limo.emulator`` (or
``maconav limo-emulator``): it prints the pty path and runs until Ctrl-C.
"""

from __future__ import annotations

import argparse
import math
import os
import random
import select
import signal
import sys
import threading
import time
import tty
from collections import Counter, deque
from collections.abc import Sequence
from dataclasses import dataclass, field

from maconav.robots.limo.protocol import (
    ControlMode,
    EnableSerialControl,
    ErrorBits,
    Frame,
    FrameDecoder,
    ImuAccel,
    ImuEuler,
    ImuGyro,
    MotionCommand,
    MotionMode,
    MotionState,
    SystemState,
    WheelOdometry,
    encode,
)
from maconav.robots.views import World, demo_world
from maconav.types import Pose


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


def _clamp16(value: float) -> int:
    return int(max(-32768, min(32767, round(value))))


# --------------------------------------------------------------------------- the base


@dataclass
class Faults:
    """Switches read by the emulator thread on every tick (set them at any time)."""

    noise_bytes: int = 0
    """Bytes of random line noise injected every ``noise_interval_s`` (0 = off)."""
    noise_interval_s: float = 1.0
    drop_probability: float = 0.0
    """Each feedback frame is lost with this probability."""
    frozen_imu: bool = False
    """IMU frames keep coming but their values stop changing."""
    silent: bool = False
    """The base sends nothing (a cut RX wire); the port stays open."""
    low_battery: bool = False
    """Battery reads 9.6 V with the low-battery fault bit."""
    error_bits: int = 0
    """Extra error bits reported in the system state (see ``ErrorBits``)."""


@dataclass
class EmulatorStats:
    ticks: int = 0
    sent_by_id: Counter[int] = field(default_factory=Counter)
    dropped_frames: int = 0
    noise_bytes: int = 0
    overflow_bytes: int = 0
    commands: int = 0


class LimoEmulator:
    """A Limo base on a pty. Use as a context manager, or ``start()`` / ``close()``."""

    def __init__(
        self,
        world: World | None = None,
        mode: MotionMode = MotionMode.DIFFERENTIAL,
        *,
        rate_hz: float = 50.0,
        command_timeout_s: float = 0.5,
        linear_accel: float = 2.0,
        angular_accel: float = 8.0,
        max_linear: float = 1.0,
        max_angular: float = 3.0,
        max_steering_rad: float = 0.488,
        steering_rate: float = 3.0,
        wheelbase_m: float = 0.2,
        track_m: float = 0.172,
        robot_radius_m: float = 0.1,
        imu_yaw_offset_deg: float = 137.0,
        battery_v: float = 12.1,
        seed: int = 0,
    ) -> None:
        self.world = world
        self.mode = MotionMode(mode)
        self.period_s = 1.0 / rate_hz
        self.command_timeout_s = command_timeout_s
        self.linear_accel = linear_accel
        self.angular_accel = angular_accel
        self.max_linear = max_linear
        self.max_angular = max_angular
        self.max_steering = max_steering_rad
        self.steering_rate = steering_rate
        self.wheelbase = wheelbase_m
        self.track = track_m
        self.robot_radius = robot_radius_m
        self.imu_offset = math.radians(imu_yaw_offset_deg)
        self.battery_v = battery_v
        self.faults = Faults()
        self.stats = EmulatorStats()
        #: (monotonic time, command) of every motion command received, newest last
        self.commands: deque[tuple[float, MotionCommand]] = deque(maxlen=10000)
        self._rng = random.Random(seed)
        self._lock = threading.Lock()
        x, y, yaw = world.start_pose() if world is not None else (0.0, 0.0, 0.0)
        self._x, self._y, self._yaw = x, y, yaw
        self._v = self._w = self._vy = self._steer = 0.0
        self._left = self._right = 0.0
        self._blocked = False
        self._serial_control = False
        self._cmd = MotionCommand()
        self._cmd_t = -math.inf
        self._frozen_euler: ImuEuler | None = None
        self._frozen_gyro: ImuGyro | None = None
        self._count = 0
        self._master: int | None = None
        self._slave: int | None = None
        self.path = ""
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._wake_r, self._wake_w = -1, -1
        self._disconnect = threading.Event()
        self._disconnected = threading.Event()
        self.error: BaseException | None = None

    # -- lifecycle ------------------------------------------------------------------------

    def start(self) -> str:
        """Open the pty and start the base; returns the path to open (``/dev/pts/N``)."""
        if self._thread is not None:
            return self.path
        master, slave = os.openpty()
        tty.setraw(slave)  # no echo, no line discipline, until a client configures it
        os.set_blocking(master, False)
        self._master, self._slave = master, slave
        self.path = os.ttyname(slave)
        self._wake_r, self._wake_w = os.pipe()
        self._t = time.monotonic()
        self._thread = threading.Thread(target=self._run, name="limo-emulator", daemon=True)
        self._thread.start()
        return self.path

    def close(self) -> None:
        """Stop the thread and close the pty (idempotent)."""
        self._stop.set()
        if self._wake_w >= 0:
            try:
                os.write(self._wake_w, b"x")
            except OSError:
                pass
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self._close_pty()
        for fd in (self._wake_r, self._wake_w):
            if fd >= 0:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self._wake_r = self._wake_w = -1

    def disconnect(self, timeout_s: float = 1.0) -> None:
        """Pull the cable: close the pty so the client's reads fail (the base keeps
        integrating and stops on its own command timeout). Returns once it is closed."""
        if self._thread is None or not self._thread.is_alive():
            self._close_pty()
            return
        self._disconnect.set()
        os.write(self._wake_w, b"d")
        self._disconnected.wait(timeout_s)

    def _close_pty(self) -> None:
        for name in ("_master", "_slave"):
            fd = getattr(self, name)
            if fd is not None:
                try:
                    os.close(fd)
                except OSError:
                    pass
                setattr(self, name, None)
        self._disconnected.set()

    def __enter__(self) -> LimoEmulator:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- inspection (tests only: this is the ground truth) -------------------------------

    def ground_truth(self) -> tuple[float, float, float]:
        """(x, y, yaw) of the robot in the world frame; yaw in (-π, π]."""
        with self._lock:
            return (self._x, self._y, _wrap(self._yaw))

    def ground_truth_relative(self, origin: tuple[float, float, float]) -> Pose:
        """The ground-truth pose in the frame of ``origin`` (e.g. the pose at reset)."""
        x, y, yaw = self.ground_truth()
        ox, oy, oyaw = origin
        dx, dy = x - ox, y - oy
        c, s = math.cos(oyaw), math.sin(oyaw)
        return Pose(x=c * dx + s * dy, y=-s * dx + c * dy, theta=_wrap(yaw - oyaw))

    @property
    def serial_control(self) -> bool:
        return self._serial_control

    @property
    def last_command(self) -> MotionCommand | None:
        return self.commands[-1][1] if self.commands else None

    @property
    def blocked(self) -> bool:
        """Did the last integration step hit an obstacle?"""
        return self._blocked

    def teleport(self, x: float, y: float, yaw: float) -> None:
        with self._lock:
            self._x, self._y, self._yaw = x, y, yaw

    # -- the thread -----------------------------------------------------------------------

    def _run(self) -> None:
        decoder = FrameDecoder()
        next_tick = time.monotonic()
        next_noise = next_tick + self.faults.noise_interval_s
        try:
            while not self._stop.is_set():
                timeout = max(0.0, next_tick - time.monotonic())
                master = self._master
                fds = [self._wake_r] + ([master] if master is not None else [])
                readable, _, _ = select.select(fds, [], [], timeout)
                now = time.monotonic()
                if self._wake_r in readable:
                    os.read(self._wake_r, 64)
                if self._disconnect.is_set() and master is not None:
                    self._close_pty()
                    master = None
                with self._lock:
                    self._advance(now)
                if master is not None and master in readable:
                    try:
                        chunk = os.read(master, 4096)
                    except (BlockingIOError, InterruptedError):
                        chunk = b""
                    except OSError:  # the client side went away; keep running
                        chunk = b""
                    for frame in decoder.feed(chunk):
                        self._command(frame, now)
                if now >= next_tick:
                    noise = 0
                    if self.faults.noise_bytes and now >= next_noise:
                        noise = self.faults.noise_bytes
                        next_noise = now + self.faults.noise_interval_s
                    elif not self.faults.noise_bytes:
                        next_noise = now  # the first burst comes as soon as it is on
                    self._emit(noise)
                    next_tick += self.period_s
                    if next_tick < now - 0.5:  # badly late (a stalled machine): resync
                        next_tick = now + self.period_s
        except BaseException as exc:  # noqa: BLE001 - kept for the test that reads it
            self.error = exc
            raise

    def _command(self, frame: Frame, now: float) -> None:
        with self._lock:
            if isinstance(frame, EnableSerialControl):
                self._serial_control = bool(frame.enable)
            elif isinstance(frame, MotionCommand):
                self.stats.commands += 1
                self.commands.append((now, frame))
                if self._serial_control:
                    self._cmd, self._cmd_t = frame, now

    def _advance(self, now: float) -> None:
        """Integrate the kinematics from the last call up to ``now`` (2 ms sub-steps)."""
        dt = now - self._t
        self._t = now
        while dt > 1e-9:
            h = min(0.002, dt)
            self._integrate(h, now)
            dt -= h

    def _integrate(self, h: float, now: float) -> None:
        cmd = self._cmd if now - self._cmd_t <= self.command_timeout_s else MotionCommand()
        if self.faults.low_battery or self.faults.error_bits & int(_FATAL):
            cmd = MotionCommand()  # the base's own protection
        v_target = max(-self.max_linear, min(self.max_linear, cmd.linear_mps))
        self._v += max(-self.linear_accel * h, min(self.linear_accel * h, v_target - self._v))
        if self.mode is MotionMode.ACKERMANN:
            steer_target = max(-self.max_steering, min(self.max_steering, cmd.steering_rad))
            step = self.steering_rate * h
            self._steer += max(-step, min(step, steer_target - self._steer))
            self._w = self._v * math.tan(self._steer) / self.wheelbase
            self._vy = 0.0
        else:
            w_target = max(-self.max_angular, min(self.max_angular, cmd.angular_radps))
            self._w += max(-self.angular_accel * h, min(self.angular_accel * h,
                                                         w_target - self._w))
            vy_target = cmd.lateral_mps if self.mode is MotionMode.MECANUM else 0.0
            self._vy += max(-self.linear_accel * h, min(self.linear_accel * h,
                                                         vy_target - self._vy))
            self._steer = 0.0
        yaw = self._yaw + self._w * h
        mid = self._yaw + 0.5 * self._w * h
        nx = self._x + (self._v * math.cos(mid) - self._vy * math.sin(mid)) * h
        ny = self._y + (self._v * math.sin(mid) + self._vy * math.cos(mid)) * h
        if self.world is not None and self.world.clearance(nx, ny) < self.robot_radius \
                and self.world.clearance(nx, ny) < self.world.clearance(self._x, self._y):
            # pushing into an obstacle: the wheels stall (no slip, so odometry agrees)
            self._blocked = True
            self._v = self._vy = 0.0
            if self.mode is MotionMode.ACKERMANN:
                self._w = 0.0
            nx, ny = self._x, self._y
            yaw = self._yaw + (self._w * h if self.mode is not MotionMode.ACKERMANN else 0.0)
        else:
            self._blocked = False
        self._x, self._y, self._yaw = nx, ny, yaw
        moved = self._v if not self._blocked else 0.0
        self._left += (moved - self._w * self.track / 2) * h
        self._right += (moved + self._w * self.track / 2) * h

    def _feedback(self) -> list[Frame]:
        with self._lock:
            faults = self.faults
            errors = faults.error_bits
            battery = self.battery_v
            if faults.low_battery:
                battery = 9.6
                errors |= int(ErrorBits.BATTERY_LOW_FAULT)
            imu_yaw = math.degrees(_wrap(self._yaw + self.imu_offset))
            euler = ImuEuler.from_degrees(imu_yaw)
            gyro = ImuGyro(0, 0, _clamp16(math.degrees(self._w) * 100))
            if faults.frozen_imu:
                self._frozen_euler = self._frozen_euler or euler
                self._frozen_gyro = self._frozen_gyro or gyro
                euler, gyro = self._frozen_euler, self._frozen_gyro
            else:
                self._frozen_euler = self._frozen_gyro = None
            control = ControlMode.SERIAL if self._serial_control else ControlMode.STANDBY
            return [
                SystemState(vehicle_state=2 if errors else 0, control_mode=control,
                            battery_dv=round(battery * 10), error_bits=errors,
                            motion_mode=self.mode),
                MotionState.from_si(self._v, self._w, self._vy, self._steer),
                WheelOdometry(round(self._left * 1000), round(self._right * 1000)),
                ImuAccel(0, 0, 981),
                gyro,
                euler,
            ]

    def _emit(self, noise: int) -> None:
        self.stats.ticks += 1
        if self.faults.silent:
            return
        chunks = []
        for frame in self._feedback():
            if self.faults.drop_probability and \
                    self._rng.random() < self.faults.drop_probability:
                self.stats.dropped_frames += 1
                continue
            chunks.append(encode(frame, count=self._count))
            self._count = (self._count + 1) & 0xFF
            self.stats.sent_by_id[frame.frame_id] += 1
        data = b"".join(chunks)
        if noise:
            cut = self._rng.randrange(len(data) + 1)  # noise may land inside a frame
            garbage = bytes(self._rng.randrange(256) for _ in range(noise))
            data = data[:cut] + garbage + data[cut:]
            self.stats.noise_bytes += noise
        self._write(data)

    def _write(self, data: bytes) -> None:
        master = self._master
        if master is None:
            return
        try:
            written = os.write(master, data)
        except (BlockingIOError, InterruptedError):
            written = 0
        except OSError:
            return
        self.stats.overflow_bytes += len(data) - written


_FATAL = (ErrorBits.BATTERY_LOW_FAULT | ErrorBits.MOTOR_1 | ErrorBits.MOTOR_2
          | ErrorBits.MOTOR_3 | ErrorBits.MOTOR_4 | ErrorBits.DRIVE_STATUS)


# --------------------------------------------------------------------------- entry point


_MODES = {"diff": MotionMode.DIFFERENTIAL, "ackermann": MotionMode.ACKERMANN,
          "mecanum": MotionMode.MECANUM}


def main(argv: Sequence[str] | None = None) -> int:
    """``maconav limo-emulator``: print the pty path, run until Ctrl-C."""
    parser = argparse.ArgumentParser(
        prog="maconav limo-emulator",
        description="A fake AgileX Limo base on a pseudo-terminal, speaking the serial "
                    "protocol (460800 8N1 frames), with the demo room for collisions.")
    parser.add_argument("--mode", choices=sorted(_MODES), default="diff",
                        help="motion mode the base reports (default: diff)")
    parser.add_argument("--no-world", action="store_true",
                        help="an empty plane instead of the demo room (no collisions)")
    parser.add_argument("--noise", type=int, default=0, metavar="BYTES",
                        help="inject BYTES of line noise every second")
    parser.add_argument("--drop", type=float, default=0.0, metavar="P",
                        help="drop each feedback frame with probability P")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    world = None if args.no_world else demo_world()
    emulator = LimoEmulator(world=world, mode=_MODES[args.mode], seed=args.seed)
    emulator.faults.noise_bytes = args.noise
    emulator.faults.drop_probability = args.drop
    def interrupt(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    # Ctrl-C and SIGTERM stop it cleanly, even when started with SIGINT ignored (a
    # background job of a non-interactive shell); only the main thread may do this.
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, interrupt)
        signal.signal(signal.SIGTERM, interrupt)
    path = emulator.start()
    print(path, flush=True)
    room = "an empty plane" if world is None else (
        f"the demo room ({world.cols}×{world.rows} cells of {world.step} m: "
        + ", ".join(f"{o.color} {o.label}" for o in world.objects) + ")")
    print(f"Limo emulator ({args.mode} mode, 50 Hz feedback) on {path}, {room}. "
          f"Ctrl-C to stop.", file=sys.stderr, flush=True)
    try:
        while emulator.error is None:
            time.sleep(0.1)  # a signal may land on the emulator thread: check often
    except KeyboardInterrupt:
        pass
    finally:
        emulator.close()
    if emulator.error is not None:
        print(f"emulator failed: {emulator.error!r}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
