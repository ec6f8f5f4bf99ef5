"""Camera views for a real robot: one forward camera, turned four times in place.

The simulator hands the agents four cardinal :class:`~maconav.types.Views` for free; a
Limo has one forward colour camera (the ORBBEC DaBai, 640×480 at 30 Hz), so a 4-view
capture costs four 90° turns (10–15 s on a Limo). :class:`CameraViewSource` does it
behind the same ``Views`` type: grab the front view, then three times turn right,
settle, flush stale frames and grab (right, back, left), and turn right once more to
face the start heading again; ``Views.turns_used`` reports the 4 turns. Each
``View.yaw`` is the odometry heading measured when its frame was grabbed, and each
frame is stored encoded (PNG by default, JPEG on request) in ``View.rgb_png``.

Frames come from a :class:`FrameSource`:

- :class:`UVCCamera`: a UVC device through OpenCV (``cv2.VideoCapture(index)``,
  640×480); stale frames are flushed by grabbing and discarding what the driver
  buffered;
- :class:`CallbackFrames`: frames pushed by a callback (e.g. the rosbridge image
  topic, :class:`~maconav.robots.rosbridge.RosbridgeRobot`); stale frames are flushed
  by waiting for frames that arrive after the grab began.

**Detections.** ``View.detections`` (and ``View.free``) stay EMPTY unless you pass a
``detector`` — any callable taking an H×W×3 ``uint8`` RGB frame and returning
``list[Detection]`` in the camera's egocentric frame (metres forward, metres left),
see :class:`Detector` — and ``free_space``. Markers need no model weights:
:class:`~maconav.robots.markers.ArucoDetector` with
:class:`~maconav.robots.markers.MarkedFloor`. Without a detector, only agents that
read pixels (the LLM observer with vision) learn anything from the views.

>>> from maconav.types import Direction
>>> [d.value for d in VIEW_ORDER]
['front', 'right', 'back', 'left']
"""

from __future__ import annotations

import io
import logging
import math
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any, Protocol, runtime_checkable

import numpy as np

from maconav.robots.base import RobotError
from maconav.types import Detection, Direction, Pose, View, Views

log = logging.getLogger(__name__)

VIEW_ORDER = (Direction.FRONT, Direction.RIGHT, Direction.BACK, Direction.LEFT)

# OpenCV property ids (numeric so that fakes need no cv2)
CAP_PROP_FRAME_WIDTH = 3
CAP_PROP_FRAME_HEIGHT = 4
CAP_PROP_BUFFERSIZE = 38


def _wrap(angle: float) -> float:
    return math.atan2(math.sin(angle), math.cos(angle))


@runtime_checkable
class Detector(Protocol):
    """Frame → detections. ``frame`` is H×W×3 ``uint8`` RGB; detections are in the
    camera's egocentric frame (``forward``, ``left`` in metres). maconav has
    :class:`~maconav.robots.markers.ArucoDetector` (fiducial markers on the targets);
    bring your own for anything else (an open-vocabulary detector with depth, ...)."""

    def __call__(self, frame: np.ndarray) -> list[Detection]: ...


@runtime_checkable
class FrameSource(Protocol):
    """Where colour frames come from."""

    def grab(self) -> np.ndarray:
        """An H×W×3 ``uint8`` RGB frame exposed after this call began (stale, buffered
        frames are flushed); RobotError if none comes."""
        ...

    def close(self) -> None: ...

    # optional: ``idle()``, called after each capture (e.g. to unsubscribe a stream)


@runtime_checkable
class TurningRobot(Protocol):
    """What a capture needs from a robot: its odometry pose and an in-place 90° turn
    that is not a navigation action (``+1`` left, ``-1`` right)."""

    def pose(self) -> Pose: ...

    def rotate_for_view(self, direction: int) -> None: ...


# --------------------------------------------------------------------------- encoding


def _cv2() -> Any:
    try:
        import cv2
    except ImportError:
        return None
    return cv2


def as_frame(frame: Any) -> np.ndarray:
    """``frame`` as a contiguous H×W×3 ``uint8`` array (grey is replicated)."""
    array = np.asarray(frame)
    if array.ndim == 2:
        array = np.repeat(array[:, :, None], 3, axis=2)
    if array.ndim != 3 or array.shape[2] not in (3, 4) or array.dtype != np.uint8:
        raise RobotError(f"the camera gave a frame of shape {array.shape} and dtype "
                         f"{array.dtype}; expected H×W×3 uint8")
    return np.ascontiguousarray(array[:, :, :3])


