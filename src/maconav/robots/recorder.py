"""The flight recorder: every robot run leaves an MCAP file with ROS 2 message encodings.

:class:`FlightRecorder` writes ``flight.mcap`` (zstd chunks, ``ros2msg`` schemas, CDR
messages), which ROS 2 tools (``ros2 bag info``), Foxglove and ``rosbags`` open:

``/odom`` (nav_msgs/Odometry: the odometry pose the agents see, sampled and after
every action), ``/imu`` (sensor_msgs/Imu: the base's yaw), ``/cmd_vel``
(geometry_msgs/Twist: every velocity command sent), ``/maconav/action``
(std_msgs/String: each action's outcome and each capture, JSON),
``/camera/color/image_raw/compressed`` (sensor_msgs/CompressedImage: every captured
frame), ``/rosout`` (rcl_interfaces/Log: the Master's trace), ``/map``
(nav_msgs/OccupancyGrid: the final map), ``/maconav/map_graph`` and
``/maconav/episode`` (std_msgs/String: the map as node-link JSON, the episode summary).
The table with every field is in docs/limo.md ("Flight recorder").

The writer is ``mcap_ros2.writer`` (Foxglove's ``mcap`` + ``mcap-ros2-support``): it
serialises ROS 2 CDR from plain dicts with no ROS installation, which a laptop
driving a Limo over serial does not have; the message definitions come from
``rosbags``' ROS 2 Humble type store, so the schemas are the real ones. ``rosbags``
reads the file back (tests and :mod:`maconav.replay`).

:class:`RecordingRobot` wraps any Robot: actions, outcomes and views go to the
recorder, and on a :class:`~maconav.robots.real_base.DrivenRobot` the velocity commands
and the odometry/IMU feedback are tapped too (a sampling thread, stopped on close).
"""

from __future__ import annotations

import json
import math
import queue
import threading
import time
from pathlib import Path
from typing import Any

from maconav.robots.base import FrontViewRobot, Robot, RobotError
from maconav.types import Action, ActionOutcome, EpisodeRecord, Pose, TraceEvent, Views

TOPICS = {
    "/odom": "nav_msgs/msg/Odometry",
    "/imu": "sensor_msgs/msg/Imu",
    "/cmd_vel": "geometry_msgs/msg/Twist",
    "/maconav/action": "std_msgs/msg/String",
    "/camera/color/image_raw/compressed": "sensor_msgs/msg/CompressedImage",
    "/rosout": "rcl_interfaces/msg/Log",
    "/map": "nav_msgs/msg/OccupancyGrid",
    "/maconav/map_graph": "std_msgs/msg/String",
    "/maconav/episode": "std_msgs/msg/String",
}
_OCCUPANCY = {"free": 0, "passable": 50, "occupied": 100}
_LOG_INFO = 20


_SEPARATOR = "=" * 80
_BUILTINS = {"time": "builtin_interfaces/Time", "duration": "builtin_interfaces/Duration"}


def ros2_msgdef(text: str) -> str:
    """``rosbags`` writes the builtins ``time``/``duration`` ROS 1 style; ROS 2 readers
    (and ``mcap_ros2``) expect ``builtin_interfaces/Time`` and its definition."""
    used = set()
    lines = []
    for line in text.splitlines():
        first, _, rest = line.partition(" ")
        if first in _BUILTINS and rest:
            used.add(first)
            line = f"{_BUILTINS[first]} {rest}"
        lines.append(line)
    for name in sorted(used):
        lines += [_SEPARATOR, f"MSG: {_BUILTINS[name]}", "int32 sec", "uint32 nanosec"]
    return "\n".join(lines) + "\n"


def _stamp(ns: int) -> dict[str, int]:
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def _header(ns: int, frame: str) -> dict[str, Any]:
    return {"stamp": _stamp(ns), "frame_id": frame}


def _quaternion(yaw: float) -> dict[str, float]:
    return {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2), "w": math.cos(yaw / 2)}


def _vector(x: float = 0.0, y: float = 0.0, z: float = 0.0) -> dict[str, float]:
    return {"x": x, "y": y, "z": z}


