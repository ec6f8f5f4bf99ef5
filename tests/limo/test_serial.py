"""The serial Robot adapter, driven through the real pty against the emulator."""

from __future__ import annotations

import math
import threading
import time

import pytest

from maconav.robots.base import Robot, RobotError
from maconav.robots.limo.emulator import LimoEmulator
from maconav.robots.limo.protocol import FEEDBACK_IDS, ErrorBits, MotionCommand, MotionMode
from maconav.robots.limo.serial import LimoSerialRobot
from maconav.robots.views import SyntheticViewSource, World, WorldObject
from maconav.types import Action, OutcomeStatus

from .conftest import FAST, FAST_BASE, angle_deg, make_robot, needs_pyserial, open_world


def run_sequence(emu: LimoEmulator, robot: LimoSerialRobot, n: int) -> dict[str, float]:
    """n MoveForward steps and n turns (alternating, in a zig-zag), measured against the
    emulator's ground truth; returns the worst errors."""
    robot.reset()
    origin = emu.ground_truth()
    worst_step = worst_turn = 0.0
    turns = [Action.TURN_LEFT, Action.TURN_RIGHT, Action.TURN_RIGHT, Action.TURN_LEFT]
    for i in range(n):
        a = emu.ground_truth()
        out = robot.execute(Action.MOVE_FORWARD)
        b = emu.ground_truth()
        assert out.status is OutcomeStatus.MOVED
        step_error = abs(math.hypot(b[0] - a[0], b[1] - a[1]) - 0.25)
        worst_step = max(worst_step, step_error)
        assert step_error < 0.01, f"step {i}: {step_error * 100:.2f} cm off 0.25 m"
        action = turns[i % 4]
        out = robot.execute(action)
        c = emu.ground_truth()
        assert out.status is OutcomeStatus.TURNED
        expected = 90.0 if action is Action.TURN_LEFT else -90.0
        turn_error = abs(angle_deg(c[2] - b[2]) - expected)
        worst_turn = max(worst_turn, turn_error)
        assert turn_error < 1.0, f"turn {i}: {turn_error:.2f}° off {expected}°"
    reported = robot.pose()
    truth = emu.ground_truth_relative(origin)
    pos_error = math.hypot(reported.x - truth.x, reported.y - truth.y)
    yaw_error = abs(angle_deg(reported.theta - truth.theta))
    figures = {"worst_step_cm": worst_step * 100, "worst_turn_deg": worst_turn,
               "final_pos_cm": pos_error * 100, "final_yaw_deg": yaw_error,
               "distance_m": math.hypot(truth.x, truth.y)}
    print(f"\n{n} steps + {n} turns: worst step error {figures['worst_step_cm']:.2f} cm, "
          f"worst turn error {worst_turn:.2f}°, final pose error "
          f"{figures['final_pos_cm']:.3f} cm / {yaw_error:.3f}° "
          f"(ground truth {truth.x:.3f}, {truth.y:.3f}, {math.degrees(truth.theta):.1f}°)")
    assert pos_error < 0.02 and yaw_error < 2.0
    return figures


def test_steps_and_turns_are_accurate(emulator) -> None:
    with make_robot(emulator) as robot:
        assert isinstance(robot, Robot)
        run_sequence(emulator, robot, 4)


@pytest.mark.slow
@pytest.mark.parametrize("speed", ["fast", "default"])
def test_twenty_steps_and_twenty_turns(speed) -> None:
    base = FAST_BASE if speed == "fast" else {}
    needs_pyserial()
    with LimoEmulator(world=open_world(), **base) as emu:
        options = FAST if speed == "fast" else {}
        with LimoSerialRobot(emu.path, driver_options=options) as robot:
            started = time.monotonic()
            run_sequence(emu, robot, 20)
            print(f"({speed} gains: {time.monotonic() - started:.1f} s)")