def encode_frame(frame: np.ndarray, encoding: str = "png", jpeg_quality: int = 90) -> bytes:
    """An RGB frame as PNG (lossless, the default) or JPEG bytes."""
    if encoding not in ("png", "jpeg"):
        raise ValueError(f"encoding must be 'png' or 'jpeg', got {encoding!r}")
    rgb = as_frame(frame)
    cv2 = _cv2()
    if cv2 is not None:
        ext = ".png" if encoding == "png" else ".jpg"
        params = [] if encoding == "png" else [cv2.IMWRITE_JPEG_QUALITY, jpeg_quality]
        ok, data = cv2.imencode(ext, rgb[:, :, ::-1], params)
        if not ok:  # pragma: no cover - cv2 encodes any uint8 image
            raise RobotError(f"cannot encode a {rgb.shape} frame as {encoding}")
        return bytes(data.tobytes())
    from PIL import Image  # Pillow is a core dependency

    buffer = io.BytesIO()
    image = Image.fromarray(rgb)
    if encoding == "png":
        image.save(buffer, format="PNG")
    else:
        image.save(buffer, format="JPEG", quality=jpeg_quality)
    return buffer.getvalue()


def decode_image(data: bytes) -> np.ndarray:
    """JPEG or PNG bytes as an H×W×3 ``uint8`` RGB frame."""
    cv2 = _cv2()
    if cv2 is not None:
        frame = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_COLOR)
        if frame is None:
            raise RobotError(f"cannot decode a {len(data)}-byte camera image")
        return np.ascontiguousarray(frame[:, :, ::-1])
    from PIL import Image

    try:
        with Image.open(io.BytesIO(data)) as image:
            return as_frame(np.asarray(image.convert("RGB")))
    except OSError as exc:
        raise RobotError(f"cannot decode a {len(data)}-byte camera image: {exc}") from exc


# --------------------------------------------------------------------------- sources


class UVCCamera:
    """A UVC camera (the DaBai's colour stream is one) through ``cv2.VideoCapture``.

    ``UVCCamera(0)`` opens ``/dev/video0`` at 640×480. ``grab()`` first grabs and
    discards ``flush_frames`` frames (what the driver buffered while the robot turned),
    then reads one. ``capture_factory`` builds the capture object (default
    ``cv2.VideoCapture``); tests pass a fake with ``isOpened/set/grab/read/release``.
    """

    def __init__(
        self,
        index: int | str = 0,
        width: int = 640,
        height: int = 480,
        *,
        flush_frames: int = 5,
        capture_factory: Callable[..., Any] | None = None,
    ) -> None:
        if capture_factory is None:
            cv2 = _cv2()
            if cv2 is None:
                raise RobotError("the UVC camera needs OpenCV: pip install 'maconav[limo]'")
            capture_factory = cv2.VideoCapture
        self.index = index
        self.flush_frames = flush_frames
        self.capture = capture_factory(index)
        if not self.capture.isOpened():
            self.capture.release()
            raise RobotError(
                f"cannot open the camera {index!r} (is it plugged in, is /dev/video{index} "
                "readable, and is no other process — e.g. a ROS camera node — using it?)")
        self.capture.set(CAP_PROP_FRAME_WIDTH, width)
        self.capture.set(CAP_PROP_FRAME_HEIGHT, height)
        self.capture.set(CAP_PROP_BUFFERSIZE, 1)  # not every backend honours it: we flush
        self._closed = False

    def grab(self) -> np.ndarray:
        if self._closed:
            raise RobotError("the camera is closed")
        for _ in range(self.flush_frames):
            if not self.capture.grab():
                raise RobotError(f"the camera {self.index!r} stopped delivering frames")
        ok, frame = self.capture.read()
        if not ok or frame is None:
            raise RobotError(f"the camera {self.index!r} returned no frame")
        return np.ascontiguousarray(as_frame(frame)[:, :, ::-1])  # OpenCV gives BGR

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self.capture.release()

    def __enter__(self) -> UVCCamera:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class CallbackFrames:
    """Frames pushed by a callback (another thread), grabbed fresh.

    ``push(data)`` takes encoded image bytes (JPEG/PNG, e.g. a ROS
    ``sensor_msgs/CompressedImage``'s data) or an RGB array, and keeps only the newest
    (decoding happens in ``grab``, so a busy stream costs little). ``grab()`` flushes
    stale frames by waiting for ``flush_frames + 1`` frames to arrive after the call
    began and returns the newest; RobotError after ``timeout_s``, or at once after
    :meth:`fail` (e.g. the connection feeding it died).
    """

    def __init__(self, *, flush_frames: int = 1, timeout_s: float = 2.0,
                 name: str = "camera") -> None:
        self.flush_frames = flush_frames
        self.timeout_s = timeout_s
        self.name = name
        self._cond = threading.Condition()
        self._data: bytes | np.ndarray | None = None
        self._seq = 0
        self._error: str | None = None
        self._closed = False

    @property
    def frames_received(self) -> int:
        return self._seq

    def push(self, data: bytes | np.ndarray) -> None:
        with self._cond:
            self._data = data
            self._seq += 1
            self._cond.notify_all()

    def fail(self, reason: str) -> None:
        """Make pending and future grabs raise RobotError(reason)."""
        with self._cond:
            self._error = reason
            self._cond.notify_all()

    def grab(self) -> np.ndarray:
        with self._cond:
            target = self._seq + 1 + self.flush_frames

            def ready() -> bool:
                return self._seq >= target or self._error is not None or self._closed

            if not self._cond.wait_for(ready, timeout=self.timeout_s):
                got = self._seq - (target - 1 - self.flush_frames)
                raise RobotError(
                    f"no fresh frame from the {self.name} within {self.timeout_s:.1f} s "
                    f"({got} arrived; {1 + self.flush_frames} needed) — is the camera "
                    "publishing?")
            if self._error is not None:
                raise RobotError(f"the {self.name} failed: {self._error}")
            if self._closed:
                raise RobotError(f"the {self.name} is closed")
            data = self._data
        assert data is not None
        if isinstance(data, np.ndarray):
            return as_frame(data)
        return decode_image(bytes(data))

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify_all()


