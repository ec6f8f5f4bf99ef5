"""The rule-based observer: four semantic views + the subtask → SceneDescription D_t.

It does what the paper's F_Obs does, with rules instead of an MLLM: semantic
salience filtering against the subtask, traversability per direction, target
localisation (bearing, distance) and simple spatial relations.

>>> from maconav.types import Pose, View, Views, Direction, Detection
>>> front = View(direction=Direction.FRONT, yaw=0.0,
...              detections=[Detection(label="ball", color="red", forward=2, left=0)],
...              free=[(1.0, 0.0)])
>>> d = SemanticObserver().describe(Views(pose=Pose(x=0, y=0, theta=0), views=[front]), None)
>>> d.landmarks[0].x, d.traversable[Direction.FRONT]
(2.0, True)
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from maconav.types import (
    Cue,
    Detection,
    Direction,
    Landmark,
    LandmarkSpec,
    Pose,
    SceneDescription,
    Subtask,
    Views,
)
from maconav.vocabulary import is_door

#: Detections that are scenery, not landmarks.
SCENERY = frozenset({"wall", "floor", "glass"})


def _to_odometry(pose: Pose, yaw: float, forward: float, left: float) -> tuple[float, float]:
    return _points_to_odometry(pose, yaw, [(forward, left)])[0]


def _points_to_odometry(pose: Pose, yaw: float, points: Sequence[tuple[float, float]]
                        ) -> list[tuple[float, float]]:
    """(forward, left) offsets in a view of heading ``yaw`` → odometry (x, y), rounded."""
    c, s, x, y = math.cos(yaw), math.sin(yaw), pose.x, pose.y
    return [(round(x + f * c - side * s, 6) + 0.0, round(y + f * s + side * c, 6) + 0.0)
            for f, side in points]


def _wrap(angle: float) -> float:
    return math.atan2(math.sin(angle), math.cos(angle))


def salience(label: str, color: str | None, point: tuple[float, float],
             spec: LandmarkSpec | None) -> float:
    """Relevance of a landmark to the subtask: 1 = the target, 0.1 = background."""
    if spec is None:
        return 0.3 if label == "door" else 0.1
    if spec.accepts(label, color, *point):
        return 1.0
    if spec.label == label:
        return 0.6
    if spec.color is not None and spec.color == color:
        return 0.4
    return 0.3 if label == "door" else 0.1


class SemanticObserver:
    """Turns semantic detections into a task-oriented description."""

    def __init__(self, step: float = 1.0) -> None:
        self.step = step

    def describe(self, views: Views, subtask: Subtask | None) -> SceneDescription:
        pose = views.pose
        spec = subtask.landmark if subtask is not None else None
        seen: dict[tuple[float, float], Detection] = {}
        free: set[tuple[float, float]] = set()
        for view in views.views:
            free.update(_points_to_odometry(pose, view.yaw, view.free))
            points = _points_to_odometry(pose, view.yaw,
                                         [(det.forward, det.left) for det in view.detections])
            for point, det in zip(points, view.detections, strict=True):
                seen.setdefault(point, det)
        landmarks: list[Landmark] = []
        obstacles: list[tuple[float, float]] = []
        passable: list[tuple[float, float]] = []
        cues: list[Cue] = []
        for point, det in sorted(seen.items()):
            if det.label == "floor":
                free.add(point)
                if det.state is not None:
                    cues.append(Cue(x=point[0], y=point[1], kind=det.state))
            elif is_door(det.label) and det.state == "open":
                free.add(point)
            elif is_door(det.label) and det.state == "closed":
                passable.append(point)
            else:
                obstacles.append(point)
            if det.label in SCENERY:
                continue
            dx, dy = point[0] - pose.x, point[1] - pose.y
            landmarks.append(Landmark(
                label=det.label, color=det.color, state=det.state, x=point[0], y=point[1],
                bearing=round(_wrap(math.atan2(dy, dx) - pose.theta), 6) if dx or dy else 0.0,
                distance=round(math.hypot(dx, dy), 6),
                salience=salience(det.label, det.color, point, spec),
            ))
        landmarks.sort(key=lambda lm: (-lm.salience, lm.distance, lm.x, lm.y))
        free -= set(obstacles) | set(passable)  # views disagree: the obstacle wins
        walkable = free | set(passable)
        traversable = {
            d: _to_odometry(pose, pose.theta + d.yaw_offset, self.step, 0.0) in walkable
            for d in Direction
        }
        target = next((lm for lm in landmarks if spec is not None and lm.salience == 1.0), None)
        return SceneDescription(
            pose=pose,
            summary=self._summary(landmarks, target, spec),
            landmarks=landmarks,
            obstacles=obstacles,
            free_space=sorted(free),
            passable=passable,
            cues=cues,
            traversable=traversable,
            target=target,
            relations=self.relations(target, landmarks),
        )

    @staticmethod
    def _summary(landmarks: list[Landmark], target: Landmark | None,
                 spec: LandmarkSpec | None) -> str:
        count = f"{len(landmarks)} landmarks in view"
        if spec is None:
            return count
        if target is None:
            return f"{count}; no {spec.phrase()} in view"
        return f"{count}; {target.phrase()} {target.distance:.1f} m away"

    def relations(self, target: Landmark | None, landmarks: list[Landmark]) -> list[str]:
        """Spatial relations of the target to its neighbours (within 1.5 δ)."""
        if target is None:
            return []
        out: dict[str, None] = {}  # ordered, and each relation once
        for other in landmarks:
            if other is target:
                continue
            gap = math.hypot(other.x - target.x, other.y - target.y)
            if gap > 1.5 * self.step:
                continue
            if other.phrase() != target.phrase():
                out[f"{target.phrase()} is next to the {other.phrase()}"] = None
            elif gap >= 0.5 * self.step:  # closer: the target itself, seen in another view
                out[f"{target.phrase()} is next to another {other.phrase()}"] = None
        return list(out)
