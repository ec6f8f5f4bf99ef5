"""The 4-view camera capture: a fake cv2.VideoCapture, pushed frames, the test server."""

from __future__ import annotations

import math
import threading
import time
from collections import deque

import numpy as np
import pytest

from maconav.robots.base import RobotError
from maconav.robots.camera import (
    CallbackFrames,
    CameraViewSource,
    Detector,
    FrameSource,
    UVCCamera,
    decode_image,
    encode_frame,
)
from maconav.robots.rosbridge import IMAGE
from maconav.robots.rosbridge_server import heading_hue
from maconav.types import Detection, Direction, Pose

from .conftest import make_robot


def colour(theta: float) -> tuple[int, int, int]:
    """A distinct BGR colour per quadrant heading."""
    return [(0, 0, 255), (0, 255, 0), (255, 0, 0), (0, 255, 255)][round(theta / (math.pi / 2)) % 4]


class FakeRobot:
    """Turns in place instantly; tells the fake camera where it looks."""

    def __init__(self) -> None:
        self.theta = 0.0
        self.turns: list[int] = []
        self.listeners: list = []

    def pose(self) -> Pose:
        return Pose(x=0.0, y=0.0, theta=math.atan2(math.sin(self.theta), math.cos(self.theta)))

    def rotate_for_view(self, direction: int) -> None:
        self.theta += direction * math.pi / 2
        self.turns.append(direction)
        for listener in self.listeners:
            listener(self.theta)


class FakeCapture:
    """Like cv2.VideoCapture on a UVC device: a driver buffer of ``buffered`` frames that
    still show what the camera saw before the last turn."""

    def __init__(self, robot: FakeRobot, buffered: int = 4, opened: bool = True) -> None:
        self.robot = robot
        self.opened = opened
        self.props: dict[int, float] = {}
        self.released = False
        self.buffer: deque[np.ndarray] = deque()
        self.buffered = buffered
        self.frames_served = 0
        self.fail_reads = False
        robot.listeners.append(self._turned)
        self._turned(robot.theta)

    def _turned(self, theta: float) -> None:
        """An ideal capture: nothing stale is buffered."""

    def _frame(self, theta: float) -> np.ndarray:
        frame = np.zeros((480, 640, 3), dtype=np.uint8)
        frame[:] = colour(theta)
        return frame

    def isOpened(self) -> bool:  # noqa: N802 - OpenCV's names
        return self.opened

    def set(self, prop: int, value: float) -> bool:
        self.props[prop] = value
        return True

    def grab(self) -> bool:
        self._next()
        return True

    def read(self) -> tuple[bool, np.ndarray | None]:
        if self.fail_reads:
            return False, None
        return True, self._next()

    def _next(self) -> np.ndarray:
        self.frames_served += 1
        if self.buffer:
            return self.buffer.popleft()
        return self._frame(self.robot.theta)

    def release(self) -> None:
        self.released = True


class StaleAfterTurn(FakeCapture):
    """After a turn, ``buffered`` frames from the previous heading are still queued."""

    def _turned(self, theta: float) -> None:
        previous = getattr(self, "_last_theta", theta)
        self.buffer.extend(self._frame(previous) for _ in range(self.buffered))
        self._last_theta = theta


def bgr_at(png: bytes) -> tuple[int, int, int]:
    rgb = decode_image(png)
    r, g, b = (int(v) for v in rgb[240, 320])
    return b, g, r


def test_front_capture_does_not_turn() -> None:
    robot = FakeRobot()
    capture = StaleAfterTurn(robot, buffered=4)
    source = CameraViewSource(UVCCamera(0, capture_factory=lambda index: capture), settle_s=0)
    views = source.capture_front(robot)
    assert views.turns_used == 0 and robot.turns == [] and source.panorama_turns == 4
    assert [v.direction for v in views.views] == [Direction.FRONT]
    assert bgr_at(views.views[0].rgb_png) == colour(0.0)


def test_uvc_capture_turns_four_times_and_flushes_stale_frames() -> None:
    robot = FakeRobot()
    capture = StaleAfterTurn(robot, buffered=4)
    camera = UVCCamera(0, capture_factory=lambda index: capture)
    assert isinstance(camera, FrameSource)
    assert capture.props == {3: 640, 4: 480, 38: 1}
    views = CameraViewSource(camera, settle_s=0).capture(robot)
    assert views.turns_used == 4 and robot.turns == [-1, -1, -1, -1]
    assert views.pose == Pose(x=0, y=0, theta=0)
    assert robot.pose().theta == pytest.approx(0.0, abs=1e-9)  # facing the start again
    assert [v.direction for v in views.views] == list(Direction)
    for view, theta in zip(views.views, (0, -math.pi / 2, math.pi, math.pi / 2), strict=True):
        assert math.remainder(view.yaw - theta, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)
        assert view.detections == [] and view.free == []
        assert bgr_at(view.rgb_png) == colour(theta)  # the fresh frame, not a stale one
    camera.close()
    assert capture.released


def test_without_flushing_the_views_are_stale() -> None:
    robot = FakeRobot()
    capture = StaleAfterTurn(robot, buffered=4)
    camera = UVCCamera(0, flush_frames=0, capture_factory=lambda index: capture)
    views = CameraViewSource(camera, settle_s=0).capture(robot)
    right = views.by_direction(Direction.RIGHT)
    assert bgr_at(right.rgb_png) == colour(0.0)  # still the front: why we flush


