"""The rosbridge test server on its own, through a raw websocket client (no roslibpy)."""

from __future__ import annotations

import contextlib
import json
import math
import signal
import subprocess
import sys
import time

import pytest

pytest.importorskip("websockets", reason="the rosbridge test server needs websockets: "
                    "pip install 'maconav[limo]'")

from websockets.exceptions import ConnectionClosed  # noqa: E402
from websockets.sync.client import connect  # noqa: E402

from maconav.robots.rosbridge import quaternion_yaw
from maconav.robots.rosbridge_server import RosbridgeTestServer, wrap

from .conftest import IMU_OFFSET, START


class Raw:
    """A bare rosbridge v2 client: JSON ops over a websocket."""

    def __init__(self, url: str) -> None:
        self._stack = contextlib.ExitStack()
        self.ws = self._stack.enter_context(connect(url, open_timeout=2))

    def send(self, **op) -> None:
        self.ws.send(json.dumps(op))

    def read_for(self, seconds: float) -> list[dict]:
        out = []
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            try:
                out.append(json.loads(self.ws.recv(timeout=left)))
            except TimeoutError:
                break
        return out

    def close(self) -> None:
        self._stack.close()


def on(messages: list[dict], topic: str) -> list[dict]:
    return [m["msg"] for m in messages if m.get("op") == "publish" and m["topic"] == topic]


def twist(v: float, w: float = 0.0) -> dict:
    return {"linear": {"x": v, "y": 0.0, "z": 0.0}, "angular": {"x": 0.0, "y": 0.0, "z": w}}


@pytest.fixture
def raw(server):
    client = Raw(server.url)
    yield client
    client.close()


def test_binds_loopback_on_a_free_port(server) -> None:
    assert server.url == f"ws://127.0.0.1:{server.port}" and server.port > 0
    with pytest.raises(ValueError, match="loopback"):
        RosbridgeTestServer(host="0.0.0.0")


def test_feedback_rates_throttling_and_frames(server, raw) -> None:
    raw.send(op="subscribe", id="s1", topic="/odom", type="nav_msgs/Odometry")
    raw.send(op="subscribe", id="s2", topic="/imu", type="sensor_msgs/Imu", throttle_rate=100)
    raw.send(op="subscribe", id="s3", topic="/limo_status", type="limo_msgs/LimoStatus")
    raw.read_for(0.1)
    got = raw.read_for(0.6)
    odom, imu, status = on(got, "/odom"), on(got, "/imu"), on(got, "/limo_status")
    assert 27 <= len(odom) <= 33 and 5 <= len(imu) <= 7 and 5 <= len(status) <= 7
    assert odom[-1]["pose"]["pose"]["position"] == {"x": 0.0, "y": 0.0, "z": 0.0}
    assert set(odom[-1]["header"]["stamp"]) == {"sec", "nanosec"}
    # the IMU reads the world heading plus its power-on offset, in 0.01° steps
    assert quaternion_yaw(imu[-1]["orientation"]) == pytest.approx(
        wrap(START[2] + IMU_OFFSET), abs=2e-4)
    assert status[-1]["motion_mode"] == 0 and status[-1]["battery_voltage"] == 12.1
    raw.send(op="unsubscribe", id="s1", topic="/odom")
    raw.read_for(0.1)
    assert on(raw.read_for(0.2), "/odom") == []


def test_cmd_vel_moves_with_acceleration_limits_and_a_timeout(server, raw) -> None:
    raw.send(op="advertise", id="a1", topic="/cmd_vel", type="geometry_msgs/Twist")
    t0 = time.monotonic()
    for _ in range(10):
        raw.send(op="publish", topic="/cmd_vel", msg=twist(2.0))  # clamped to 1 m/s
        time.sleep(0.02)
    x, y, yaw = server.ground_truth()
    elapsed = time.monotonic() - t0
    travelled = math.hypot(x - START[0], y - START[1])
    assert 0 < travelled <= 0.5 * 5.0 * elapsed**2 + 0.01  # a = 5 m/s² (BRISK_BASE)
    assert math.atan2(y - START[1], x - START[0]) == pytest.approx(START[2], abs=1e-6)
    assert server.last_command() == (2.0, 0.0)
    time.sleep(0.8)  # > the 0.5 s command timeout, and time to brake
    a = server.ground_truth()
    time.sleep(0.1)
    assert server.ground_truth() == pytest.approx(a, abs=1e-9)
    assert server.velocity() == (0.0, 0.0)
    # /odom is the same motion in the odometry frame (origin and heading 0 at the start)
    ox, oy, oyaw = server.odom_pose()
    assert (ox, oy, oyaw) == pytest.approx((math.hypot(a[0] - START[0], a[1] - START[1]),
                                            0.0, 0.0), abs=1e-6)