class FlightRecorder:
    """Writes the topics of the module docstring to ``path`` (thread-safe; a writer
    thread does the serialising, ``close()`` drains it and finishes the file)."""

    def __init__(self, path: str | Path) -> None:
        try:
            from mcap_ros2.writer import Writer
            from rosbags.typesys import Stores, get_typestore
        except ImportError as exc:
            raise RobotError("the flight recorder needs mcap, mcap-ros2-support and rosbags: "
                             "pip install 'maconav[limo]'") from exc
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = self.path.open("wb")
        self._writer = Writer(self._file)
        store = get_typestore(Stores.ROS2_HUMBLE)
        self._schemas = {topic: self._writer.register_msgdef(
            kind, ros2_msgdef(store.generate_msgdef(kind)[0])) for topic, kind in TOPICS.items()}
        self._seq: dict[str, int] = {}
        self.counts: dict[str, int] = {}
        self._closed = False
        # messages are serialised and compressed by a writer thread, so a control loop
        # that records its commands only pays for a queue put
        self._queue: queue.SimpleQueue[tuple[str, dict[str, Any], int] | None] = \
            queue.SimpleQueue()
        self.error: BaseException | None = None
        self._thread = threading.Thread(target=self._drain, name="flight-writer",
                                        daemon=True)
        self._thread.start()

    def write(self, topic: str, message: dict[str, Any], ns: int | None = None) -> None:
        if not self._closed:
            self._queue.put((topic, message, time.time_ns() if ns is None else ns))

    def _drain(self) -> None:
        while (item := self._queue.get()) is not None:
            topic, message, ns = item
            seq = self._seq.get(topic, 0)
            self._seq[topic] = seq + 1
            self.counts[topic] = self.counts.get(topic, 0) + 1
            try:
                self._writer.write_message(topic, self._schemas[topic], message,
                                           log_time=ns, publish_time=ns, sequence=seq)
            except Exception as exc:  # noqa: BLE001 - reported by close()
                self.error = self.error or exc

    # -- typed helpers --------------------------------------------------------------------

    def odometry(self, pose: Pose, ns: int | None = None) -> None:
        ns = time.time_ns() if ns is None else ns
        zero = [0.0] * 36
        self.write("/odom", {
            "header": _header(ns, "odom"), "child_frame_id": "base_link",
            "pose": {"pose": {"position": _vector(pose.x, pose.y),
                              "orientation": _quaternion(pose.theta)}, "covariance": zero},
            "twist": {"twist": {"linear": _vector(), "angular": _vector()},
                      "covariance": zero}}, ns)

    def imu(self, yaw: float, ns: int | None = None) -> None:
        ns = time.time_ns() if ns is None else ns
        unknown = [-1.0] + [0.0] * 8  # ROS: covariance[0] = -1 means "not provided"
        self.write("/imu", {
            "header": _header(ns, "imu_link"), "orientation": _quaternion(yaw),
            "orientation_covariance": [0.0] * 9, "angular_velocity": _vector(),
            "angular_velocity_covariance": unknown, "linear_acceleration": _vector(),
            "linear_acceleration_covariance": unknown}, ns)

    def command(self, linear: float, angular: float) -> None:
        self.write("/cmd_vel", {"linear": _vector(linear), "angular": _vector(z=angular)})

    def action(self, outcome: ActionOutcome) -> None:
        self.write("/maconav/action", {"data": outcome.model_dump_json()})
        self.odometry(outcome.pose)

    def views(self, views: Views) -> None:
        ns = time.time_ns()
        for view in views.views:
            if view.rgb_png is None:
                continue
            fmt = "png" if view.rgb_png[:4] == b"\x89PNG" else "jpeg"
            self.write("/camera/color/image_raw/compressed", {
                "header": _header(ns, f"camera_{view.direction.value}"), "format": fmt,
                "data": view.rgb_png}, ns)
        self.write("/maconav/action", {"data": json.dumps(
            {"capture": len(views.views), "turns_used": views.turns_used,
             "pose": views.pose.model_dump()})}, ns)

    def trace(self, event: TraceEvent) -> None:
        ns = time.time_ns()
        self.write("/rosout", {
            "stamp": _stamp(ns), "level": _LOG_INFO, "name": f"maconav.{event.agent}",
            "msg": f"t={event.t} {event.phase.value} → {event.next_phase.value}: {event.summary}",
            "file": "", "function": event.phase, "line": event.t}, ns)

    def episode(self, record: EpisodeRecord) -> None:
        """The final map (grid and graph) and the episode's summary."""
        graph = record.extra.get("map")
        if graph is not None:
            self.write("/map", _occupancy(graph))
            self.write("/maconav/map_graph", {"data": json.dumps(graph)})
        self.write("/maconav/episode", {"data": json.dumps({
            "instruction": record.instruction, "final_phase": record.final_phase,
            "reason": record.reason, "subtasks_done": record.subtasks_done,
            "plan": [s.landmark.phrase() for s in record.plan.subtasks] if record.plan else [],
            "actions": record.num_actions, "panoramas": record.panoramas,
            "front_views": record.front_views, "view_turns": record.view_turns,
            "llm_latency_s": sum(c.latency_s for c in record.calls)})})

    def close(self) -> None:
        """Write what is queued, finish the file; RobotError if a message failed."""
        if self._closed:
            return
        self._closed = True
        self._queue.put(None)
        self._thread.join()
        self._writer.finish()
        self._file.close()
        if self.error is not None:
            raise RobotError(f"the flight recorder could not write {self.path}: "
                             f"{self.error}") from self.error


