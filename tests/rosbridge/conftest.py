"""Shared rosbridge test setup: a local test server, a robot factory, ground-truth helpers."""

from __future__ import annotations

import math
from collections.abc import Iterator

import pytest

from maconav.robots.rosbridge import RosbridgeRobot
from maconav.robots.rosbridge_server import RosbridgeTestServer
from maconav.types import Pose

#: the serial tests' brisk but Limo-feasible gains (tests/limo/conftest.py), and the
#: simulated base's acceleration limits raised to match
FAST = dict(max_linear=0.6, linear_accel=2.0, max_angular=3.0, angular_accel=10.0)
FAST_BASE = dict(linear_accel=3.0, angular_accel=12.0)
#: brisker still (the Limo's top speed, 1 m/s; fast turns) so that the whole directory,
#: with its 20 + 20 sequence, fits in a minute; the slow tests also run FAST and defaults
BRISK = dict(max_linear=1.0, linear_accel=4.0, max_angular=5.0, angular_accel=20.0)
BRISK_BASE = dict(linear_accel=5.0, angular_accel=25.0, max_angular=6.0)
#: a start pose away from the origin and an IMU power-on offset, so the adapter must
#: work in its own odometry frame
START = (1.5, -0.5, 0.4)
IMU_OFFSET = 2.0


def needs(module: str, why: str) -> None:
    """Skip the calling test when an optional extra's module is absent."""
    pytest.importorskip(module, reason=f"{why} needs {module}: pip install 'maconav[limo]'")


def make_server(**options) -> RosbridgeTestServer:
    needs("websockets", "the rosbridge test server")
    options = {"start": START, "imu_offset_rad": IMU_OFFSET, "image_hz": 15.0,
               **BRISK_BASE, **options}
    return RosbridgeTestServer(port=0, **options)


@pytest.fixture
def server() -> Iterator[RosbridgeTestServer]:
    with make_server() as srv:
        yield srv


def make_robot(srv: RosbridgeTestServer, **kwargs) -> RosbridgeRobot:
    needs("roslibpy", "the rosbridge adapter")
    kwargs.setdefault("driver_options", BRISK)
    kwargs.setdefault("rate_hz", 50.0)
    kwargs.setdefault("camera_options", {"settle_s": 0.1})
    return RosbridgeRobot("127.0.0.1", srv.port, **kwargs)


def angle_deg(a: float) -> float:
    return math.degrees(math.remainder(a, 2 * math.pi))


def relative(origin: tuple[float, float, float], pose: tuple[float, float, float]) -> Pose:
    """A world pose in the frame of ``origin`` (where the robot was reset)."""
    ox, oy, oyaw = origin
    dx, dy = pose[0] - ox, pose[1] - oy
    c, s = math.cos(oyaw), math.sin(oyaw)
    return Pose(x=c * dx + s * dy, y=-s * dx + c * dy,
                theta=math.remainder(pose[2] - oyaw, 2 * math.pi))
