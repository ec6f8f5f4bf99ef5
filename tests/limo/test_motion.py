"""ClosedLoopDriver on simulated time: a kinematic base integrated by the fake sleep."""

from __future__ import annotations

import math

import pytest

from maconav.robots.base import RobotError
from maconav.robots.motion import (
    ClosedLoopDriver,
    DeadReckoning,
    OdometrySample,
    unwrap_angle,
    wrap_angle,
)
from maconav.types import OutcomeStatus


class SimBase:
    """A differential base on simulated time with acceleration limits and 1 mm / 0.01° feedback
    quantised at 50 Hz. ``wall`` (metres ahead of the start) stops the wheels."""

    def __init__(self, wall: float | None = None, latency_s: float = 0.02) -> None:
        self.t = 0.0
        self.x = self.y = self.yaw = 0.0
        self.dist = 0.0
        self.v = self.w = 0.0
        self.cmd = (0.0, 0.0)
        self.wall = wall
        self.sent: list[tuple[float, float]] = []
        self.frozen_imu = False
        self.stale = False
        self._fb = OdometrySample(0.0, 0.0, 0.0)
        self._next_fb = 0.0

    def clock(self) -> float:
        return self.t

    def sleep(self, dt: float) -> None:
        assert dt >= 0
        end = self.t + dt
        while self.t < end - 1e-12:
            h = min(0.002, end - self.t)
            self._integrate(h)
            self.t += h
            if self.t >= self._next_fb and not self.stale:
                yaw = self._fb.yaw_rad if self.frozen_imu else round(
                    math.degrees(wrap_angle(self.yaw)), 2)
                self._fb = OdometrySample(round(self.dist, 3), math.radians(yaw)
                                          if not self.frozen_imu else yaw, self.t)
                self._next_fb += 0.02

    def _integrate(self, h: float) -> None:
        lin, ang = self.cmd
        dv = max(-1.0 * h, min(1.0 * h, lin - self.v))
        dw = max(-4.0 * h, min(4.0 * h, ang - self.w))
        self.v += dv
        self.w += dw
        nx = self.x + self.v * h * math.cos(self.yaw)
        if self.wall is not None and nx > self.wall:
            self.v = 0.0
            return
        self.dist += self.v * h
        self.x = nx
        self.y += self.v * h * math.sin(self.yaw)
        self.yaw += self.w * h

    def send_velocity(self, linear_mps: float, angular_radps: float) -> None:
        self.cmd = (linear_mps, angular_radps)
        self.sent.append(self.cmd)

    def odometry(self) -> OdometrySample:
        return self._fb

    def stop(self) -> None:
        self.send_velocity(0.0, 0.0)


def driver(base: SimBase, **kw) -> ClosedLoopDriver:
    d = ClosedLoopDriver(base, step_m=0.25, rate_hz=25, clock=base.clock, sleep=base.sleep, **kw)
    base.sleep(0.05)
    d.reset_heading()
    return d


def test_forward_steps_are_accurate_and_do_not_drift() -> None:
    base = SimBase()
    d = driver(base)
    for i in range(1, 11):
        result = d.forward()
        assert result.status is OutcomeStatus.MOVED
        assert abs(result.travelled_m - 0.25) < 0.005
        assert abs(base.x - 0.25 * i) < 0.01
    assert abs(base.y) < 0.01
    assert base.sent[-1] == (0.0, 0.0)


def test_turns_hold_absolute_targets() -> None:
    base = SimBase()
    d = driver(base)
    for i in range(1, 9):
        result = d.turn(1 if i % 3 else -1)
        assert result.status is OutcomeStatus.TURNED
        assert abs(abs(result.turned_rad) - math.pi / 2) < math.radians(1)
    # 8 turns: +1 +1 -1 +1 +1 -1 +1 +1 = net +4 quarter turns
    assert abs(wrap_angle(base.yaw - 4 * math.pi / 2)) < math.radians(1)


def test_blocked_forward_returns_blocked_and_retreats() -> None:
    base = SimBase(wall=0.1)
    d = driver(base)
    result = d.forward()
    assert result.status is OutcomeStatus.BLOCKED
    assert abs(base.x) < 0.01  # backed up to where it started
    assert base.sent[-1] == (0.0, 0.0)


def test_stale_feedback_raises_and_stops() -> None:
    base = SimBase()
    d = driver(base)
    base.stale = True
    with pytest.raises(RobotError, match="stale feedback: the last wheel odometry"):
        d.forward()
    assert base.sent[-1] == (0.0, 0.0)


def test_stale_yaw_is_named() -> None:
    class YawStale(SimBase):
        def odometry(self) -> OdometrySample:
            s = self._fb
            return OdometrySample(s.distance_m, s.yaw_rad, s.stamp_s, yaw_stamp_s=-1.0)

    base = YawStale()
    d = ClosedLoopDriver(base, clock=base.clock, sleep=base.sleep)
    base.sleep(0.05)
    with pytest.raises(RobotError, match="IMU yaw"):
        d.turn(1)


def test_frozen_imu_turn_raises_instead_of_spinning_forever() -> None:
    base = SimBase()
    d = driver(base)
    base.frozen_imu = True
    with pytest.raises(RobotError, match="frozen IMU"):
        d.turn(-1)
    assert base.sent[-1] == (0.0, 0.0)
    assert base.t < 5


def test_interrupt_sends_zero_first() -> None:
    base = SimBase()
    d = driver(base)
    calls = 0
    real_sleep = base.sleep

    def interrupting_sleep(dt: float) -> None:
        nonlocal calls
        calls += 1
        if calls == 10:
            raise KeyboardInterrupt
        real_sleep(dt)

    d.sleep = interrupting_sleep
    with pytest.raises(KeyboardInterrupt):
        d.forward()
    assert base.sent[-1] == (0.0, 0.0)


def test_dead_reckoning_square() -> None:
    dr = DeadReckoning()
    dr.reset(10.0, 1.0)
    d = 10.0
    for k in range(4):
        d += 1.0
        dr.update(d, 1.0 + k * math.pi / 2)
        dr.update(d, 1.0 + (k + 1) * math.pi / 2)
    pose = dr.pose()
    assert abs(pose.x) < 1e-6 and abs(pose.y) < 1e-6 and abs(pose.theta) < 1e-6


def test_unwrap() -> None:
    assert unwrap_angle(3.1, -3.1) == pytest.approx(2 * math.pi - 3.1)