def _occupancy(graph: dict[str, Any]) -> dict[str, Any]:
    """nav_msgs/OccupancyGrid of a node-link map: one cell per lattice vertex."""
    step = float(graph["graph"]["step"])
    cells = {(round(n["pos"][0] / step), round(n["pos"][1] / step)): n["status"]
             for n in graph["nodes"]}
    if not cells:
        cells = {(0, 0): "unknown"}
    i0, j0 = min(i for i, _ in cells), min(j for _, j in cells)
    width = max(i for i, _ in cells) - i0 + 1
    height = max(j for _, j in cells) - j0 + 1
    data = [-1] * (width * height)
    for (i, j), status in cells.items():
        data[(j - j0) * width + (i - i0)] = _OCCUPANCY.get(status, -1)
    ns = time.time_ns()
    return {"header": _header(ns, "odom"), "info": {
        "map_load_time": _stamp(ns), "resolution": step, "width": width, "height": height,
        "origin": {"position": _vector((i0 - 0.5) * step, (j0 - 0.5) * step),
                   "orientation": _quaternion(0.0)}}, "data": data}


class RecordingRobot:
    """A Robot that records what passes through it (see the module docstring)."""

    def __init__(self, robot: Robot, recorder: FlightRecorder, rate_hz: float = 10.0) -> None:
        self.robot = robot
        self.recorder = recorder
        self.step_m = robot.step_m
        self.panorama_turns = int(getattr(robot, "panorama_turns", 0))
        self._stop = threading.Event()
        self._sampler: threading.Thread | None = None
        self._untap = self._tap_commands()
        client = getattr(robot, "client", None)
        if client is not None and callable(getattr(client, "odometry", None)):
            self._sampler = threading.Thread(target=self._sample, args=(client, rate_hz),
                                             name="flight-recorder", daemon=True)

    def _tap_commands(self) -> Any:
        """Record every velocity the driver sends (DrivenRobot); returns the undo."""
        base = getattr(getattr(self.robot, "driver", None), "base", None)
        send = getattr(base, "send_velocity", None)
        if base is None or send is None:
            return None
        recorder = self.recorder

        def send_velocity(linear_mps: float, angular_radps: float) -> None:
            send(linear_mps, angular_radps)
            recorder.command(linear_mps, angular_radps)

        base.send_velocity = send_velocity
        return lambda: delattr(base, "send_velocity")

    def _sample(self, client: Any, rate_hz: float) -> None:
        while not self._stop.wait(1 / rate_hz):
            try:
                pose, sample = client.pose(), client.odometry()
            except Exception:  # noqa: BLE001 - a stale link is the driver's to report
                continue
            ns = time.time_ns()
            self.recorder.odometry(pose, ns)
            self.recorder.imu(sample.yaw_rad, ns)

    def reset(self) -> Pose:
        pose = self.robot.reset()
        self.recorder.odometry(pose)
        if self._sampler is not None and not self._sampler.is_alive():
            self._sampler.start()
        return pose

    def pose(self) -> Pose:
        return self.robot.pose()

    def observe(self) -> Views:
        views = self.robot.observe()
        self.recorder.views(views)
        return views

    def observe_front(self) -> Views:
        if not isinstance(self.robot, FrontViewRobot):
            raise RobotError(f"{type(self.robot).__name__} has no observe_front()")
        views = self.robot.observe_front()
        self.recorder.views(views)
        return views

    def execute(self, action: Action) -> ActionOutcome:
        outcome = self.robot.execute(action)
        self.recorder.action(outcome)
        return outcome

    def close(self) -> None:
        """Stops the sampler and the tap; the wrapped robot is closed by its owner."""
        self._stop.set()
        if self._sampler is not None and self._sampler.is_alive():
            self._sampler.join(timeout=2.0)
        if self._untap is not None:
            self._untap()
            self._untap = None

    def __enter__(self) -> RecordingRobot:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


__all__ = ["TOPICS", "FlightRecorder", "RecordingRobot"]