def test_line_noise_every_second(emulator) -> None:
    emulator.faults.noise_bytes = 64
    emulator.faults.noise_interval_s = 1.0
    with make_robot(emulator) as robot:
        robot.reset()
        stats = robot.client.decoder.stats
        before = dict(stats.by_id)
        windows = []
        done = threading.Event()

        def watch() -> None:  # per-0.25 s arrivals of every frame type while we drive
            last = dict(stats.by_id)
            while not done.wait(0.25):
                now = dict(stats.by_id)
                windows.append({fid: now.get(fid, 0) - last.get(fid, 0) for fid in FEEDBACK_IDS})
                last = now

        watcher = threading.Thread(target=watch)
        watcher.start()
        started = time.monotonic()
        try:
            while time.monotonic() - started < 2.0:
                assert robot.execute(Action.MOVE_FORWARD).status is OutcomeStatus.MOVED
                assert robot.execute(Action.TURN_LEFT).status is OutcomeStatus.TURNED
        finally:
            done.set()
            watcher.join()
        elapsed = time.monotonic() - started
        counts = {f"0x{fid:03x}": stats.by_id[fid] - before.get(fid, 0) for fid in FEEDBACK_IDS}
        print(f"\nnoise: {emulator.stats.noise_bytes} bytes injected in {elapsed:.1f} s; "
              f"frames per type {counts}; {stats.checksum_errors} checksum errors, "
              f"{stats.dropped_bytes} bytes dropped; worst 0.25 s window "
              f"{min(min(w.values()) for w in windows)} frames of a type")
        assert emulator.stats.noise_bytes >= 2 * 64
        assert all(min(w.values()) >= 8 for w in windows), windows  # 12.5 expected
        assert all(n >= 45 * elapsed for n in counts.values()), counts
        assert robot.client.reader_alive


def test_disconnect_mid_move_is_a_clear_error_within_half_a_second(emulator) -> None:
    with make_robot(emulator) as robot:
        robot.reset()
        pulled = []

        def pull() -> None:
            time.sleep(0.3)
            emulator.disconnect()
            pulled.append(time.monotonic())

        threading.Thread(target=pull).start()
        with pytest.raises(RobotError, match="link .* failed") as info:
            robot.execute(Action.MOVE_FORWARD)
        detected = time.monotonic() - pulled[0]
        print(f"\ndisconnect detected after {detected * 1000:.0f} ms: {info.value}")
        assert detected < 0.5
        assert robot.client.last_command == MotionCommand()  # zero speed, last word
        assert any(not c.is_zero for _, c in robot.client.commands_sent)  # it was moving
        with pytest.raises(RobotError, match="failed"):
            robot.pose()
    # the zero could not reach it: the base's own 0.5 s command timeout stops it
    a = emulator.ground_truth()
    while time.monotonic() - pulled[0] < 1.5:
        time.sleep(0.05)
        b = emulator.ground_truth()
        if b == pytest.approx(a, abs=1e-6):
            break
        a = b
    stopped = time.monotonic() - pulled[0]
    assert stopped < 1.0, f"still moving {stopped:.2f} s after the disconnect"


def test_silent_line_mid_move_stops_the_base(emulator) -> None:
    with make_robot(emulator) as robot:
        robot.reset()
        cut = []

        def silence() -> None:
            time.sleep(0.3)
            emulator.faults.silent = True
            cut.append(time.monotonic())

        threading.Thread(target=silence).start()
        with pytest.raises(RobotError, match="stale feedback: the last wheel odometry"):
            robot.execute(Action.MOVE_FORWARD)
        detected = time.monotonic() - cut[0]
        print(f"\nsilent line detected after {detected * 1000:.0f} ms")
        assert detected < 0.5
        time.sleep(0.05)
        assert emulator.last_command == MotionCommand()  # the base heard the zero


def test_ackermann_refuses_turns() -> None:
    with LimoEmulator(world=open_world(), mode=MotionMode.ACKERMANN, **FAST_BASE) as emu:
        with make_robot(emu) as robot:
            robot.reset()
            with pytest.raises(RobotError, match="Ackermann mode, which cannot turn in place"):
                robot.execute(Action.TURN_LEFT)
            out = robot.execute(Action.MOVE_FORWARD)  # straight lines still work
            assert out.status is OutcomeStatus.MOVED and abs(out.pose.x - 0.25) < 0.01
            assert emu.last_command.angular_mradps == 0  # heading hold by steering


def test_blocked_forward_reports_blocked_and_returns() -> None:
    world = World(cols=6, rows=5, start=(2, 2, 0), objects=(WorldObject("box", "red", 3, 2),))
    with LimoEmulator(world=world, **FAST_BASE) as emu:
        with make_robot(emu) as robot:
            robot.reset()
            out = robot.execute(Action.MOVE_FORWARD)
            assert out.status is OutcomeStatus.BLOCKED
            assert math.hypot(out.pose.x, out.pose.y) < 0.01
            assert emu.last_command == MotionCommand()


