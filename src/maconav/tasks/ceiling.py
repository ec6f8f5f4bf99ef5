"""Layout-aware searchers: how short a search is when the floor plan is known and the
targets are not (PRIVILEGED; for evaluation, like :mod:`maconav.tasks.oracle`).

An agent that sees only what its views show pays twice on the way to a target it has
not seen: for not knowing which room holds the target, and for not knowing the rooms.
The searchers here pay only the first price. They are given the true floor plan of a
MiniGrid room grid (every wall, door and room; on hazard levels the glass panes too, as
the oracle's passable cells leave them out), not where the objects are:

- a room is revealed, with all it holds, the moment the searcher stands inside it or in
  one of its doorways (the four-view panorama from a doorway covers a BabyAI room), or
  once the four views (MiniGrid's own visibility rule, as ``MiniGridRobot.observe``
  captures them) have shown all its cells; an object the views show is known too;
- a known target is approached by the shortest way, as the oracle would;
- otherwise a :class:`RoomOrder` picks the room to reveal next, the target taken to be
  equally likely in any room not revealed yet.

Their SPL estimates the best an observation-only agent can reach. It is not a strict
bound: an order that minimises the expected length need not maximise SPL, and no order
here is proven the best. But an agent that does not know the layout has strictly less
to go on than one that does.

>>> from maconav.tasks.suites import get_suite
>>> robot = get_suite("chain-3").make_robot(0)
>>> _ = robot.reset()
>>> plan = layout_search_plan(robot.judge, ExpectedCost())
>>> plan[-1].value
'Stop'
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cache
from typing import Protocol

from maconav.robots.minigrid import DIR_VEC, MiniGridJudge, visible_cells
from maconav.tasks.oracle import Oracle
from maconav.types import Action

Cell = tuple[int, int]
GridPose = tuple[int, int, int]  # x, y, MiniGrid heading


@dataclass(frozen=True)
class Trip:
    """The way from a cell to the nearest doorway of a room, cell by cell."""

    doorway: Cell
    length: int
    reveals: frozenset[int]  # the rooms whose doorways or insides the way passes


@dataclass
class FloorPlan:
    """Passable cells and rooms (inside cells, doorway cells) of a grid."""

    passable: set[Cell]
    rooms: list[set[Cell]]
    doorways: list[set[Cell]]
    room_of: dict[Cell, set[int]] = field(init=False)

    def __post_init__(self) -> None:
        self.room_of = {}
        for r, (inside, doors) in enumerate(zip(self.rooms, self.doorways, strict=True)):
            for cell in inside | doors:
                self.room_of.setdefault(cell, set()).add(r)
        self._paths: dict[Cell, dict[Cell, Cell | None]] = {}
        self._trips: dict[tuple[Cell, int], Trip] = {}

    @classmethod
    def from_judge(cls, judge: MiniGridJudge) -> FloorPlan:
        """The floor plan of a MiniGrid room grid (BabyAI levels, ``chain-*``)."""
        rows = getattr(judge.env, "room_grid", None)
        if rows is None:
            raise ValueError(f"{type(judge.env).__name__} has no room grid: the layout-aware "
                             "searchers need a MiniGrid RoomGrid level (babyai-*, chain-*)")
        passable = Oracle(judge).passable
        rooms, doorways = [], []
        for row in rows:
            for room in row:
                (x0, y0), (w, h) = room.top, room.size
                inside = {(x, y) for x in range(x0 + 1, x0 + w - 1)
                          for y in range(y0 + 1, y0 + h - 1)}
                # the passable cells of the room's walls: doors, and the gaps that
                # RoomGrid.remove_wall leaves (they have no door_pos)
                walls = {(x, y) for x in range(x0, x0 + w) for y in range(y0, y0 + h)} - inside
                rooms.append(inside)
                doorways.append(walls & passable)
        return cls(passable, rooms, doorways)

    def rooms_at(self, cell: Cell) -> set[int]:
        return self.room_of.get(cell, set())

    def trip(self, source: Cell, room: int) -> Trip:
        """The shortest way (in cells) from ``source`` to a doorway of ``room``."""
        trip = self._trips.get((source, room))
        if trip is None:
            trip = self._trips[(source, room)] = self._trip(source, room)
        return trip

    def _trip(self, source: Cell, room: int) -> Trip:
        paths = self._paths.get(source)
        if paths is None:
            paths = self._paths[source] = self._bfs(source)
        best: Trip | None = None
        for door in sorted(self.doorways[room]):
            if door not in paths:
                continue
            reveals: set[int] = set()
            length = -1  # cells walked: the cells of the way less the start
            cell: Cell | None = door
            while cell is not None:
                reveals |= self.rooms_at(cell)
                cell = paths[cell]
                length += 1
            if best is None or length < best.length:
                best = Trip(door, length, frozenset(reveals))
        if best is None:
            raise ValueError(f"room {room} cannot be reached from {source}")
        return best

    def _bfs(self, source: Cell) -> dict[Cell, Cell | None]:
        parent: dict[Cell, Cell | None] = {source: None}
        queue = deque([source])
        while queue:
            x, y = queue.popleft()
            for dx, dy in DIR_VEC:
                nxt = (x + int(dx), y + int(dy))
                if nxt in self.passable and nxt not in parent:
                    parent[nxt] = (x, y)
                    queue.append(nxt)
        return parent

    def walk(self, start: GridPose, goal: Callable[[GridPose], bool]) -> list[GridPose]:
        """The poses of a shortest action sequence from ``start`` to a goal pose."""
        parent: dict[GridPose, GridPose | None] = {start: None}
        queue = deque([start])
        while queue:
            pose = queue.popleft()
            if goal(pose):
                path: list[GridPose] = []
                back: GridPose | None = pose
                while back is not None:
                    path.append(back)
                    back = parent[back]
                return path[::-1]
            x, y, d = pose
            dx, dy = (int(v) for v in DIR_VEC[d])
            for nxt in ((x, y, (d - 1) % 4), (x, y, (d + 1) % 4), (x + dx, y + dy, d)):
                if nxt[:2] in self.passable and nxt not in parent:
                    parent[nxt] = pose
                    queue.append(nxt)
        raise ValueError(f"no goal pose can be reached from {start}")


class RoomOrder(Protocol):
    """Which room to reveal next, from ``here``, among the ``unseen`` ones."""

    name: str

    def next_room(self, plan: FloorPlan, here: Cell, unseen: frozenset[int]) -> int: ...


class NearestRoom:
    """The room whose nearest doorway is the fewest cells away."""

    name = "layout-nearest"

    def next_room(self, plan: FloorPlan, here: Cell, unseen: frozenset[int]) -> int:
        return min(sorted(unseen), key=lambda r: plan.trip(here, r).length)


class ExpectedCost:
    """The first room of the order that minimises the expected number of cells walked
    until the target's room is revealed, the target equally likely in every unseen
    room: a dynamic programme over (doorway, rooms still unseen), rooms passed on the
    way counted as revealed. Written here because the state space (a doorway and a
    subset of at most nine rooms) is small and no library solves this search problem."""

    name = "layout-expected"

    def next_room(self, plan: FloorPlan, here: Cell, unseen: frozenset[int]) -> int:
        return self._solve(plan, here, unseen)[1]

    def expected(self, plan: FloorPlan, here: Cell, unseen: frozenset[int]) -> float:
        """The expected cells walked, in the best order, until the target is revealed."""
        return self._solve(plan, here, unseen)[0]

    @staticmethod
    def _solve(plan: FloorPlan, here: Cell, unseen: frozenset[int]) -> tuple[float, int]:
        @cache
        def value(source: Cell, left: frozenset[int]) -> tuple[float, int]:
            best = (math.inf, -1)
            for room in sorted(left):
                trip = plan.trip(source, room)
                rest = left - trip.reveals
                tail = value(trip.doorway, rest)[0] if rest else 0.0
                best = min(best, (trip.length + len(rest) / len(left) * tail, room))
            return best

        return value(here, unseen)


class SoonestFound:
    """The first room of the order that maximises the expected ``1 / (slack + cells
    walked until the target's room is revealed)``, the target equally likely in every
    unseen room. SPL scores an episode by L*/NL, so finding the target early weighs
    more than the mean length says: ``slack`` stands for the rest of the episode's
    actions (as ``slack`` grows this order tends to :class:`ExpectedCost`'s). A
    branch-and-bound search over orders, nearest rooms tried first."""

    name = "layout-soonest"

    def __init__(self, slack: float = 10.0) -> None:
        self.slack = slack

    def next_room(self, plan: FloorPlan, here: Cell, unseen: frozenset[int]) -> int:
        best = [-1.0, -1.0]  # score, first room

        def search(source: Cell, left: frozenset[int], walked: int, score: float,
                   first: int) -> None:
            if not left:
                if score > best[0]:
                    best[0], best[1] = score, first
                return
            if score + len(left) / (walked + 1 + self.slack) <= best[0]:
                return  # even revealing every room left at the next cell would not win
            for room in sorted(left, key=lambda r: (plan.trip(source, r).length, r)):
                trip = plan.trip(source, room)
                at = walked + trip.length
                search(trip.doorway, left - trip.reveals, at,
                       score + len(left & trip.reveals) / (at + self.slack),
                       room if first < 0 else first)

        search(here, unseen, 0, 0.0, -1)
        return int(best[1])


class Sight:
    """The cells the four views show from a cell (walls and closed doors block)."""

    def __init__(self, judge: MiniGridJudge) -> None:
        self._env = judge.env
        self._cache: dict[Cell, frozenset[Cell]] = {}

    def cells(self, here: Cell) -> frozenset[Cell]:
        seen = self._cache.get(here)
        if seen is None:
            seen = self._cache[here] = self._look(here)
        return seen

    def _look(self, here: Cell) -> frozenset[Cell]:
        env = self._env
        saved = (env.agent_pos, env.agent_dir)
        seen: set[Cell] = set()
        try:
            env.agent_pos = here
            for d in range(4):
                env.agent_dir = d
                seen.update(cell for *_, cell in visible_cells(env))
        finally:
            env.agent_pos, env.agent_dir = saved
        return frozenset(seen)


def layout_search_plan(judge: MiniGridJudge, order: RoomOrder) -> list[Action]:
    """The actions (Stop included) of the layout-aware searcher that reveals rooms in
    ``order`` from the judge's start state. The simulator is left as it was."""
    plan = FloorPlan.from_judge(judge)
    oracle = Oracle(judge)
    sight = Sight(judge)
    pose: GridPose = (*judge.start_pos, judge.start_dir)
    seen: set[Cell] = set()
    revealed: set[int] = set()

    def look(at: GridPose) -> None:
        seen.update(sight.cells(at[:2]))
        revealed.update(plan.rooms_at(at[:2]))
        revealed.update(r for r, inside in enumerate(plan.rooms)
                        if r not in revealed and inside <= seen)

    def known_targets(progress: tuple[int, int]) -> set[Cell]:
        group, mask = progress
        return {c for bit, kp in enumerate(oracle.members[group]) if not mask & (1 << bit)
                for c in oracle.cells[kp] if c in seen or plan.rooms_at(c) & revealed}

    look(pose)
    progress = oracle.advance(0, 0, _front(pose), pose[:2])
    poses = [pose]
    while progress[0] < len(oracle.groups):
        before = progress
        targets = known_targets(progress)
        room = -1
        if targets:
            path = plan.walk(pose, _facing(frozenset(targets)))
        else:
            unseen = frozenset(range(len(plan.rooms))) - revealed
            if not unseen:
                raise ValueError("every room is revealed and a target is still unseen")
            room = order.next_room(plan, pose[:2], unseen)
            path = plan.walk(pose, _onto(frozenset(plan.doorways[room])))
        for pose in path[1:]:
            poses.append(pose)
            look(pose)
            progress = oracle.advance(*progress, _front(pose), pose[:2])
            if progress != before or (room >= 0 and (room in revealed
                                                     or known_targets(progress))):
                break
    return [_action(a, b) for a, b in zip(poses, poses[1:], strict=False)] + [Action.STOP]


def _facing(cells: frozenset[Cell]) -> Callable[[GridPose], bool]:
    return lambda pose: _front(pose) in cells


def _onto(cells: frozenset[Cell]) -> Callable[[GridPose], bool]:
    return lambda pose: pose[:2] in cells


def _front(pose: GridPose) -> Cell:
    x, y, d = pose
    return x + int(DIR_VEC[d][0]), y + int(DIR_VEC[d][1])


def _action(before: GridPose, after: GridPose) -> Action:
    """The action between consecutive poses (the oracle's action model)."""
    if before[:2] != after[:2]:
        return Action.MOVE_FORWARD
    return Action.TURN_LEFT if after[2] == (before[2] - 1) % 4 else Action.TURN_RIGHT


ORDERS: dict[str, RoomOrder] = {o.name: o for o in (NearestRoom(), ExpectedCost(),
                                                    SoonestFound())}
