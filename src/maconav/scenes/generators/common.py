"""Shared machinery of the scene generators: a version-stable RNG and a floor-plan builder.

:class:`Rng` draws everything from ``random.Random.random()``, whose sequence Python
guarantees across versions (``randint``/``choice``/``shuffle`` carry no such promise),
so a seed gives the same scene on every Python and NumPy.

:class:`Builder` carves rooms out of solid wall, opens doorways between rooms, puts
windows in exterior walls and places furniture only where it keeps every free cell
connected and every object reachable, so a finished scene always validates.
"""

from __future__ import annotations

import builtins
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from random import Random
from typing import TypeVar

from maconav.scenes.format import Cell, Region, Room, Scene, SceneObject, Start
from maconav.scenes.objects import CATEGORIES

T = TypeVar("T")
SIDES = ("north", "south", "west", "east")


class Rng:
    """Deterministic draws built on ``Random.random()`` alone."""

    def __init__(self, *seed: object) -> None:
        self._random = Random(":".join(str(s) for s in seed))

    def random(self) -> float:
        return self._random.random()

    def int(self, low: int, high: int) -> int:
        """Uniform in [low, high], both included."""
        return low + min(int(self.random() * (high - low + 1)), high - low)

    def chance(self, p: float) -> bool:
        return self.random() < p

    def choice(self, items: Sequence[T]) -> T:
        if not items:
            raise IndexError("choice from an empty sequence")
        return items[self.int(0, len(items) - 1)]

    def weighted(self, items: Sequence[T], weights: Sequence[float]) -> T:
        total = sum(weights)
        r = self.random() * total
        for item, w in zip(items, weights, strict=True):
            r -= w
            if r < 0:
                return item
        return items[-1]

    def shuffled(self, items: Sequence[T]) -> list[T]:
        out = list(items)
        for i in range(len(out) - 1, 0, -1):
            j = self.int(0, i)
            out[i], out[j] = out[j], out[i]
        return out

    def sample(self, items: Sequence[T], k: builtins.int) -> list[T]:
        return self.shuffled(items)[:k]


@dataclass(frozen=True)
class Box:
    """A room's floor rectangle (walls around it)."""

    name: str
    type: str
    x: int
    y: int
    w: int
    h: int

    @property
    def x1(self) -> int:
        return self.x + self.w - 1

    @property
    def y1(self) -> int:
        return self.y + self.h - 1

    def cells(self) -> list[Cell]:
        return [(self.x + i, self.y + j) for j in range(self.h) for i in range(self.w)]

    def edge(self, side: str) -> list[Cell]:
        """The floor cells along one wall."""
        if side == "north":
            return [(x, self.y) for x in range(self.x, self.x1 + 1)]
        if side == "south":
            return [(x, self.y1) for x in range(self.x, self.x1 + 1)]
        if side == "west":
            return [(self.x, y) for y in range(self.y, self.y1 + 1)]
        return [(self.x1, y) for y in range(self.y, self.y1 + 1)]

    def wall(self, side: str) -> list[Cell]:
        """The wall cells just outside one side (corners excluded)."""
        offset = {"north": (0, -1), "south": (0, 1), "west": (-1, 0), "east": (1, 0)}[side]
        return [(x + offset[0], y + offset[1]) for x, y in self.edge(side)]