def test_rosapi_services_and_junk(server, raw) -> None:
    raw.send(op="call_service", id="c1", service="/rosapi/topics", args={})
    raw.send(op="call_service", id="c2", service="/rosapi/nope", args={})
    raw.ws.send("{not json")
    raw.send(op="set_level", level="info", id="x")
    raw.send(op="call_service", id="c3", service="/rosapi/topic_type", args={"topic": "/imu"})
    replies = {m["id"]: m for m in raw.read_for(0.3) if m.get("op") == "service_response"}
    assert replies["c1"]["result"] is True and "/cmd_vel" in replies["c1"]["values"]["topics"]
    assert replies["c2"]["result"] is False and "no service" in replies["c2"]["values"]
    assert replies["c3"]["values"]["type"] == "sensor_msgs/msg/Imu"
    assert server.stats.errors == 1 and server.stats.ops["set_level"] == 1


def test_publications_are_relayed_to_subscribers(server, raw) -> None:
    other = Raw(server.url)
    try:
        other.send(op="subscribe", id="s", topic="/chatter", type="std_msgs/String")
        other.read_for(0.05)
        raw.send(op="advertise", id="a", topic="/chatter", type="std_msgs/String")
        raw.send(op="publish", topic="/chatter", msg={"data": "hi"})
        assert on(other.read_for(0.2), "/chatter") == [{"data": "hi"}]
    finally:
        other.close()


def test_faults(server, raw) -> None:
    raw.send(op="subscribe", id="s1", topic="/imu", type="sensor_msgs/Imu")
    raw.send(op="subscribe", id="s2", topic="/odom", type="nav_msgs/Odometry")
    raw.send(op="advertise", id="a1", topic="/cmd_vel", type="geometry_msgs/Twist")
    server.faults.frozen_imu = True
    raw.read_for(0.05)
    for _ in range(10):
        raw.send(op="publish", topic="/cmd_vel", msg=twist(0.0, 2.0))
        time.sleep(0.02)
    yaws = {round(quaternion_yaw(m["orientation"]), 6) for m in on(raw.read_for(0.1), "/imu")}
    assert len(yaws) == 1 and server.ground_truth()[2] > START[2] + 0.1  # it turned
    server.faults.frozen_imu = False
    server.faults.muted = {"/imu"}
    raw.read_for(0.05)
    got = raw.read_for(0.2)
    assert on(got, "/imu") == [] and len(on(got, "/odom")) >= 8
    server.faults.muted = set()
    server.faults.silent = True
    raw.read_for(0.05)
    assert raw.read_for(0.2) == []
    n = len(server.cmd_log)
    raw.send(op="publish", topic="/cmd_vel", msg=twist(0.5))  # ignored: the link is stalled
    time.sleep(0.05)
    assert len(server.cmd_log) == n
    server.faults.silent = False
    server.faults.stuck = True
    a = server.ground_truth()
    for _ in range(5):
        raw.send(op="publish", topic="/cmd_vel", msg=twist(0.5))
        time.sleep(0.02)
    assert server.ground_truth() == pytest.approx(a, abs=1e-9)
    server.drop()
    with pytest.raises(ConnectionClosed):
        for _ in range(100):
            raw.ws.recv(timeout=1.0)
    server.faults.refuse = True
    refused = Raw(server.url)
    with pytest.raises(ConnectionClosed):
        refused.ws.recv(timeout=1.0)
    assert server.client_count == 0


def test_images_encode_the_heading(server, raw) -> None:
    import base64

    import cv2
    import numpy as np

    from maconav.robots.rosbridge_server import heading_hue

    raw.send(op="subscribe", id="i", topic="/camera/color/image_raw/compressed",
             type="sensor_msgs/CompressedImage")
    images = on(raw.read_for(0.4), "/camera/color/image_raw/compressed")
    assert 3 <= len(images) <= 8 and images[-1]["format"] == "jpeg"  # 15 Hz
    jpeg = base64.b64decode(images[-1]["data"])
    frame = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
    assert frame.shape == (240, 320, 3)
    hue = cv2.cvtColor(frame[100:140, 140:180], cv2.COLOR_BGR2HSV)[..., 0].mean()
    assert abs(hue - heading_hue(START[2])) <= 3


def test_close_is_clean() -> None:
    server = RosbridgeTestServer(port=0).start()
    client = Raw(server.url)
    thread = server._thread
    server.close()
    assert thread is not None and not thread.is_alive()
    with pytest.raises(ConnectionClosed):
        client.ws.recv(timeout=1.0)
    server.close()  # idempotent


def test_main_prints_the_url_and_stops_on_ctrl_c() -> None:
    proc = subprocess.Popen([sys.executable, "-m", "maconav.robots.rosbridge_server",
                             "--port", "0"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        url = proc.stdout.readline().strip()
        assert url.startswith("ws://127.0.0.1:")
        client = Raw(url)
        client.send(op="subscribe", id="s", topic="/odom", type="nav_msgs/Odometry")
        assert on(client.read_for(0.2), "/odom")
        client.close()
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=5) == 0
        assert "Ctrl-C" in proc.stderr.read()
    finally:
        if proc.poll() is None:
            proc.kill()
