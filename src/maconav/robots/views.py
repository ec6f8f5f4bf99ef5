"""Synthetic views of a described room: what a robot would see from its odometry pose.

:class:`World` is a room on a δ-lattice with objects in it (the Limo emulator uses it
for collisions); :class:`SyntheticViewSource` computes the four cardinal views from the
world description and the robot's ODOMETRY pose, registered to the world by the known
start pose, never from an emulator's ground truth. Any adapter that takes a
``view_source`` (the Limo serial and rosbridge robots) can use it.

>>> class AtStart:
...     def pose(self): return Pose(x=0, y=0, theta=0)
>>> views = SyntheticViewSource(demo_world()).capture(AtStart())
>>> [d.label for d in views.views[0].detections if d.label != "wall"]
['chair', 'box']
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from maconav.types import Detection, Direction, Pose, View, Views

if TYPE_CHECKING:
    from maconav.robots.base import Robot

_DIRECTIONS = (Direction.FRONT, Direction.RIGHT, Direction.BACK, Direction.LEFT)


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


# --------------------------------------------------------------------------- the world


@dataclass(frozen=True)
class WorldObject:
    """An object occupying lattice cell (i, j) of a :class:`World`."""

    label: str
    color: str | None
    i: int
    j: int


@dataclass(frozen=True)
class World:
    """A rectangular room of ``cols × rows`` cells of side ``step``; the border cells are
    walls. Cell (i, j) is centred at (i·step, j·step) in the world frame. The robot
    starts at cell ``start[:2]`` facing heading index ``start[2]`` (0 = +x, 1 = +y, CCW).
    """

    cols: int
    rows: int
    objects: tuple[WorldObject, ...] = ()
    start: tuple[int, int, int] = (1, 1, 0)
    step: float = 0.25

    def __post_init__(self) -> None:
        if self.cols < 3 or self.rows < 3:
            raise ValueError("a world needs at least 3 × 3 cells (walls all round)")
        if not self.free(self.start[0], self.start[1]):
            raise ValueError(f"the start cell {self.start[:2]} is not free")

    def is_wall(self, i: int, j: int) -> bool:
        return i <= 0 or j <= 0 or i >= self.cols - 1 or j >= self.rows - 1

    def object_at(self, i: int, j: int) -> WorldObject | None:
        return next((o for o in self.objects if (o.i, o.j) == (i, j)), None)

    def free(self, i: int, j: int) -> bool:
        return not self.is_wall(i, j) and self.object_at(i, j) is None

    def start_pose(self) -> tuple[float, float, float]:
        i, j, heading = self.start
        return (i * self.step, j * self.step, _wrap(heading * math.pi / 2))

    def cell(self, x: float, y: float) -> tuple[int, int]:
        return (math.floor(x / self.step + 0.5), math.floor(y / self.step + 0.5))

    def clearance(self, x: float, y: float) -> float:
        """Distance from (x, y) to the nearest blocked cell's square."""
        ci, cj = self.cell(x, y)
        half = self.step / 2
        best = math.inf
        for i in range(ci - 2, ci + 3):
            for j in range(cj - 2, cj + 3):
                if self.free(i, j):
                    continue
                dx = max(abs(x - i * self.step) - half, 0.0)
                dy = max(abs(y - j * self.step) - half, 0.0)
                best = min(best, math.hypot(dx, dy))
        return best


def demo_world() -> World:
    """A 2.5 m × 2 m room with a red chair, a blue box and a green plant (δ = 0.25 m)."""
    return World(cols=10, rows=8, start=(2, 2, 0), objects=(
        WorldObject("chair", "red", 5, 2),
        WorldObject("box", "blue", 5, 5),
        WorldObject("plant", "green", 2, 5),
    ))


# --------------------------------------------------------------------------- synthetic views


class SyntheticViewSource:
    """Four cardinal views computed from a :class:`World` description and the robot's
    odometry pose, registered to the world by the known start pose.

    Like MiniGrid's egocentric grid: each view covers ``depth`` cells ahead and
    ``half_width`` cells to each side; walkable cells come back as ``free`` points on the
    egocentric δ-lattice, walls and objects as detections (objects at their exact
    position relative to the camera). Walls occlude nothing here (the room is convex);
    objects do not occlude. No turn is spent (a synthetic 360° rig): ``turns_used=0``.
    """

    def __init__(self, world: World, depth: int = 6, half_width: int = 3,
                 start: tuple[float, float, float] | None = None) -> None:
        self.world = world
        self.depth = depth
        self.half_width = half_width
        self.start = start if start is not None else world.start_pose()

    def world_pose(self, pose: Pose) -> tuple[float, float, float]:
        """Where the robot believes it is in the world frame."""
        sx, sy, syaw = self.start
        c, s = math.cos(syaw), math.sin(syaw)
        return (sx + c * pose.x - s * pose.y, sy + s * pose.x + c * pose.y, syaw + pose.theta)

    #: a synthetic 360° rig: no turn
    panorama_turns = 0

    def capture(self, robot: Robot) -> Views:
        return self._capture(robot.pose(), _DIRECTIONS)

    def capture_front(self, robot: Robot) -> Views:
        return self._capture(robot.pose(), _DIRECTIONS[:1])

    def _capture(self, pose: Pose, directions: Sequence[Direction]) -> Views:
        wx, wy, wyaw = self.world_pose(pose)
        step = self.world.step
        views = []
        for direction in directions:
            yaw = pose.theta + direction.yaw_offset
            cam = wyaw + direction.yaw_offset
            c, s = math.cos(cam), math.sin(cam)
            detections: list[Detection] = []
            free: list[tuple[float, float]] = []
            for obj in self.world.objects:
                dx, dy = obj.i * step - wx, obj.j * step - wy
                forward, left = c * dx + s * dy, -s * dx + c * dy
                if 0.5 * step < forward <= (self.depth + 0.5) * step and \
                        abs(left) <= (self.half_width + 0.5) * step:
                    detections.append(Detection(label=obj.label, color=obj.color,
                                                forward=round(forward, 6),
                                                left=round(left, 6)))
            for k in range(1, self.depth + 1):
                for j in range(-self.half_width, self.half_width + 1):
                    forward, left = k * step, j * step
                    px = wx + c * forward - s * left
                    py = wy + s * forward + c * left
                    i, jj = self.world.cell(px, py)
                    if self.world.is_wall(i, jj):
                        if self._on_boundary(i, jj):
                            detections.append(Detection(label="wall", forward=forward,
                                                        left=left))
                    elif self.world.object_at(i, jj) is None:
                        free.append((forward, left))
            views.append(View(direction=direction, yaw=_wrap(yaw), detections=detections,
                              free=free))
        return Views(pose=pose, views=views, turns_used=0)

    def _on_boundary(self, i: int, j: int) -> bool:
        w = self.world
        return 0 <= i <= w.cols - 1 and 0 <= j <= w.rows - 1