class Builder:
    """Floor plan + furniture, always connected; ``build()`` returns the ``Scene``."""

    def __init__(self, rng: Rng, name: str, scenario: str, width: int, height: int,
                 cell_size: float = 0.5) -> None:
        self.rng = rng
        self.name, self.scenario, self.cell_size = name, scenario, cell_size
        self.width, self.height = width, height
        self.grid = [["#"] * width for _ in range(height)]
        self.boxes: dict[str, Box] = {}
        self.room_of: dict[Cell, str] = {}
        self.objects: list[SceneObject] = []
        self.taken: dict[Cell, int] = {}
        self.cells_of: list[list[Cell]] = []
        self.keep_free: set[Cell] = set()
        self.regions: list[Region] = []
        self.counts: dict[str, int] = {}

    # -- floor plan -------------------------------------------------------------------------

    def ch(self, cell: Cell) -> str:
        x, y = cell
        if 0 <= x < self.width and 0 <= y < self.height:
            return self.grid[y][x]
        return " "

    def set(self, cell: Cell, ch: str) -> None:
        self.grid[cell[1]][cell[0]] = ch

    def room(self, name: str, type_: str, x: int, y: int, w: int, h: int) -> Box:
        box = Box(name, type_, x, y, w, h)
        for cell in box.cells():
            self.set(cell, ".")
            self.room_of[cell] = name
        self.boxes[name] = box
        return box

    def shared_wall(self, a: Box, b: Box) -> list[Cell]:
        """Wall cells with a floor cell of ``a`` on one side and of ``b`` on the other."""
        out = []
        for y in range(self.height):
            for x in range(self.width):
                if self.grid[y][x] != "#":
                    continue
                for dx, dy in ((1, 0), (0, 1)):
                    p, q = (x - dx, y - dy), (x + dx, y + dy)
                    if {self.room_of.get(p), self.room_of.get(q)} == {a.name, b.name}:
                        out.append((x, y))
        return out

    def door(self, a: Box, b: Box, kind: str = "+", width: int = 1,
             near: Cell | None = None) -> list[Cell]:
        """Open a doorway (``+``), door (``D``) or glass door (``G``) between two rooms."""
        wall = self.shared_wall(a, b)
        if not wall:
            raise ValueError(f"rooms {a.name!r} and {b.name!r} share no wall")
        horizontal = len({y for _, y in wall}) == 1
        wall.sort(key=lambda c: c[0] if horizontal else c[1])
        # leave the cells next to a wall corner alone: nicer plans, room for furniture
        inner = wall[1:-1] if len(wall) > 2 + width else wall
        starts = inner[: len(inner) - width + 1]
        if near is not None:
            starts = sorted(starts, key=lambda c: abs(c[0] - near[0]) + abs(c[1] - near[1]))[:3]
        first = self.rng.choice(starts)
        i = wall.index(first)
        cells = wall[i: i + width]
        for cell in cells:
            self.set(cell, kind)
            x, y = cell
            for n in ((x, y - 1), (x, y + 1)) if horizontal else ((x - 1, y), (x + 1, y)):
                self.keep_free.add(n)
        return cells

    def windows(self, box: Box, side: str, every: int = 3, run: int = 2) -> None:
        """Windows in the exterior part of one wall: runs of ``run`` every ``every`` cells."""
        wall = box.wall(side)
        offset = self.rng.int(0, every - 1)
        for i, cell in enumerate(wall):
            if (i + offset) % every >= run or self.ch(cell) != "#":
                continue
            x, y = cell
            outside = {"north": (x, y - 1), "south": (x, y + 1), "west": (x - 1, y),
                       "east": (x + 1, y)}[side]
            if self.ch(outside) == " ":  # outside the grid or the building
                self.set(cell, "W")

    # -- furniture --------------------------------------------------------------------------

    def attributes(self, category: str, color: str | None = None,
                   state: str | None = None) -> tuple[str, str, str | None]:
        info = CATEGORIES[category]
        if color is None:
            weights = [1.0 / (i + 1) for i in range(len(info.colours))]
            color = self.rng.weighted(info.colours, weights)
        material = self.rng.choice(info.materials)
        if state is None and info.states and self.rng.chance(0.6):
            state = self.rng.choice(info.states)
        return color, material, state

    def fits(self, cells: list[Cell], room: str | None = None) -> bool:
        rooms = {self.room_of.get(c) for c in cells}
        if None in rooms or len(rooms) != 1 or (room is not None and rooms != {room}):
            return False
        return all(self.ch(c) == "." and c not in self.taken and c not in self.keep_free
                   for c in cells)

    def place(self, category: str, x: int, y: int, size: tuple[int, int] | None = None,
              color: str | None = None, state: str | None = None,
              room: str | None = None) -> SceneObject | None:
        """Put an object at (x, y) if it fits and keeps the scene connected."""
        w, h = size or CATEGORIES[category].size
        cells = [(x + i, y + j) for j in range(h) for i in range(w)]
        if not self.fits(cells, room):
            return None
        color, material, state = self.attributes(category, color, state)
        stem = category.replace(" ", "-")
        n = self.counts.get(stem, 0) + 1
        obj = SceneObject(id=f"{stem}-{n}", category=category, at=(x, y),
                          size=(w, h) if (w, h) != CATEGORIES[category].size else None,
                          color=color, material=material, state=state)
        index = len(self.objects)
        for c in cells:
            self.taken[c] = index
        self.objects.append(obj)
        self.cells_of.append(cells)
        if not self.connected():
            for c in cells:
                del self.taken[c]
            self.objects.pop()
            self.cells_of.pop()
            return None
        self.counts[stem] = n
        return obj

    def free(self, cell: Cell) -> bool:
        return self.ch(cell) in ".+DG" and cell not in self.taken

    def connected(self) -> bool:
        """Every free cell reachable from every other, every object beside a free cell."""
        free = [(x, y) for y in range(self.height) for x in range(self.width)
                if self.free((x, y))]
        if not free:
            return False
        seen = {free[0]}
        queue = deque([free[0]])
        while queue:
            x, y = queue.popleft()
            for n in ((x + 1, y), (x - 1, y), (x, y + 1), (x, y - 1)):
                if n not in seen and self.free(n):
                    seen.add(n)
                    queue.append(n)
        if len(seen) != len(free):
            return False
        for cells in self.cells_of:
            if not any(self.free((x + dx, y + dy)) for x, y in cells
                       for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1))):
                return False
        return True

    def against(self, box: Box, category: str, side: str | None = None,
                color: str | None = None, state: str | None = None,
                solid: bool | None = None, tries: int = 12) -> SceneObject | None:
        """Place along a wall of ``box`` (long side along the wall); tall things and TVs
        only in front of solid wall (not windows), unless ``solid`` says otherwise."""
        info = CATEGORIES[category]
        need_solid = (info.tall or category == "tv") if solid is None else solid
        sides = [side] if side else self.rng.shuffled(SIDES)
        for s in sides:
            w, h = info.size
            long_, short = max(w, h), min(w, h)
            if category == "bed":  # the head against the wall, the bed sticking out
                size = (w, h) if s in ("north", "south") else (h, w)
            else:
                size = (long_, short) if s in ("north", "south") else (short, long_)
            edge = box.edge(s)
            wall = box.wall(s)
            starts = list(range(len(edge)))
            for i in self.rng.shuffled(starts)[:tries]:
                x, y = edge[i]
                if s == "south":
                    y -= size[1] - 1
                if s == "east":
                    x -= size[0] - 1
                span = size[0] if s in ("north", "south") else size[1]
                behind = wall[i: i + span]
                if len(behind) < span:
                    continue
                if need_solid and any(self.ch(c) != "#" for c in behind):
                    continue
                obj = self.place(category, x, y, size, color, state, room=box.name)
                if obj is not None:
                    return obj
        return None

    def corner(self, box: Box, category: str, color: str | None = None) -> SceneObject | None:
        corners = [(box.x, box.y), (box.x1, box.y), (box.x, box.y1), (box.x1, box.y1)]
        for x, y in self.rng.shuffled(corners):
            obj = self.place(category, x, y, color=color, room=box.name)
            if obj is not None:
                return obj
        return None

    def anywhere(self, box: Box, category: str, color: str | None = None,
                 state: str | None = None, tries: int = 30,
                 margin: int = 0) -> SceneObject | None:
        w, h = CATEGORIES[category].size
        for _ in range(tries):
            x = self.rng.int(box.x + margin, box.x1 - w + 1 - margin)
            y = self.rng.int(box.y + margin, box.y1 - h + 1 - margin)
            obj = self.place(category, x, y, color=color, state=state, room=box.name)
            if obj is not None:
                return obj
        return None

    def next_to(self, obj: SceneObject, category: str, color: str | None = None,
                state: str | None = None) -> SceneObject | None:
        """A 1-cell object touching ``obj`` (4-neighbours of its footprint)."""
        cells = set(obj.cells())
        around = sorted({(x + dx, y + dy) for x, y in cells
                         for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1))} - cells)
        for x, y in self.rng.shuffled(around):
            got = self.place(category, x, y, color=color, state=state)
            if got is not None:
                return got
        return None

    def region(self, name: str, cells: list[Cell], kind: str = "aisle") -> Region | None:
        """Declare an aisle over free cells (rows of cells become rectangles)."""
        free = [c for c in cells if self.free(c) and self.ch(c) == "."]
        if len(free) < 2 or len({self.room_of[c] for c in free}) != 1:
            return None
        rects = []
        for y in sorted({c[1] for c in free}):
            xs = sorted(x for x, yy in free if yy == y)
            run = [xs[0]]
            for x in xs[1:] + [None]:
                if x is not None and x == run[-1] + 1:
                    run.append(x)
                    continue
                rects.append((run[0], y, len(run), 1))
                if x is not None:
                    run = [x]
        region = Region(name=name, kind=kind, rects=rects)  # type: ignore[arg-type]
        for c in free:
            self.keep_free.add(c)
        self.regions.append(region)
        return region

    # -- output -----------------------------------------------------------------------------

    def build(self, start: Start | None = None) -> Scene:
        rooms = [Room(name=b.name, type=b.type, rects=[(b.x, b.y, b.w, b.h)])
                 for b in self.boxes.values()]
        return Scene(name=self.name, scenario=self.scenario, cell_size=self.cell_size,
                     plan=["".join(row) for row in self.grid], rooms=rooms,
                     regions=self.regions, objects=self.objects, start=start)


