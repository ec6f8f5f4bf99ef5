"""RosbridgeRobot through real websockets (roslibpy) against the local test server."""

from __future__ import annotations

import math
import socket
import threading
import time

import numpy as np
import pytest

from maconav.robots.base import Robot, RobotError
from maconav.robots.camera import decode_image
from maconav.robots.rosbridge import RosbridgeRobot
from maconav.robots.rosbridge_server import RosbridgeTestServer, heading_hue
from maconav.types import Action, OutcomeStatus, Views

from .conftest import (
    BRISK,
    BRISK_BASE,
    FAST,
    FAST_BASE,
    angle_deg,
    make_robot,
    make_server,
    needs,
    relative,
)


def view_hue(png: bytes) -> int:
    """The hue (OpenCV 0..179) at the centre of a synthetic camera frame."""
    import cv2

    rgb = decode_image(png)
    h, w, _ = rgb.shape
    patch = rgb[h // 2 - 10:h // 2 + 10, w // 2 - 10:w // 2 + 10]
    hsv = cv2.cvtColor(np.ascontiguousarray(patch), cv2.COLOR_RGB2HSV)
    return int(np.median(hsv[:, :, 0]))


def hue_error(a: int, b: int) -> int:
    return min((a - b) % 180, (b - a) % 180)


def check_views(views: Views, world_yaw: float) -> None:
    """Four views, each facing where its direction says (by the synthetic image hue)."""
    assert [v.direction.value for v in views.views] == ["front", "right", "back", "left"]
    assert views.turns_used == 4
    for view in views.views:
        assert view.rgb_png is not None and view.rgb_png[:8] == b"\x89PNG\r\n\x1a\n"
        assert view.detections == []  # no detector: a real camera detects nothing here
        expected = heading_hue(world_yaw + view.direction.yaw_offset)
        got = view_hue(view.rgb_png)
        assert hue_error(got, expected) <= 3, (view.direction, got, expected)


def run_sequence(srv: RosbridgeTestServer, robot: RosbridgeRobot, n: int) -> dict[str, float]:
    """The serial tests' sequence (tests/limo/test_serial.py): n MoveForward steps and n
    turns, alternating in a zig-zag, measured against the server's ground truth."""
    robot.reset()
    origin = srv.ground_truth()
    worst_step = worst_turn = 0.0
    turns = [Action.TURN_LEFT, Action.TURN_RIGHT, Action.TURN_RIGHT, Action.TURN_LEFT]
    for i in range(n):
        a = srv.ground_truth()
        out = robot.execute(Action.MOVE_FORWARD)
        b = srv.ground_truth()
        assert out.status is OutcomeStatus.MOVED
        step_error = abs(math.hypot(b[0] - a[0], b[1] - a[1]) - 0.25)
        worst_step = max(worst_step, step_error)
        assert step_error < 0.01, f"step {i}: {step_error * 100:.2f} cm off 0.25 m"
        action = turns[i % 4]
        out = robot.execute(action)
        c = srv.ground_truth()
        assert out.status is OutcomeStatus.TURNED
        expected = 90.0 if action is Action.TURN_LEFT else -90.0
        turn_error = abs(angle_deg(c[2] - b[2]) - expected)
        worst_turn = max(worst_turn, turn_error)
        assert turn_error < 1.0, f"turn {i}: {turn_error:.2f}° off {expected}°"
    reported = robot.pose()
    truth = relative(origin, srv.ground_truth())
    pos_error = math.hypot(reported.x - truth.x, reported.y - truth.y)
    yaw_error = abs(angle_deg(reported.theta - truth.theta))
    print(f"\nrosbridge: {n} steps + {n} turns: worst step error {worst_step * 100:.2f} cm, "
          f"worst turn error {worst_turn:.2f}°, final pose error {pos_error * 100:.3f} cm / "
          f"{yaw_error:.3f}° (ground truth {truth.x:.3f}, {truth.y:.3f}, "
          f"{math.degrees(truth.theta):.1f}°)")
    assert pos_error < 0.02 and yaw_error < 2.0
    return {"worst_step_cm": worst_step * 100, "worst_turn_deg": worst_turn,
            "final_pos_cm": pos_error * 100, "final_yaw_deg": yaw_error}


@pytest.mark.parametrize("gains", [
    "brisk", pytest.param("fast", marks=pytest.mark.slow),
    pytest.param("default", marks=pytest.mark.slow)])
def test_twenty_steps_and_twenty_turns(gains) -> None:
    driver = {"brisk": BRISK, "fast": FAST, "default": {}}[gains]
    base = {"brisk": BRISK_BASE, "fast": FAST_BASE,
            "default": dict(linear_accel=1.5, angular_accel=6.0, max_angular=3.0)}[gains]
    # the /odom heading drifts 5 % in turns (skid-steer wheels): the IMU must be used
    rate = 25.0 if gains == "default" else 50.0  # the defaults, all of them
    with make_server(odom_yaw_scale=0.95, **base) as srv, make_robot(
            srv, driver_options=driver, rate_hz=rate,
            client_options={"image_topic": None}) as robot:
        assert isinstance(robot, Robot)
        started = time.monotonic()
        run_sequence(srv, robot, 20)
        elapsed = time.monotonic() - started
        print(f"({gains} gains at {rate:.0f} Hz: 40 primitives in {elapsed:.1f} s, "
              f"{robot.client.odom_messages} /odom and {robot.client.imu_messages} /imu "
              "messages)")


def test_connection_drop_mid_move_is_a_clear_error(server) -> None:
    with make_robot(server) as robot:
        robot.reset()
        dropped: list[float] = []

        def drop() -> None:
            time.sleep(0.3)
            dropped.append(time.monotonic())
            server.drop()

        threading.Thread(target=drop).start()
        with pytest.raises(RobotError, match="rosbridge connection .* was lost") as info:
            robot.execute(Action.MOVE_FORWARD)
        detected = time.monotonic() - dropped[0]
        print(f"\nconnection drop detected after {detected * 1000:.0f} ms: {info.value}")
        assert detected < 0.5
        assert any(v > 0 for _, v, _ in robot.client.commands_sent)  # it was moving
        with pytest.raises(RobotError, match="was lost"):
            robot.pose()
        robot.close()  # quiet, although no zero can be sent any more
        assert not robot.client.closed_with_zero
    # the zero could not reach it: the base's own command timeout stops it
    a = server.ground_truth()
    while time.monotonic() - dropped[0] < 2.0:
        time.sleep(0.05)
        b = server.ground_truth()
        if b == pytest.approx(a, abs=1e-7):
            break
        a = b
    stopped = time.monotonic() - dropped[0]
    print(f"the base stopped {stopped:.2f} s after the drop (its 0.5 s command timeout)")
    assert stopped < 1.2


def test_silent_link_mid_move_is_stale_feedback(server) -> None:
    with make_robot(server) as robot:
        robot.reset()
        cut: list[float] = []

        def silence() -> None:
            time.sleep(0.3)
            cut.append(time.monotonic())
            server.faults.silent = True

        threading.Thread(target=silence).start()
        # a silent link starves every topic: whichever the watchdog finds stale first
        with pytest.raises(RobotError, match="stale feedback: the last /(odom|imu) message"):
            robot.execute(Action.MOVE_FORWARD)
        detected = time.monotonic() - cut[0]
        print(f"\nsilent link detected after {detected * 1000:.0f} ms")
        assert detected < 0.5
        assert robot.client.last_command == (0.0, 0.0)  # a zero was the last word sent


def test_close_sends_a_zero_twist_and_ends_the_client(server) -> None:
    robot = make_robot(server)
    robot.reset()
    for _ in range(10):  # moving, as if interrupted mid-step
        robot.client.send_velocity(0.3, 0.2)
        time.sleep(0.02)
    n = len(server.cmd_log)
    robot.close()
    time.sleep(0.1)
    assert robot.client.closed_with_zero
    assert len(server.cmd_log) > n and server.last_command() == (0.0, 0.0)
    deadline = time.monotonic() + 2.0
    while server.client_count and time.monotonic() < deadline:
        time.sleep(0.02)
    assert server.client_count == 0 and not robot.client.ros.is_connected
    assert not robot.client._watchdog.is_alive()
    robot.close()  # idempotent
    with pytest.raises(RobotError, match="closed"):
        robot.pose()
    with pytest.raises(RobotError, match="closed"):
        robot.client.send_velocity(0.1, 0.0)
    time.sleep(0.3)
    assert server.last_command() == (0.0, 0.0)  # nothing after the final zero


def test_ctrl_c_mid_move_stops(server) -> None:
    with make_robot(server, client_options={"image_topic": None}) as robot:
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
        assert any(v > 0 for _, v, _ in server.cmd_log)
        assert server.last_command() == (0.0, 0.0)


def test_several_clients_in_one_process(server) -> None:
    # twisted's reactor runs once per process: closing a client must not stop it
    def threads() -> list[str]:  # but the server's image-encoding executor
        return sorted(t.name for t in threading.enumerate() if not t.name.startswith("asyncio"))

    with make_robot(server, client_options={"image_topic": None}):
        pass
    before = threads()  # the reactor thread is up now
    for _ in range(3):
        with make_robot(server, client_options={"image_topic": None}) as robot:
            assert robot.reset() is not None
    a = make_robot(server, client_options={"image_topic": None})
    b = make_robot(server, client_options={"image_topic": None})
    try:
        assert server.client_count == 2
        a.reset()
        b.reset()
    finally:
        a.close()
        b.close()
    with make_robot(server) as robot:
        robot.reset()
        robot.client.frames.grab()  # images still flow to a fresh client
    assert threads() == before  # no thread left behind by a client


def test_no_server_is_a_clear_error_quickly() -> None:
    needs("roslibpy", "the rosbridge adapter")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # nothing listens here once closed
    t0 = time.monotonic()
    with pytest.raises(RobotError, match="cannot connect to rosbridge at ws://127.0.0.1"):
        RosbridgeRobot("127.0.0.1", port, client_options={"connect_timeout_s": 0.5})
    assert time.monotonic() - t0 < 1.5


def test_missing_odometry_names_the_topic(server) -> None:
    server.faults.muted = {"/odom"}
    with pytest.raises(RobotError, match=r"no /odom message within 0.5 s .*publishes: .*/odom"):
        make_robot(server, client_options={"feedback_timeout_s": 0.5})


def test_frozen_imu_fails_a_turn(server) -> None:
    with make_robot(server, client_options={"image_topic": None},
                    driver_options={**BRISK, "blocked_timeout_s": 0.4}) as robot:
        robot.reset()
        server.faults.frozen_imu = True
        t0 = time.monotonic()
        with pytest.raises(RobotError, match="frozen IMU"):
            robot.execute(Action.TURN_LEFT)
        assert time.monotonic() - t0 < 1.0
        assert robot.client.last_command == (0.0, 0.0)


def test_ackermann_mode_refuses_turns(server) -> None:
    server.faults.motion_mode = 1
    with make_robot(server, client_options={"image_topic": None}) as robot:
        time.sleep(0.15)  # a /limo_status message at 10 Hz
        robot.reset()
        with pytest.raises(RobotError, match="Ackermann mode, which cannot turn in place"):
            robot.execute(Action.TURN_RIGHT)


def test_low_battery_refuses_to_drive(server) -> None:
    server.faults.battery_v = 9.2
    with make_robot(server, client_options={"image_topic": None}) as robot:
        time.sleep(0.15)
        with pytest.raises(RobotError, match="battery of 9.2 V"):
            robot.reset()


def test_stuck_wheels_report_blocked(server) -> None:
    with make_robot(server, client_options={"image_topic": None},
                    driver_options={**BRISK, "blocked_timeout_s": 0.4}) as robot:
        robot.reset()
        server.faults.stuck = True
        out = robot.execute(Action.MOVE_FORWARD)
        assert out.status is OutcomeStatus.BLOCKED
        assert math.hypot(out.pose.x, out.pose.y) < 0.01


def test_without_imu_the_odometry_yaw_is_used() -> None:
    # /odom under-reports turns by 10 %: without an IMU the robot over-turns by 10 %
    with make_server(odom_yaw_scale=0.9) as srv, make_robot(
            srv, client_options={"imu_topic": None, "image_topic": None}) as robot:
        robot.reset()
        a = srv.ground_truth()
        out = robot.execute(Action.TURN_LEFT)
        turned = angle_deg(srv.ground_truth()[2] - a[2])
        assert abs(math.degrees(out.pose.theta) - 90) < 1.0
        assert turned == pytest.approx(100, abs=1.5)


def test_watchdog_stops_a_stalled_host(server) -> None:
    with make_robot(server, client_options={"image_topic": None}) as robot:
        robot.reset()
        robot.client.send_velocity(0.2, 0.0)  # ... and then the host stalls
        time.sleep(0.45)
        assert robot.client.watchdog_stops >= 1
        assert server.last_command() == (0.0, 0.0)


def test_protocol_errors(server) -> None:
    with pytest.raises(ValueError, match="20–50 Hz"):
        RosbridgeRobot("127.0.0.1", server.port, rate_hz=10.0)
    with make_robot(server, client_options={"image_topic": None}) as robot:
        with pytest.raises(RobotError, match="reset"):
            robot.pose()
        with pytest.raises(RobotError, match="no view source"):
            robot.reset()
            robot.observe()
        robot.execute(Action.STOP)
        assert robot.execute(Action.MOVE_FORWARD).status is OutcomeStatus.EPISODE_OVER


def test_conformance_check_passes(server) -> None:
    checker = pytest.importorskip("maconav.robots.checker")
    robot = make_robot(server)
    captured: list[tuple[Views, float]] = []
    source = robot.view_source

    class Recording:
        def capture(self, r):
            world = server.ground_truth()[2]
            views = source.capture(r)
            captured.append((views, world))
            return views

    robot.view_source = Recording()
    report = checker.check_robot(robot, distance_tolerance=0.01, angle_tolerance_deg=1.0,
                                 deterministic=False)  # a real base is not back at its start
    print(f"\nrosbridge check: forward {report.forward_m:.4f} m, left "
          f"{report.turn_left_deg:.2f}°, right {report.turn_right_deg:.2f}°, "
          f"{report.view_turns} view turns")
    assert report.forward_status == "moved" and report.view_turns == 4
    assert not robot.client.ros.is_connected  # the check closed it
    (views, world), = captured
    check_views(views, world)


def test_a_box_in_the_world_blocks_the_step() -> None:
    from maconav.robots.views import World, WorldObject

    world = World(cols=6, rows=5, start=(2, 2, 0), objects=(WorldObject("box", "red", 3, 2),))
    with make_server(world=world, start=None) as srv, make_robot(
            srv, client_options={"image_topic": None},
            driver_options={**BRISK, "blocked_timeout_s": 0.4}) as robot:
        robot.reset()
        out = robot.execute(Action.MOVE_FORWARD)
        assert out.status is OutcomeStatus.BLOCKED
        assert math.hypot(out.pose.x, out.pose.y) < 0.01  # back on the lattice point
        assert srv.last_command() == (0.0, 0.0)


@pytest.mark.slow
def test_chain_episode_over_rosbridge() -> None:
    """The rule-based stack drives RosbridgeRobot unchanged (synthetic views)."""
    from maconav.config import RunConfig
    from maconav.eval.ablation_rows import get_ablation
    from maconav.master import Phase
    from maconav.robots.views import SyntheticViewSource, demo_world

    world = demo_world()
    with make_server(world=world, start=None) as srv, make_robot(
            srv, view_source=SyntheticViewSource(world),
            client_options={"image_topic": None}) as robot:
        robot.reset()
        master = get_ablation("full").build(RunConfig(), step=0.25)
        started = time.monotonic()
        record = master.run_episode(
            robot, "go to the red chair, then go to the blue box, then go to the green plant")
        actions = [s.action.value for s in record.steps]
        print(f"\nrosbridge episode: {record.final_phase} ({record.reason}) after "
              f"{len(actions)} actions in {time.monotonic() - started:.1f} s")
        assert record.final_phase == Phase.DONE.value, record.reason
        assert record.subtasks_done == [0, 1, 2]
        x, y, yaw = srv.ground_truth()
        plant = next(o for o in world.objects if o.label == "plant")
        fx, fy = x + 0.25 * math.cos(yaw), y + 0.25 * math.sin(yaw)
        assert math.hypot(fx - plant.i * 0.25, fy - plant.j * 0.25) < 0.05


def test_the_front_view_costs_no_turn(server) -> None:
    with make_robot(server) as robot:
        robot.reset()
        before = server.ground_truth()[2]
        views = robot.observe_front()
        after = server.ground_truth()[2]
        assert robot.panorama_turns == 4 and robot.view_turns == 0
    assert [v.direction.value for v in views.views] == ["front"] and views.turns_used == 0
    assert abs(angle_deg(after - before)) < 0.5
    assert hue_error(view_hue(views.views[0].rgb_png), heading_hue(before)) <= 3
