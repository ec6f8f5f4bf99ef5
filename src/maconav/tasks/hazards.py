"""Hazard levels: the failure modes the paper names, on MiniGrid's room grid.

- **Glass** (``GlassPane``): blocks motion like a wall but lets sight through,
  and is perceived as walkable floor with probability ``glass_as_floor``. It
  sits in doorways on the routes between consecutive targets, and only in
  doorways whose loss keeps every room reachable, so another route always
  exists. Its cue is "glare" on the floor, which is ambiguous: polished but open
  doorways (decoys) show the same glare.
- **Dead ends**: one-wide corridors closed at one end inside some rooms, where
  frontier exploration wanders in and has to come back.
- **Perception noise**: ``maconav.robots.perception.PerceptionNoise`` on any suite.

The judge knows every hazard's ground truth (``glass_cells``, ``glare_cells``,
``dead_end_cells``); the agents see only percepts.

>>> env = HazardLevel(num_targets=3, glass_panes=2)
>>> _ = env.reset(seed=0)
>>> len(env.glass_cells)
2
"""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np
from minigrid.core.world_object import Wall
from minigrid.utils.rendering import fill_coords, point_in_rect

from maconav.robots.perception import Percept
from maconav.tasks.levels import ChainLevel

Cell = tuple[int, int]
Doorway = tuple[tuple[int, int], tuple[int, int]]  # the two rooms it joins


class GlassPane(Wall):
    """A transparent pane: blocks motion, lets light (and sight) through."""

    def __init__(self) -> None:
        super().__init__("blue")

    def see_behind(self) -> bool:
        return True

    def render(self, img: np.ndarray) -> np.ndarray:
        fill_coords(img, point_in_rect(0, 1, 0, 1), np.array([170, 220, 240]))
        fill_coords(img, point_in_rect(0.45, 0.55, 0, 1), np.array([90, 150, 190]))
        return img