# --------------------------------------------------------------------------- views


class CameraViewSource:
    """Four cardinal views from one forward camera, turning the robot in place.

    ``capture(robot)`` (``robot``: anything with ``pose()`` and
    ``rotate_for_view(±1)``, e.g. :class:`~maconav.robots.rosbridge.RosbridgeRobot` or
    :class:`~maconav.robots.limo.LimoSerialRobot`) returns front, right, back, left
    with ``turns_used=4`` and ``Views.pose`` = the pose before the first turn; the
    robot ends facing its start heading. Per view: ``settle_s`` of stillness, then a
    fresh frame from ``frames`` (which flushes stale ones). Frames are stored as
    ``encoding`` (``"png"`` — what the LLM observer expects — or ``"jpeg"``).

    ``View.detections`` stay empty unless ``detector`` is given (see the module
    docstring); ``View.free`` stays empty unless ``free_space`` (detections → walkable
    (forward, left) points, e.g. :class:`~maconav.robots.markers.MarkedFloor`) is given.
    """

    def __init__(
        self,
        frames: FrameSource,
        *,
        detector: Detector | Callable[[np.ndarray], Sequence[Detection]] | None = None,
        free_space: Callable[[list[Detection]], list[tuple[float, float]]] | None = None,
        settle_s: float = 0.3,
        encoding: str = "png",
        jpeg_quality: int = 90,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        if encoding not in ("png", "jpeg"):
            raise ValueError(f"encoding must be 'png' or 'jpeg', got {encoding!r}")
        self.frames = frames
        self.detector = detector
        self.free_space = free_space
        self.settle_s = settle_s
        self.encoding = encoding
        self.jpeg_quality = jpeg_quality
        self.sleep = sleep

    def view(self, robot: TurningRobot, direction: Direction = Direction.FRONT) -> View:
        """Grab one view in the present heading (no turn), labelled ``direction`` — the
        front view between panoramas."""
        try:
            return self._view(robot, direction)
        finally:
            self._idle()

    def _idle(self) -> None:
        idle = getattr(self.frames, "idle", None)
        if callable(idle):
            try:
                idle()
            except Exception as exc:  # noqa: BLE001 - the capture result matters more
                log.debug("frame source idle(): %r", exc)

    def _view(self, robot: TurningRobot, direction: Direction) -> View:
        frame = self.frames.grab()
        heading = robot.pose().theta
        detections = list(self.detector(frame)) if self.detector is not None else []
        for d in detections:
            if not isinstance(d, Detection):
                raise RobotError(f"the detector returned {type(d).__name__}, not Detection")
        free = self.free_space(detections) if self.free_space is not None else []
        return View(direction=direction, yaw=_wrap(heading), detections=detections,
                    free=free, rgb_png=encode_frame(frame, self.encoding, self.jpeg_quality))

    #: turns one four-view capture costs (three to look round, one back)
    panorama_turns = 4

    def capture_front(self, robot: TurningRobot) -> Views:
        """The front view alone, no turn (``turns_used=0``)."""
        pose = robot.pose()
        return Views(pose=pose, views=[self.view(robot)], turns_used=0)

    def capture(self, robot: TurningRobot) -> Views:
        pose = robot.pose()
        views: list[View] = []
        turns = 0
        try:
            for i, direction in enumerate(VIEW_ORDER):
                if i:
                    robot.rotate_for_view(-1)  # clockwise: front → right → back → left
                    turns += 1
                    if self.settle_s > 0:
                        self.sleep(self.settle_s)
                views.append(self._view(robot, direction))
            self._idle()
            robot.rotate_for_view(-1)  # face the start heading again
            turns += 1
        except BaseException:
            self._idle()
            self._restore(robot, turns)
            raise
        return Views(pose=pose, views=views, turns_used=turns)

    @staticmethod
    def _restore(robot: TurningRobot, turns: int) -> None:
        """Best effort after a failed capture: turn back to the start heading."""
        back = turns % 4
        if back == 0:
            return
        direction, count = (1, back) if back <= 2 else (-1, 4 - back)
        try:
            for _ in range(count):
                robot.rotate_for_view(direction)
        except BaseException as exc:  # noqa: BLE001 - the original error matters more
            log.warning("could not turn back after a failed view capture: %s", exc)


__all__ = [
    "VIEW_ORDER", "CallbackFrames", "CameraViewSource", "Detector", "FrameSource",
    "TurningRobot", "UVCCamera", "as_frame", "decode_image", "encode_frame",
]
