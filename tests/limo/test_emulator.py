"""The pty emulator on its own: feedback rates, kinematics per mode, timeout, faults."""

from __future__ import annotations

import math
import os
import select
import signal
import subprocess
import sys
import time

import pytest

from maconav.robots.limo.emulator import LimoEmulator
from maconav.robots.limo.protocol import (
    FEEDBACK_IDS,
    EnableSerialControl,
    ErrorBits,
    ImuEuler,
    MotionCommand,
    MotionMode,
    SystemState,
    WheelOdometry,
)
from maconav.robots.views import World, WorldObject

from .conftest import RawClient, open_world


def latest(frames, cls):
    return [f for f in frames if isinstance(f, cls)][-1]


def test_all_feedback_at_50_hz(emulator, raw) -> None:
    raw.read_for(0.1)  # drop what queued before we opened
    frames = raw.read_for(0.5)
    counts = {fid: sum(f.frame_id == fid for f in frames) for fid in FEEDBACK_IDS}
    assert all(22 <= n <= 28 for n in counts.values()), counts
    assert raw.decoder.stats.checksum_errors == 0
    state = latest(frames, SystemState)
    assert state.motion_mode == MotionMode.DIFFERENTIAL and state.control_mode == 0
    assert state.battery_v == pytest.approx(12.1)


def test_commands_need_serial_control_and_respect_acceleration(emulator, raw) -> None:
    raw.send(MotionCommand.from_si(1.0, 0.0))
    raw.read_for(0.2)
    assert emulator.ground_truth()[:2] == pytest.approx((7.5, 7.5))  # ignored: no control
    raw.send(EnableSerialControl())
    t0 = time.monotonic()
    raw.send(MotionCommand.from_si(1.0, 0.0))
    raw.read_for(0.1)
    x, _, _ = emulator.ground_truth()
    elapsed = time.monotonic() - t0
    # at most ½·a·t² with a = 3 m/s²
    assert 0 < x - 7.5 <= 0.5 * 3.0 * elapsed**2 + 1e-3
    assert latest(raw.read_for(0.05), SystemState).control_mode == 1


def test_command_timeout_stops_the_base(emulator, raw) -> None:
    raw.send(EnableSerialControl())
    raw.send(MotionCommand.from_si(0.3, 0.0))
    raw.read_for(0.3)
    moving = emulator.ground_truth()[0]
    assert moving > 7.5
    raw.read_for(0.5)  # the command is now older than 0.5 s
    a = emulator.ground_truth()[0]
    raw.read_for(0.2)
    assert emulator.ground_truth()[0] == pytest.approx(a, abs=1e-6)


def test_differential_turns_in_place_and_reports_odometry(emulator, raw) -> None:
    raw.send(EnableSerialControl())
    for _ in range(10):
        raw.send(MotionCommand.from_si(0.0, 1.0))
        raw.read_for(0.04)
    frames = raw.read_for(0.05)
    x, y, yaw = emulator.ground_truth()
    assert (x, y) == pytest.approx((7.5, 7.5))
    assert yaw > 0.2
    odom = latest(frames, WheelOdometry)
    assert odom.right_mm > 0 > odom.left_mm and abs(odom.left_mm + odom.right_mm) <= 2
    # the IMU yaw is offset (power-on heading) and signed
    euler = latest(frames, ImuEuler)
    assert math.isclose(euler.yaw_cdeg / 100, math.degrees(yaw) + 137.0, abs_tol=3.0)


def test_ackermann_cannot_turn_in_place() -> None:
    with LimoEmulator(world=open_world(), mode=MotionMode.ACKERMANN) as emu:
        raw = RawClient(emu.path)
        raw.send(EnableSerialControl())
        for _ in range(10):
            raw.send(MotionCommand.from_si(0.0, 1.0))  # angular is not an Ackermann input
            raw.read_for(0.04)
        assert emu.ground_truth() == pytest.approx((7.5, 7.5, 0.0))
        for _ in range(15):
            raw.send(MotionCommand.from_si(0.3, 0.0, steering_rad=0.3))
            raw.read_for(0.04)
        x, y, yaw = emu.ground_truth()
        assert x > 7.5 and y > 7.5 and yaw > 0.05  # turns only while rolling
        assert latest(raw.read_for(0.05), SystemState).motion_mode == MotionMode.ACKERMANN
        raw.close()