class HazardLevel(ChainLevel):
    """An ordered chain of targets with glass doorways, glare decoys and dead ends."""

    def __init__(
        self,
        num_targets: int = 3,
        glass_panes: int = 2,
        decoys: int = 2,
        dead_ends: int = 0,
        glass_as_floor: float = 0.9,
        glare_on_glass: float = 0.9,
        glare_on_decoy: float = 0.9,
        **kwargs: Any,
    ) -> None:
        self.glass_panes = glass_panes
        self.decoys = decoys
        self.dead_ends = dead_ends
        self.glass_as_floor = glass_as_floor
        self.glare_on_glass = glare_on_glass
        self.glare_on_decoy = glare_on_decoy
        self.glass_cells: set[Cell] = set()
        self.glare_cells: set[Cell] = set()
        self.dead_end_cells: set[Cell] = set()
        super().__init__(num_targets=num_targets, **kwargs)

    # -- generation --------------------------------------------------------------------------

    def gen_mission(self) -> None:
        self.glass_cells, self.glare_cells, self.dead_end_cells = set(), set(), set()
        doorways = self._open_every_wall()
        for _ in range(self.dead_ends):
            self._add_dead_end()
        targets = self.place_objects()
        self.place_agent()
        start_room = self.room_from_pos(*self.agent_pos)
        rooms = [(start_room.top[0] // (self.room_size - 1),
                  start_room.top[1] // (self.room_size - 1)), *self.target_rooms]
        self._glaze(doorways, rooms)
        self.check_objs_reachable()
        self.instrs = self.chain_mission(targets)

    def _open_every_wall(self) -> dict[Doorway, Cell]:
        """A closed door on every wall between two rooms; returns doorway → cell."""
        doorways = {}
        for j in range(self.num_rows):
            for i in range(self.num_cols):
                for k, (di, dj) in ((0, (1, 0)), (1, (0, 1))):
                    if self.get_room(i, j).neighbors[k] is None:
                        continue
                    _, pos = self.add_door(i, j, k, locked=False)
                    doorways[((i, j), (i + di, j + dj))] = (int(pos[0]), int(pos[1]))
        return doorways

    def _glaze(self, doorways: dict[Doorway, Cell], rooms: list[tuple[int, int]]) -> None:
        """Glass in doorways on the routes between consecutive rooms, then glare decoys."""
        on_route: list[Doorway] = []
        for a, b in zip(rooms, rooms[1:], strict=False):
            for edge in _room_path(set(doorways), a, b):
                if edge not in on_route:
                    on_route.append(edge)
        rest = [d for d in doorways if d not in on_route]
        self.np_random.shuffle(rest)
        open_edges = set(doorways)
        for edge in on_route + rest:
            if len(self.glass_cells) >= self.glass_panes:
                break
            if _connected(open_edges - {edge}, self.num_cols, self.num_rows):
                open_edges.discard(edge)
                cell = doorways[edge]
                self.grid.set(*cell, GlassPane())
                self.glass_cells.add(cell)
        for edge in [d for d in rest if d in open_edges][: self.decoys]:
            cell = doorways[edge]
            self.grid.set(*cell, None)  # an open, polished doorway
            self.glare_cells.add(cell)

    def _add_dead_end(self) -> None:
        """A one-wide corridor along a room wall, open at one end only."""
        i, j = self._rand_int(0, self.num_cols), self._rand_int(0, self.num_rows)
        room = self.get_room(i, j)
        (x0, y0), size = room.top, room.size
        doors = {tuple(int(v) for v in p) for p in room.door_pos if p is not None}
        vertical = self._rand_bool()
        for step in range(1, size[1] - 2 if vertical else size[0] - 2):
            cell = (x0 + 2, y0 + step) if vertical else (x0 + step, y0 + 2)
            near_door = any(abs(cell[0] - d[0]) + abs(cell[1] - d[1]) <= 2 for d in doors)
            if self.grid.get(*cell) is None and not near_door:
                self.grid.set(*cell, Wall())
        corridor = [(x0 + 1, y0 + s) for s in range(1, size[1] - 2)] if vertical else \
            [(x0 + s, y0 + 1) for s in range(1, size[0] - 2)]
        self.dead_end_cells.update(c for c in corridor if self.grid.get(*c) is None)

    # -- perception --------------------------------------------------------------------------

    def perceive_cell(self, cell: Cell, percept: Percept, rng: np.random.Generator) -> Percept:
        """The scene's perception model: glass often looks like (glaring) floor."""
        if cell in self.glass_cells:
            if rng.random() < self.glass_as_floor:
                return Percept(None, state="glare" if rng.random() < self.glare_on_glass else None)
            return Percept("glass", "blue")
        if cell in self.glare_cells and percept.label is None:
            return Percept(None, state="glare" if rng.random() < self.glare_on_decoy else None)
        return percept


def _room_path(edges: set[Doorway], a: tuple[int, int], b: tuple[int, int]) -> list[Doorway]:
    """Doorways of one shortest room-to-room path (BFS, deterministic)."""
    parent: dict[tuple[int, int], tuple[tuple[int, int], Doorway] | None] = {a: None}
    queue = deque([a])
    while queue:
        room = queue.popleft()
        if room == b:
            break
        for edge in sorted(edges):
            if room in edge:
                other = edge[1] if edge[0] == room else edge[0]
                if other not in parent:
                    parent[other] = (room, edge)
                    queue.append(other)
    path, room = [], b
    while parent.get(room) is not None:
        room, edge = parent[room]  # type: ignore[misc]
        path.append(edge)
    return path[::-1]


def _connected(edges: set[Doorway], cols: int, rows: int) -> bool:
    seen = {(0, 0)}
    stack = [(0, 0)]
    while stack:
        room = stack.pop()
        for a, b in edges:
            for here, other in ((a, b), (b, a)):
                if here == room and other not in seen:
                    seen.add(other)
                    stack.append(other)
    return len(seen) == cols * rows