def test_detector_results_become_detections() -> None:
    robot = FakeRobot()
    seen = []

    def detector(frame: np.ndarray) -> list[Detection]:
        assert frame.shape == (480, 640, 3) and frame.dtype == np.uint8
        seen.append(tuple(int(v) for v in frame[0, 0]))  # RGB
        return [Detection(label="ball", color="red", forward=1.0, left=0.0)] if len(seen) == 1 \
            else []

    assert isinstance(detector, Detector)
    camera = UVCCamera(0, capture_factory=lambda index: FakeCapture(robot))
    views = CameraViewSource(camera, detector=detector, settle_s=0,
                             encoding="jpeg").capture(robot)
    assert [len(v.detections) for v in views.views] == [1, 0, 0, 0]
    assert views.views[0].detections[0].label == "ball"
    assert seen[0] == (255, 0, 0)  # frames reach detectors as RGB
    assert views.views[0].rgb_png[:2] == b"\xff\xd8"  # JPEG on request


def test_a_bad_detector_is_an_error() -> None:
    robot = FakeRobot()
    camera = UVCCamera(0, capture_factory=lambda index: FakeCapture(robot))
    source = CameraViewSource(camera, detector=lambda frame: ["ball"], settle_s=0)
    with pytest.raises(RobotError, match="not Detection"):
        source.capture(robot)
    assert robot.pose().theta == pytest.approx(0.0)


def test_camera_failures() -> None:
    robot = FakeRobot()
    with pytest.raises(RobotError, match="cannot open the camera 2"):
        UVCCamera(2, capture_factory=lambda index: FakeCapture(robot, opened=False))
    capture = FakeCapture(robot)
    camera = UVCCamera(0, capture_factory=lambda index: capture)
    capture.fail_reads = True
    with pytest.raises(RobotError, match="returned no frame"):
        camera.grab()
    camera.close()
    with pytest.raises(RobotError, match="closed"):
        camera.grab()


def test_a_failed_capture_turns_back_to_the_start_heading() -> None:
    robot = FakeRobot()

    class Flaky:
        grabs = 0

        def grab(self) -> np.ndarray:
            self.grabs += 1
            if self.grabs == 4:
                raise RobotError("camera unplugged")
            return np.zeros((4, 4, 3), dtype=np.uint8)

        def close(self) -> None:
            pass

    with pytest.raises(RobotError, match="unplugged"):
        CameraViewSource(Flaky(), settle_s=0).capture(robot)
    assert robot.turns == [-1, -1, -1, -1]  # three for the views, one back
    assert math.remainder(robot.theta, 2 * math.pi) == pytest.approx(0.0)


def test_callback_frames_wait_for_fresh_frames() -> None:
    frames = CallbackFrames(flush_frames=1, timeout_s=1.0)
    old = np.full((2, 2, 3), 1, dtype=np.uint8)
    frames.push(old)  # before the grab: stale
    stop = threading.Event()

    def publish() -> None:
        k = 2
        while not stop.wait(0.02):
            frames.push(np.full((2, 2, 3), k, dtype=np.uint8))
            k += 1

    thread = threading.Thread(target=publish)
    t0 = time.monotonic()
    thread.start()
    try:
        frame = frames.grab()
    finally:
        stop.set()
        thread.join()
    assert frame[0, 0, 0] >= 3  # the stale one and the first after it were skipped
    assert 0.03 < time.monotonic() - t0 < 0.5
    with pytest.raises(RobotError, match="no fresh frame from the camera within 0.1 s"):
        CallbackFrames(timeout_s=0.1).grab()
    failing = CallbackFrames(timeout_s=5.0)
    threading.Timer(0.05, failing.fail, args=("the link died",)).start()
    t0 = time.monotonic()
    with pytest.raises(RobotError, match="the link died"):
        failing.grab()
    assert time.monotonic() - t0 < 1.0


def test_encoding_round_trips() -> None:
    rgb = np.zeros((12, 16, 3), dtype=np.uint8)
    rgb[:, :, 0] = 200
    png = encode_frame(rgb)
    assert png[:4] == b"\x89PNG" and np.array_equal(decode_image(png), rgb)
    jpeg = encode_frame(rgb, "jpeg")
    assert jpeg[:2] == b"\xff\xd8" and abs(int(decode_image(jpeg)[5, 5, 0]) - 200) < 6
    assert decode_image(encode_frame(np.full((3, 3), 7, dtype=np.uint8)))[0, 0].tolist() == \
        [7, 7, 7]
    with pytest.raises(ValueError, match="png"):
        encode_frame(rgb, "gif")
    with pytest.raises(RobotError, match="cannot decode"):
        decode_image(b"not an image")


def test_frames_from_the_rosbridge_image_topic(server) -> None:
    with make_robot(server) as robot:
        robot.reset()
        view = CameraViewSource(robot.client.frames).view(robot)
        world = server.ground_truth()[2]
        rgb = decode_image(view.rgb_png)
        assert rgb.shape == (240, 320, 3)
        import cv2

        hue = int(cv2.cvtColor(rgb[100:140, 140:180].copy(), cv2.COLOR_RGB2HSV)[..., 0].mean())
        assert abs(hue - heading_hue(world)) <= 3
        assert view.yaw == pytest.approx(0.0, abs=0.01)
        assert robot.client.frames.frames_received >= 2
        # the image stream flows only while a view is grabbed (on demand, the default)
        time.sleep(0.1)
        assert IMAGE not in server.subscriptions() and "/odom" in server.subscriptions()
    with make_robot(server, client_options={"image_on_demand": False}) as robot:
        time.sleep(0.1)
        assert IMAGE in server.subscriptions()
        assert robot.client.frames.frames_received >= 1
