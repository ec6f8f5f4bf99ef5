"""Breadth-first search over (vertex, heading) states that expands only as far as asked.

Every action costs one, so the search grows level by level: once the states of a
level are all expanded, every state within one more action is known with its
final distance and parent. A planner can therefore stop as soon as nothing beyond
the current level could change its answer, and resume if it needs more.
Successors come in the executor's order (TurnLeft, TurnRight, MoveForward), over the
map's forward table (:meth:`maconav.map.GeoTopoMap.forward_table`), so the parents
found are those of a full BFS.

>>> forward = [[1, None, None, None], [None, None, 0, None]]  # v0 —(+x)— v1
>>> search = LevelSearch(forward, (0, 0))
>>> search.run()
>>> search.dist[(1, 0)], search.parent[(1, 0)][1].value
(1, 'MoveForward')
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence

from maconav.types import Action

State = tuple[int, int]  # (vertex, heading index)


class LevelSearch:
    """A resumable BFS from ``start``; ``forbidden`` is excluded as the first action."""

    def __init__(self, forward: Sequence[Sequence[int | None]], start: State,
                 forbidden: Action | None = None) -> None:
        self.start = start
        self.dist: dict[State, float] = {start: 0}
        self.parent: dict[State, tuple[State, Action]] = {}
        self._forward = forward
        self._forbidden = forbidden
        self._queue: deque[State] = deque([start])
        self._level = 0  # distance of the states waiting in the queue

    @classmethod
    def settled(cls, start: State, dist: dict[State, float],
                parent: dict[State, tuple[State, Action]]) -> LevelSearch:
        """A finished search with these results (e.g. a Dijkstra's): nothing to expand."""
        search = cls([], start)
        search.dist, search.parent = dist, parent
        search._queue.clear()
        return search

    @property
    def done(self) -> bool:
        """Every reachable state is known."""
        return not self._queue

    @property
    def level(self) -> int:
        """The distance of the states still to expand: every state nearer is expanded,
        every state up to ``level + 1`` away is known (once ``done``, all are)."""
        return self._level

    def expand_level(self) -> list[State]:
        """Expand the states of the current level; returns the states found one level on."""
        forward, dist, parent, queue = self._forward, self.dist, self.parent, self._queue
        left, right, ahead = Action.TURN_LEFT, Action.TURN_RIGHT, Action.MOVE_FORWARD
        forbidden = self._forbidden
        d = self._level + 1
        found: list[State] = []
        for _ in range(len(queue)):
            state = queue.popleft()
            v, h = state
            first = state == self.start
            nxt = (v, (h + 1) % 4)
            if nxt not in dist and not (first and forbidden is left):
                dist[nxt] = d
                parent[nxt] = (state, left)
                found.append(nxt)
            nxt = (v, (h - 1) % 4)
            if nxt not in dist and not (first and forbidden is right):
                dist[nxt] = d
                parent[nxt] = (state, right)
                found.append(nxt)
            u = forward[v][h]
            if u is not None:
                nxt = (u, h)
                if nxt not in dist and not (first and forbidden is ahead):
                    dist[nxt] = d
                    parent[nxt] = (state, ahead)
                    found.append(nxt)
        queue.extend(found)
        self._level = d
        return found

    def run(self) -> None:
        """Expand everything reachable."""
        while self._queue:
            self.expand_level()

    def reach(self, goals: set[State]) -> None:
        """Expand until the nearest of ``goals`` (other than the start) and every state
        as near are known, or everything reachable is (nothing, without goals)."""
        goals = goals - {self.start}
        if not goals:
            return
        while self._queue and not any(g in self.dist for g in goals):
            self.expand_level()
