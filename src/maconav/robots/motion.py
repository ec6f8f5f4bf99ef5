"""Closed-loop discrete primitives for a real mobile base (Limo serial, rosbridge, yours).

A base only has to stream velocities and report odometry (:class:`MotionBase`); the
:class:`ClosedLoopDriver` turns that into the paper's actions:

- ``forward()``: drive δ on the mean wheel distance, holding the heading on IMU yaw,
  with an acceleration ramp up and a √(2·a·d) slowing ramp down that anticipates one
  command period of latency; once settled, creep to correct what is left (up to
  ``corrections`` times). Consecutive forwards aim at absolute along-track goals. No
  progress for ``blocked_timeout_s`` → ``BLOCKED`` (and, by default, back to where it
  started so the pose stays on the δ-lattice) instead of hanging.
- ``turn(+1 | -1)``: ±90° on IMU yaw towards an ABSOLUTE target heading that is kept
  across turns and forwards, so turn errors do not add up; no yaw progress for
  ``blocked_timeout_s`` raises RobotError (a frozen IMU, a stuck robot).
- ``stop()``: zero velocity, then wait until the wheels are still.

Commands are streamed at ``rate_hz`` on a deadline schedule (no busy waiting);
every tick checks that feedback is fresh (stale feedback → :class:`RobotError`
naming what is stale). Any exception (Ctrl-C included) sends zero velocity before it
propagates. ``clock`` and ``sleep`` are injectable so tests can run on simulated time.

:class:`DeadReckoning` integrates (distance, yaw) samples into the odometry-frame
:class:`~maconav.types.Pose` the agents see (origin and θ = 0 at reset).

>>> wrap_angle(3 * math.pi / 2) == -math.pi / 2
True
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

from maconav.robots.base import RobotError
from maconav.types import OutcomeStatus, Pose


def wrap_angle(angle: float) -> float:
    """``angle`` wrapped to [-π, π)."""
    return (angle + math.pi) % (2 * math.pi) - math.pi


def unwrap_angle(previous: float, wrapped: float) -> float:
    """The continuous angle nearest ``previous`` that equals ``wrapped`` modulo 2π."""
    return previous + wrap_angle(wrapped - previous)


@dataclass(frozen=True)
class OdometrySample:
    """One feedback sample of a base.

    ``distance_m``: cumulative mean wheel distance (left + right) / 2, metres;
    ``yaw_rad``: IMU yaw, wrapped or unwrapped, counter-clockwise; ``stamp_s``: the
    driver's clock (``time.monotonic`` by default) when the wheel sample arrived;
    ``yaw_stamp_s``: when the yaw sample arrived, if it comes from another stream.
    """

    distance_m: float
    yaw_rad: float
    stamp_s: float
    yaw_stamp_s: float | None = None


@runtime_checkable
class MotionBase(Protocol):
    """What a driver needs from a base. ``odometry()`` may raise RobotError itself."""

    def send_velocity(self, linear_mps: float, angular_radps: float) -> None: ...

    def odometry(self) -> OdometrySample: ...

    def stop(self) -> None: ...


@dataclass(frozen=True)
class MotionResult:
    """What one primitive achieved: status, distance along the heading, yaw change."""

    status: OutcomeStatus
    travelled_m: float
    turned_rad: float
    heading_error_rad: float
    duration_s: float


class ClosedLoopDriver:
    """MoveForward δ / Turn ±90° / Stop over a :class:`MotionBase`.

    Gains and limits suit a Limo-sized differential base (≈ 0.3 m/s, ≈ 1 rad/s).
    """

    def __init__(
        self,
        base: MotionBase,
        step_m: float = 0.25,
        rate_hz: float = 25.0,
        *,
        max_linear: float = 0.4,
        min_linear: float = 0.02,
        linear_accel: float = 1.0,
        max_angular: float = 1.5,
        min_angular: float = 0.1,
        angular_accel: float = 4.0,
        heading_gain: float = 2.5,
        max_heading_correction: float = 0.5,
        distance_tolerance_m: float = 0.0015,
        yaw_tolerance_rad: float = math.radians(0.3),
        blocked_timeout_s: float = 1.0,
        progress_epsilon_m: float = 0.004,
        progress_epsilon_rad: float = math.radians(0.5),
        max_age_s: float = 0.25,
        settle_timeout_s: float = 1.5,
        retreat_on_block: bool = True,
        decel_fraction: float = 0.6,
        lead_s: float | None = None,
        corrections: int = 2,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        if not 1.0 <= rate_hz <= 200.0:
            raise ValueError(f"rate_hz must be in [1, 200], got {rate_hz}")
        if step_m <= 0:
            raise ValueError(f"step_m must be positive, got {step_m}")
        self.base = base
        self.step_m = step_m
        self.period_s = 1.0 / rate_hz
        self.max_linear = max_linear
        self.min_linear = min_linear
        self.linear_accel = linear_accel
        self.max_angular = max_angular
        self.min_angular = min_angular
        self.angular_accel = angular_accel
        self.heading_gain = heading_gain
        self.max_heading_correction = max_heading_correction
        self.distance_tolerance_m = distance_tolerance_m
        self.yaw_tolerance_rad = yaw_tolerance_rad
        self.blocked_timeout_s = blocked_timeout_s
        self.progress_epsilon_m = progress_epsilon_m
        self.progress_epsilon_rad = progress_epsilon_rad
        self.max_age_s = max_age_s
        self.settle_timeout_s = settle_timeout_s
        self.retreat_on_block = retreat_on_block
        self.decel_fraction = decel_fraction
        #: command-to-motion latency the ramps anticipate (default one command period)
        self.lead_s = self.period_s if lead_s is None else lead_s
        self.corrections = corrections
        self.clock = clock
        self.sleep = sleep
        #: the absolute heading the robot should hold (base yaw frame, unwrapped)
        self.target_yaw: float | None = None
        self._last_yaw: float | None = None
        #: the along-track goal of the last forward (None after a turn)
        self._along_goal: float | None = None

    # -- public primitives ----------------------------------------------------------------

    def reset_heading(self) -> None:
        """Take the present yaw as the heading reference (call at episode reset)."""
        sample = self.sample()
        self.target_yaw = self._yaw(sample)
        self._along_goal = None

    def forward(self, distance_m: float | None = None) -> MotionResult:
        """Drive ``distance_m`` (default δ) ahead, holding the target heading."""
        distance = self.step_m if distance_m is None else distance_m
        return self._guarded(lambda: self._forward(distance))

    def turn(self, direction: int) -> MotionResult:
        """Turn 90° left (``+1``) or right (``-1``) to the next absolute heading."""
        if direction not in (1, -1):
            raise ValueError(f"direction must be +1 (left) or -1 (right), got {direction}")
        return self._guarded(lambda: self._turn(direction))

    def stop(self) -> None:
        """Send zero velocity and wait (bounded) until the wheels are still."""
        self._guarded(self._halt)

    def sample(self) -> OdometrySample:
        """A fresh feedback sample, or RobotError naming the stale stream."""
        sample = self.base.odometry()
        now = self.clock()
        age = now - sample.stamp_s
        if age > self.max_age_s:
            raise RobotError(
                f"stale feedback: the last wheel odometry sample is {age:.2f} s old "
                f"(limit {self.max_age_s:.2f} s)")
        if sample.yaw_stamp_s is not None and now - sample.yaw_stamp_s > self.max_age_s:
            raise RobotError(
                f"stale feedback: the last IMU yaw sample is {now - sample.yaw_stamp_s:.2f} s "
                f"old (limit {self.max_age_s:.2f} s)")
        return sample

    # -- internals ------------------------------------------------------------------------

    def _yaw(self, sample: OdometrySample) -> float:
        yaw = sample.yaw_rad if self._last_yaw is None else unwrap_angle(
            self._last_yaw, sample.yaw_rad)
        self._last_yaw = yaw
        return yaw

    def _guarded(self, body: Callable[[], MotionResult | None]) -> MotionResult:
        try:
            return body()  # type: ignore[return-value]
        except BaseException:
            try:
                self.base.send_velocity(0.0, 0.0)
                self.base.stop()
            except BaseException:  # noqa: BLE001 - the original error matters more
                pass
            raise

    def _ticks(self) -> Iterator[None]:
        """Yield once per period on a deadline schedule (sleeps, never spins)."""
        next_tick = self.clock()
        while True:
            yield
            next_tick += self.period_s
            delay = next_tick - self.clock()
            if delay > 0:
                self.sleep(delay)
            else:  # we fell behind (a slow host): restart the schedule from now
                next_tick = self.clock()

    def _target(self, yaw: float) -> float:
        if self.target_yaw is None:
            self.target_yaw = yaw
        return self.target_yaw

    def _forward(self, distance: float) -> MotionResult:
        t0 = self.clock()
        sample = self.sample()
        start_d, start_yaw = sample.distance_m, self._yaw(sample)
        target_yaw = self._target(start_yaw)
        # consecutive forwards aim at absolute along-track goals, so residuals do not add up
        base = self._along_goal if self._along_goal is not None else start_d
        if abs(base - start_d) > self.distance_tolerance_m * 4:
            base = start_d
        goal = base + distance
        status = self._drive_to(goal, target_yaw, t0)
        self._halt()
        if status is OutcomeStatus.BLOCKED:
            self._along_goal = None
            if self.retreat_on_block:  # back to the lattice point it started from
                self._along_goal = base
                self._correct_distance(base, target_yaw)
        else:
            self._along_goal = goal
            self._correct_distance(goal, target_yaw)
        end = self.sample()
        yaw = self._yaw(end)
        return MotionResult(status=status, travelled_m=end.distance_m - start_d,
                            turned_rad=yaw - start_yaw,
                            heading_error_rad=wrap_angle(yaw - target_yaw),
                            duration_s=self.clock() - t0)

    def _correct_distance(self, goal: float, target_yaw: float) -> None:
        """Creep back or on until the settled distance is within tolerance."""
        for _ in range(self.corrections + 1):
            if abs(goal - self.sample().distance_m) <= self.distance_tolerance_m:
                return
            self._drive_to(goal, target_yaw, self.clock(), allow_block=True)
            self._halt()

    def _drive_to(self, goal_d: float, target_yaw: float, t0: float,
                  allow_block: bool = False) -> OutcomeStatus:
        """Drive along the heading until the mean wheel distance reaches ``goal_d``."""
        sample = self.sample()
        sign = 1.0 if goal_d >= sample.distance_m else -1.0
        total = abs(goal_d - sample.distance_m)
        deadline = t0 + 3.0 + 3.0 * total / max(self.min_linear, 1e-3)
        best_remaining, best_at = total, self.clock()
        speed = 0.0
        decel = self.decel_fraction * self.linear_accel
        for _ in self._ticks():
            sample = self.sample()
            now = self.clock()
            yaw = self._yaw(sample)
            remaining = sign * (goal_d - sample.distance_m)
            # what the command latency will still add once we stop commanding
            # stop when the latency-predicted remainder is within half a tick of travel
            if remaining - speed * (self.lead_s + 0.5 * self.period_s) <= 0.0:
                break
            if remaining < best_remaining - self.progress_epsilon_m:
                best_remaining, best_at = remaining, now
            elif now - best_at > self.blocked_timeout_s:
                if allow_block:
                    break
                return OutcomeStatus.BLOCKED
            if now > deadline:
                raise RobotError(
                    f"MoveForward did not finish in {deadline - t0:.1f} s "
                    f"({remaining:.3f} m to go)")
            slow = math.sqrt(2 * decel * max(remaining - speed * self.lead_s, 0.0))
            speed = min(self.max_linear, slow, speed + self.linear_accel * self.period_s)
            speed = max(speed, self.min_linear)
            correction = self.heading_gain * wrap_angle(target_yaw - yaw)
            correction = max(-self.max_heading_correction,
                             min(self.max_heading_correction, correction))
            self.base.send_velocity(sign * speed, correction)
        self.base.send_velocity(0.0, 0.0)
        return OutcomeStatus.MOVED

    def _turn(self, direction: int) -> MotionResult:
        t0 = self.clock()
        sample = self.sample()
        start_yaw = self._yaw(sample)
        start_d = sample.distance_m
        target = self._target(start_yaw) + direction * math.pi / 2
        self.target_yaw = target
        self._along_goal = None
        self._rotate_to(target, t0)
        self._halt()
        for _ in range(self.corrections):
            if abs(wrap_angle(target - self._yaw(self.sample()))) <= self.yaw_tolerance_rad:
                break
            self._rotate_to(target, self.clock())
            self._halt()
        end = self.sample()
        yaw = self._yaw(end)
        return MotionResult(status=OutcomeStatus.TURNED, travelled_m=end.distance_m - start_d,
                            turned_rad=yaw - start_yaw, heading_error_rad=wrap_angle(yaw - target),
                            duration_s=self.clock() - t0)

    def _rotate_to(self, target: float, t0: float) -> None:
        """Rotate in place until the IMU yaw reaches the absolute ``target``."""
        total = abs(wrap_angle(target - self._yaw(self.sample())))
        deadline = t0 + 3.0 + 3.0 * total / max(self.min_angular, 1e-3)
        best_error, best_at = total, t0
        rate = 0.0
        decel = self.decel_fraction * self.angular_accel
        for _ in self._ticks():
            sample = self.sample()
            now = self.clock()
            error = wrap_angle(target - self._yaw(sample))
            if abs(error) - rate * (self.lead_s + 0.5 * self.period_s) <= 0.0:
                break
            if abs(error) < best_error - self.progress_epsilon_rad:
                best_error, best_at = abs(error), now
            elif now - best_at > self.blocked_timeout_s:
                raise RobotError(
                    f"turn made no progress for {now - best_at:.1f} s "
                    f"({math.degrees(error):.1f}° to go): the IMU yaw is not changing "
                    "(frozen IMU?) or the robot is stuck")
            if now > deadline:
                raise RobotError(f"turn did not finish in {deadline - t0:.1f} s "
                                 f"({math.degrees(error):.1f}° to go)")
            slow = math.sqrt(2 * decel * max(abs(error) - rate * self.lead_s, 0.0))
            rate = min(self.max_angular, slow, rate + self.angular_accel * self.period_s)
            rate = max(rate, self.min_angular)
            self.base.send_velocity(0.0, math.copysign(rate, error))
        self.base.send_velocity(0.0, 0.0)

    def _halt(self) -> None:
        """Stream zero velocity until two consecutive samples show no motion."""
        start = self.clock()
        previous = self.sample()
        still = 0
        for _ in self._ticks():
            self.base.send_velocity(0.0, 0.0)
            sample = self.sample()
            moved = abs(sample.distance_m - previous.distance_m) > 1e-4 or abs(
                wrap_angle(sample.yaw_rad - previous.yaw_rad)) > 1e-4
            if sample.stamp_s > previous.stamp_s:
                still = 0 if moved else still + 1
                previous = sample
            if still >= 2 or self.clock() - start > self.settle_timeout_s:
                break


class DeadReckoning:
    """Integrates (mean wheel distance, yaw) samples into the odometry-frame pose.

    Origin (0, 0) and θ = 0 at :meth:`reset`; θ counter-clockwise, wrapped to (-π, π].
    Thread-safe enough for one writer and many readers (the pose is one tuple).
    """

    def __init__(self) -> None:
        self._origin: tuple[float, float] | None = None  # (distance, yaw) at reset
        self._last: tuple[float, float] | None = None  # (distance, unwrapped yaw)
        self._xy: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def ready(self) -> bool:
        return self._origin is not None

    def reset(self, distance_m: float, yaw_rad: float) -> None:
        self._origin = (distance_m, yaw_rad)
        self._last = (distance_m, yaw_rad)
        self._xy = (0.0, 0.0, 0.0)

    def update(self, distance_m: float, yaw_rad: float) -> None:
        if self._origin is None or self._last is None:
            self.reset(distance_m, yaw_rad)
            return
        last_d, last_yaw = self._last
        yaw = unwrap_angle(last_yaw, yaw_rad)
        mid = 0.5 * (last_yaw + yaw) - self._origin[1]
        step = distance_m - last_d
        x, y, _ = self._xy
        self._xy = (x + step * math.cos(mid), y + step * math.sin(mid), yaw - self._origin[1])
        self._last = (distance_m, yaw)

    def pose(self) -> Pose:
        x, y, theta = self._xy
        wrapped = -wrap_angle(-theta)  # (-π, π]: a half turn reads +π
        return Pose(x=round(x, 6) + 0.0, y=round(y, 6) + 0.0, theta=round(wrapped, 6) + 0.0)
