"""``maconav replay FILE``: read a flight record back, render it, and re-score it.

:func:`read_flight` decodes an MCAP written by
:class:`~maconav.robots.recorder.FlightRecorder` with the ``mcap`` reader and the
ROS 2 decoder. :func:`rescore` recounts the episode from the raw topics — actions and
outcomes, captures (a four-view capture is a panorama), the odometry path length —
and runs the mission clock on a timing profile; ``consistent`` says whether the
counts agree with the episode summary the Master wrote. A robot run has no judge, so
there is no SR here: the score is what the record itself proves. :func:`render`
draws the final map with the odometry path over it (PNG).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from maconav.eval.metrics import ViewCounts, mission_seconds
from maconav.robots.timing import TimingProfile, get_profile
from maconav.types import ActionOutcome, Model


class ReplayError(ValueError):
    """A file that is not a readable maconav flight record."""


@dataclass
class Flight:
    """What one flight record holds (see the recorder's topic table)."""

    odometry: list[tuple[int, float, float, float]] = field(default_factory=list)
    imu: int = 0
    commands: int = 0
    images: int = 0
    outcomes: list[ActionOutcome] = field(default_factory=list)
    captures: list[tuple[int, int]] = field(default_factory=list)
    """(views, turns used) of every capture"""
    trace: list[str] = field(default_factory=list)
    map_graph: dict[str, Any] | None = None
    episode: dict[str, Any] | None = None


class Rescore(Model):
    """The episode recounted from the record."""

    actions: int
    moves: int
    turns: int
    blocked: int
    panoramas: int
    front_views: int
    view_turns: int
    path_m: float
    mission_s: float
    final_phase: str | None
    consistent: bool


def read_flight(path: str | Path) -> Flight:
    try:
        from mcap.reader import make_reader
        from mcap_ros2.decoder import DecoderFactory
    except ImportError as exc:
        raise ReplayError("replay needs mcap and mcap-ros2-support: "
                          "pip install 'maconav[limo]'") from exc
    flight = Flight()
    try:
        with Path(path).open("rb") as stream:
            reader = make_reader(stream, decoder_factories=[DecoderFactory()])
            for _, channel, message, msg in reader.iter_decoded_messages():
                _take(flight, channel.topic, message.log_time, msg)
    except OSError as exc:
        raise ReplayError(f"cannot read {path}: {exc.strerror or exc}") from None
    except Exception as exc:  # noqa: BLE001 - the mcap reader raises its own kinds
        raise ReplayError(f"{path} is not a readable MCAP file: {exc}") from None
    if flight.episode is None and not flight.outcomes:
        raise ReplayError(f"{path} holds no maconav episode (no /maconav topics)")
    return flight


def _take(flight: Flight, topic: str, ns: int, msg: Any) -> None:
    if topic == "/odom":
        q = msg.pose.pose.orientation
        flight.odometry.append((ns, msg.pose.pose.position.x, msg.pose.pose.position.y,
                                2 * math.atan2(q.z, q.w)))
    elif topic == "/imu":
        flight.imu += 1
    elif topic == "/cmd_vel":
        flight.commands += 1
    elif topic == "/camera/color/image_raw/compressed":
        flight.images += 1
    elif topic == "/rosout":
        flight.trace.append(msg.msg)
    elif topic == "/maconav/action":
        data = json.loads(msg.data)
        if "capture" in data:
            flight.captures.append((data["capture"], data["turns_used"]))
        else:
            flight.outcomes.append(ActionOutcome.model_validate(data))
    elif topic == "/maconav/map_graph":
        flight.map_graph = json.loads(msg.data)
    elif topic == "/maconav/episode":
        flight.episode = json.loads(msg.data)


def rescore(flight: Flight, profile: TimingProfile | None = None) -> Rescore:
    """Counts from the raw topics, the mission clock on ``profile`` (default: limo)."""
    profile = profile or get_profile("limo")
    names = [o.action.value for o in flight.outcomes]
    views = ViewCounts(panoramas=sum(n == 4 for n, _ in flight.captures),
                       front_views=sum(n == 1 for n, _ in flight.captures))
    poses = [(0.0, 0.0)] + [(o.pose.x, o.pose.y) for o in flight.outcomes]
    path = sum(math.dist(a, b) for a, b in zip(poses, poses[1:], strict=False))
    episode = flight.episode or {}
    llm = float(episode.get("llm_latency_s", 0.0))
    consistent = bool(episode) and (episode.get("actions"), episode.get("panoramas"),
                                    episode.get("front_views")) == (
        len(names), views.panoramas, views.front_views)
    return Rescore(
        actions=len(names), moves=names.count("MoveForward"),
        turns=names.count("TurnLeft") + names.count("TurnRight"),
        blocked=sum(o.status.value == "blocked" for o in flight.outcomes),
        panoramas=views.panoramas, front_views=views.front_views,
        view_turns=sum(t for _, t in flight.captures), path_m=round(path, 4),
        mission_s=round(mission_seconds(names, views, llm, profile), 3),
        final_phase=episode.get("final_phase"), consistent=consistent)


def render(flight: Flight, out: str | Path) -> Path:
    """The final map with the odometry path over it, as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import networkx

    from maconav.map import plot_graph

    fig, ax = plt.subplots(figsize=(6, 6))
    if flight.map_graph is not None:
        plot_graph(networkx.node_link_graph(flight.map_graph, edges="edges"), ax)
    if flight.odometry:
        ax.plot([p[1] for p in flight.odometry], [p[2] for p in flight.odometry],
                color="black", linewidth=1, label="odometry")
        ax.scatter([flight.odometry[0][1]], [flight.odometry[0][2]], marker="o", c="green",
                   zorder=6, label="start")
        ax.scatter([flight.odometry[-1][1]], [flight.odometry[-1][2]], marker="x", c="red",
                   zorder=6, label="end")
    title = (flight.episode or {}).get("instruction", "flight record")
    ax.set_title(title, fontsize=8)
    ax.legend(loc="best", fontsize=7)
    out = Path(out)
    fig.savefig(out, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return out


__all__ = ["Flight", "ReplayError", "Rescore", "read_flight", "render", "rescore"]