def test_mecanum_strafes() -> None:
    with LimoEmulator(world=open_world(), mode=MotionMode.MECANUM) as emu:
        raw = RawClient(emu.path)
        raw.send(EnableSerialControl())
        for _ in range(10):
            raw.send(MotionCommand.from_si(0.0, 0.0, lateral_mps=0.3))
            raw.read_for(0.04)
        x, y, _ = emu.ground_truth()
        assert abs(x - 7.5) < 1e-3 and y > 7.55
        raw.close()


def test_obstacles_stall_the_wheels() -> None:
    world = World(cols=8, rows=5, start=(2, 2, 0), objects=(WorldObject("box", "red", 4, 2),))
    with LimoEmulator(world=world) as emu:
        raw = RawClient(emu.path)
        raw.send(EnableSerialControl())
        for _ in range(25):
            raw.send(MotionCommand.from_si(0.3, 0.0))
            raw.read_for(0.04)
        x, _, _ = emu.ground_truth()
        odom = latest(raw.read_for(0.05), WheelOdometry)
        # the box's square starts at 0.875 m; the robot (radius 0.1 m) stops short of it
        assert 0.76 < x < 0.776
        assert abs(odom.mean_m - (x - 0.5)) < 0.002  # no wheel slip: odometry agrees
        raw.close()


def test_faults(emulator, raw) -> None:
    raw.send(EnableSerialControl())
    emulator.faults.frozen_imu = True
    raw.read_for(0.06)
    for _ in range(8):
        raw.send(MotionCommand.from_si(0.0, 1.5))
        raw.read_for(0.04)
    yaws = {f.yaw_cdeg for f in raw.read_for(0.1) if isinstance(f, ImuEuler)}
    assert len(yaws) == 1 and emulator.ground_truth()[2] > 0.2  # turned, IMU says not
    emulator.faults.frozen_imu = False
    emulator.faults.low_battery = True
    emulator.faults.error_bits = int(ErrorBits.MOTOR_3)
    state = latest(raw.read_for(0.06), SystemState)
    assert state.battery_v == pytest.approx(9.6)
    assert state.errors == ErrorBits.BATTERY_LOW_FAULT | ErrorBits.MOTOR_3
    emulator.faults.drop_probability = 0.5
    raw.read_for(0.05)
    n = len(raw.read_for(0.5))
    assert 45 < n < 105  # ≈ 150 × 0.5
    emulator.faults.silent = True
    raw.read_for(0.05)
    assert raw.read_for(0.2) == []
    emulator.faults.silent = False
    emulator.faults.drop_probability = 0.0
    emulator.faults.noise_bytes = 64
    emulator.faults.noise_interval_s = 0.25
    frames = raw.read_for(0.6)
    assert emulator.stats.noise_bytes >= 2 * 64
    assert len(frames) >= 165  # nearly all 180 still decode


def test_disconnect_hangs_up_the_line(emulator, raw) -> None:
    raw.read_for(0.05)
    emulator.disconnect()
    deadline = time.monotonic() + 1.0
    while time.monotonic() < deadline:  # drain what was queued, then the line is dead
        ready, _, _ = select.select([raw.fd], [], [], 0.1)
        if not ready:
            continue
        try:
            if os.read(raw.fd, 4096) == b"":
                break  # EOF: hung up
        except BlockingIOError:
            continue
        except OSError:
            break  # EIO: hung up
    else:
        pytest.fail("the line did not hang up")


def test_main_prints_the_pty_path_and_stops_on_ctrl_c() -> None:
    proc = subprocess.Popen([sys.executable, "-m", "maconav.robots.limo.emulator"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        path = proc.stdout.readline().strip()
        assert path.startswith("/dev/pts/") and os.path.exists(path)
        raw = RawClient(path)
        assert any(isinstance(f, SystemState) for f in raw.read_for(0.2))
        raw.close()
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=5) == 0
        assert "Ctrl-C" in proc.stderr.read()
    finally:
        if proc.poll() is None:
            proc.kill()
