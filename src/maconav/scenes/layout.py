"""A validated scene compiled for queries: rooms per cell, objects per cell, doorways,
walkable cells, shortest paths and the spatial relations instructions talk about.

This is the ground-truth side (like ``tasks/``): agents never see it.

>>> from maconav.scenes.format import Room, Scene, SceneObject
>>> scene = Scene(name="two rooms", plan=["#######", "#..+..#", "#######"],
...               rooms=[Room(name="hall", type="hallway", rects=[(1, 1, 2, 1)]),
...                      Room(name="den", type="living room", rects=[(4, 1, 2, 1)])],
...               objects=[SceneObject(category="sofa", at=(5, 1), size=(1, 1))])
>>> m = SceneMap(scene)
>>> m.doorways[0].name(), m.room_at[(5, 1)], sorted(m.relations("sofa-1"))
('doorway between the den and the hall', 'den', ['against_wall', 'in_corner'])
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass, field

from maconav.scenes.format import DOORWAYS, WALKABLE, Cell, Scene, SceneObject

NEIGHBOURS4 = ((1, 0), (0, 1), (-1, 0), (0, -1))
NEIGHBOURS8 = (*NEIGHBOURS4, (1, 1), (1, -1), (-1, 1), (-1, -1))
DOOR_WORDS = {"+": "doorway", "D": "door", "G": "glass door"}


@dataclass
class Doorway:
    """A way between two rooms: adjacent ``+``/``D``/``G`` cells of one kind."""

    kind: str
    cells: list[Cell]
    rooms: tuple[str, str]

    @property
    def ref(self) -> str:
        x, y = self.cells[0]
        return f"doorway:{x},{y}"

    @property
    def word(self) -> str:
        return DOOR_WORDS[self.kind]

    def name(self) -> str:
        return f"{self.word} between the {self.rooms[0]} and the {self.rooms[1]}"


@dataclass
class SceneMap:
    """Everything about a scene's geometry, computed once."""

    scene: Scene
    room_at: dict[Cell, str] = field(init=False)
    object_at: dict[Cell, str] = field(init=False)
    objects: dict[str, SceneObject] = field(init=False)
    doorways: list[Doorway] = field(init=False)
    walkable: set[Cell] = field(init=False)
    windows: set[Cell] = field(init=False)
    walls: set[Cell] = field(init=False)

    def __post_init__(self) -> None:
        scene = self.scene
        self.width, self.height = scene.width, scene.height
        self.room_at = {c: room.name for room in scene.rooms for c in room.cells()}
        self.objects = {o.id: o for o in scene.objects if o.id is not None}
        self.object_at = {c: o.id for o in scene.objects for c in o.cells()
                          if o.id is not None}
        self.windows, self.walls = set(), set()
        self.walkable = set()
        for y, row in enumerate(scene.plan):
            for x, ch in enumerate(row):
                if ch == "W":
                    self.windows.add((x, y))
                elif ch in "# ":
                    self.walls.add((x, y))
                elif ch in WALKABLE and (x, y) not in self.object_at:
                    self.walkable.add((x, y))
        self.doorways = self._doorways()
        self._relations: dict[str, set[str]] = {}
        self._touching: dict[str, set[str]] = {}

    # -- cells ----------------------------------------------------------------------------

    def char(self, cell: Cell) -> str:
        x, y = cell
        if 0 <= y < self.height and 0 <= x < len(self.scene.plan[y]):
            return self.scene.plan[y][x]
        return " "

    def solid(self, cell: Cell) -> bool:
        """Wall, window or outside (what 'against the wall' and corners are made of)."""
        return self.char(cell) in "#W "

    def _doorways(self) -> list[Doorway]:
        seen: set[Cell] = set()
        out = []
        for y, row in enumerate(self.scene.plan):
            for x, ch in enumerate(row):
                if ch not in DOORWAYS or (x, y) in seen:
                    continue
                group, queue = [], deque([(x, y)])
                seen.add((x, y))
                while queue:
                    c = queue.popleft()
                    group.append(c)
                    for dx, dy in NEIGHBOURS4:
                        n = (c[0] + dx, c[1] + dy)
                        if n not in seen and self.char(n) == ch:
                            seen.add(n)
                            queue.append(n)
                rooms = sorted({self.room_at[n] for c in group for n in _around(c, NEIGHBOURS4)
                                if n in self.room_at})
                pair = (rooms[0], rooms[-1]) if rooms else ("", "")
                out.append(Doorway(ch, sorted(group), pair))
        return out

    def doorway(self, ref: str) -> Doorway:
        where = ref.removeprefix("doorway:").replace(" ", "")
        for d in self.doorways:
            if where in {f"{x},{y}" for x, y in d.cells}:
                return d
        raise KeyError(f"no doorway {ref!r}")

    def room_free_cells(self, name: str) -> list[Cell]:
        return sorted(c for c, r in self.room_at.items() if r == name and c in self.walkable)

    def region_cells(self, ref: str) -> list[Cell]:
        """Walkable cells of ``room:<name>``, ``region:<name>`` or ``doorway:<x>,<y>``."""
        kind, _, name = ref.partition(":")
        if kind == "room":
            self.scene.room(name)
            return self.room_free_cells(name)
        if kind == "region":
            for region in self.scene.regions:
                if region.name == name:
                    return sorted(region.cells())
            raise KeyError(f"no region {name!r}")
        if kind == "doorway":
            return list(self.doorway(ref).cells)
        raise KeyError(f"unknown reference {ref!r}")

    def approach_cells(self, object_id: str) -> list[Cell]:
        """Walkable cells 4-adjacent to the object (where the robot can stand facing it)."""
        cells = set(self.objects[object_id].cells())
        return sorted({n for c in cells for n in _around(c, NEIGHBOURS4)
                       if n in self.walkable and n not in cells})

    # -- connectivity -----------------------------------------------------------------------

    def reachable(self, start: Cell | Iterable[Cell]) -> set[Cell]:
        starts = [start] if isinstance(start, tuple) else list(start)
        seen = {s for s in starts if s in self.walkable}
        queue = deque(seen)
        while queue:
            c = queue.popleft()
            for n in _around(c, NEIGHBOURS4):
                if n in self.walkable and n not in seen:
                    seen.add(n)
                    queue.append(n)
        return seen

    def path(self, start: Cell, goals: Iterable[Cell]) -> list[Cell] | None:
        """A shortest walkable cell path from ``start`` to any goal (BFS, deterministic)."""
        goal_set = set(goals)
        parent: dict[Cell, Cell | None] = {start: None}
        queue = deque([start])
        while queue:
            c = queue.popleft()
            if c in goal_set:
                out = [c]
                while parent[out[-1]] is not None:
                    out.append(parent[out[-1]])  # type: ignore[arg-type]
                return out[::-1]
            for n in _around(c, NEIGHBOURS4):
                if n in self.walkable and n not in parent:
                    parent[n] = c
                    queue.append(n)
        return None

    # -- relations ------------------------------------------------------------------------

    def room_of(self, object_id: str) -> str:
        return self.room_at[self.objects[object_id].cells()[0]]

    def touching(self, object_id: str) -> set[str]:
        """Other objects whose footprint touches this one's (8-neighbourhood)."""
        if object_id not in self._touching:
            cells = set(self.objects[object_id].cells())
            self._touching[object_id] = {
                self.object_at[n] for c in cells for n in _around(c, NEIGHBOURS8)
                if n in self.object_at and self.object_at[n] != object_id}
        return self._touching[object_id]

    def between(self, object_id: str) -> set[tuple[str, str]]:
        """Pairs (a, b), a < b, of objects on opposite sides of one footprint cell."""
        out = set()
        for x, y in self.objects[object_id].cells():
            for dx, dy in ((1, 0), (0, 1)):
                a = self.object_at.get((x - dx, y - dy))
                b = self.object_at.get((x + dx, y + dy))
                if a and b and a != b and object_id not in (a, b):
                    out.add((min(a, b), max(a, b)))
        return out

    def relations(self, object_id: str) -> set[str]:
        """The anchor-free relations that hold: by_window, against_wall, in_corner,
        by_door (a door or glass door), by_doorway (an open doorway)."""
        if object_id in self._relations:
            return self._relations[object_id]
        cells = self.objects[object_id].cells()
        out = set()
        for c in cells:
            if any(n in self.windows for n in _around(c, NEIGHBOURS8)):
                out.add("by_window")
            if any(self.char(n) == "#" for n in _around(c, NEIGHBOURS4)):
                out.add("against_wall")
            x, y = c
            if (self.solid((x - 1, y)) or self.solid((x + 1, y))) and \
                    (self.solid((x, y - 1)) or self.solid((x, y + 1))):
                out.add("in_corner")
            for n in _around(c, NEIGHBOURS8):
                ch = self.char(n)
                if ch in "DG":
                    out.add("by_door")
                elif ch == "+":
                    out.add("by_doorway")
        self._relations[object_id] = out
        return out


def _around(cell: Cell, offsets: tuple[Cell, ...]) -> Iterable[Cell]:
    x, y = cell
    return ((x + dx, y + dy) for dx, dy in offsets)