def test_watchdog_stops_a_stalled_host(emulator) -> None:
    with make_robot(emulator) as robot:
        robot.reset()
        robot.client.send_velocity(0.2, 0.0)  # ... and then the host stalls
        time.sleep(0.45)
        assert robot.client.watchdog_stops >= 1
        assert emulator.last_command == MotionCommand()


def test_ctrl_c_mid_move_stops(emulator) -> None:
    with make_robot(emulator) as robot:
        robot.reset()
        calls = 0
        real_sleep = robot.driver.sleep

        def sleep(dt: float) -> None:
            nonlocal calls
            calls += 1
            if calls == 8:
                raise KeyboardInterrupt
            real_sleep(dt)

        robot.driver.sleep = sleep
        with pytest.raises(KeyboardInterrupt):
            robot.execute(Action.MOVE_FORWARD)
        time.sleep(0.05)
        assert emulator.last_command == MotionCommand()


def test_frozen_imu_turn_fails_cleanly(emulator) -> None:
    with make_robot(emulator) as robot:
        robot.reset()
        emulator.faults.frozen_imu = True
        with pytest.raises(RobotError, match="frozen IMU"):
            robot.execute(Action.TURN_RIGHT)
        time.sleep(0.05)
        assert emulator.last_command == MotionCommand()


@pytest.mark.parametrize(("fault", "message"), [
    ("low_battery", "battery low fault"),
    ("motor", "motor 1"),
])
def test_base_errors_refuse_motion(emulator, fault, message) -> None:
    with make_robot(emulator) as robot:
        robot.reset()
        if fault == "low_battery":
            emulator.faults.low_battery = True
        else:
            emulator.faults.error_bits = int(ErrorBits.MOTOR_1)
        time.sleep(0.06)
        with pytest.raises(RobotError, match=message):
            robot.execute(Action.MOVE_FORWARD)


def test_exclusive_open_and_missing_feedback(emulator) -> None:
    with make_robot(emulator):
        with pytest.raises(RobotError, match="cannot open the Limo serial port"):
            make_robot(emulator)
    emulator.faults.silent = True
    with pytest.raises(RobotError, match="no feedback from the Limo"):
        LimoSerialRobot(emulator.path, client_options={"connect_timeout_s": 0.3})


def test_close_leaves_it_stopped_and_threads_finish(emulator) -> None:
    robot = make_robot(emulator)
    robot.reset()
    robot.client.send_velocity(0.2, 0.5)
    robot.close()
    robot.close()  # idempotent
    time.sleep(0.05)
    assert emulator.last_command == MotionCommand()
    assert not robot.client.reader_alive and not robot.client._watchdog.is_alive()
    with pytest.raises(RobotError, match="closed"):
        robot.pose()


def test_synthetic_views_follow_odometry_not_ground_truth() -> None:
    world = World(cols=8, rows=6, start=(2, 2, 0),
                  objects=(WorldObject("chair", "red", 5, 2),))
    with LimoEmulator(world=world, **FAST_BASE) as emu:
        source = SyntheticViewSource(world)
        with make_robot(emu, view_source=source) as robot:
            robot.reset()
            front = robot.observe().by_direction(robot.observe().views[0].direction)
            chair = next(d for d in front.detections if d.label == "chair")
            assert chair.forward == pytest.approx(0.75, abs=0.01) and abs(chair.left) < 0.01
            assert (0.25, 0.0) in front.free
            # move the robot behind the adapter's back: odometry does not see it, nor do
            # the synthetic views (they are computed from the odometry pose)
            x, y, yaw = emu.ground_truth()
            emu.teleport(x + 0.25, y, yaw)
            time.sleep(0.05)
            again = robot.observe().views[0]
            assert again.detections == front.detections
            assert not hasattr(robot, "emulator") and not hasattr(source, "emulator")


def test_observe_needs_a_view_source(emulator) -> None:
    with make_robot(emulator) as robot:
        robot.reset()
        with pytest.raises(RobotError, match="no view source"):
            robot.observe()