def split_band(rng: Rng, builder: Builder, x0: int, x1: int, y: int, h: int,
               specs: list[tuple[str, str, int]]) -> list[Box]:
    """Rooms side by side in one band from x0 to x1 (floor columns, walls between them).

    ``specs``: (name, type, minimum width); the order is shuffled and the first room
    (after shuffling, the widest minimum) takes the spare columns.
    """
    order = rng.shuffled(specs)
    total = x1 - x0 + 1 - (len(order) - 1)
    spare = total - sum(w for _, _, w in order)
    if spare < 0:
        raise ValueError("band too narrow for its rooms")
    widest = max(range(len(order)), key=lambda i: order[i][2])
    widths = [w for _, _, w in order]
    widths[widest] += spare
    boxes, x = [], x0
    for (name, type_, _), w in zip(order, widths, strict=True):
        boxes.append(builder.room(name, type_, x, y, w, h))
        x += w + 1
    return boxes


def exterior_sides(builder: Builder, box: Box) -> list[str]:
    """The sides of a room that are the building's outer wall."""
    out = []
    for side in ("north", "south", "west", "east"):
        wall = box.wall(side)
        x, y = wall[0]
        outside = {"north": (x, y - 1), "south": (x, y + 1), "west": (x - 1, y),
                   "east": (x + 1, y)}[side]
        if builder.ch(outside) == " ":
            out.append(side)
    return out
