"""The oracle: the minimum number of actions (Stop included) that completes a mission.

A breadth-first search over (cell, heading, verifier progress) in the full
simulator grid, with the same action model as ``MiniGridRobot`` (MoveForward
through a closed unlocked door is one action; a blocked MoveForward leaves the
pose unchanged but the verifier still looks at the front cell) and the same
progress rule as the judge (including the verifier's look at a closed door while
MoveForward toggles it open). Its length is L* for SPL.

>>> from maconav.tasks.suites import get_suite
>>> robot = get_suite("chain-3").make_robot(0)
>>> _ = robot.reset()
>>> plan = shortest_plan(robot.judge)
>>> plan[-1].value
'Stop'
"""

from __future__ import annotations

from collections import deque

from minigrid.core.world_object import Door

from maconav.robots.minigrid import DIR_VEC, MiniGridJudge
from maconav.types import Action

_MOVES = (Action.TURN_LEFT, Action.TURN_RIGHT, Action.MOVE_FORWARD)


class OracleError(RuntimeError):
    """The mission cannot be completed from the start (should never happen for our suites)."""


def _cells(judge: MiniGridJudge) -> tuple[set[tuple[int, int]], set[tuple[int, int]]]:
    """(passable cells, cells holding a closed unlocked door)."""
    grid = judge.env.grid
    passable, closed = set(), set()
    for j in range(grid.height):
        for i in range(grid.width):
            obj = grid.get(i, j)
            if isinstance(obj, Door) and not obj.is_locked:
                passable.add((i, j))
                if not obj.is_open:
                    closed.add((i, j))
            elif obj is None or obj.type in ("floor", "goal"):
                passable.add((i, j))
    return passable, closed


def shortest_plan(judge: MiniGridJudge) -> list[Action]:
    """The actions of one shortest successful episode from the judge's start state."""
    return oracle_for(judge).plan((judge.start_pos[0], judge.start_pos[1], judge.start_dir),
                                  0)


def oracle_for(judge: MiniGridJudge) -> Oracle:
    """The judge's own oracle if it has one (scenes: regions), else the go-to oracle."""
    make = getattr(judge, "make_oracle", None)
    return make() if make is not None else Oracle(judge)


class Oracle:
    """Breadth-first search over (cell, heading, verifier progress) on the full grid."""

    def __init__(self, judge: MiniGridJudge) -> None:
        self.passable, self.closed = _cells(judge)
        size = judge.cell_size
        self.groups = sorted({k.group for k in judge.key_points})
        self.members = [[i for i, k in enumerate(judge.key_points) if k.group == g]
                        for g in self.groups]
        self.cells = [{(round(x / size), round(y / size)) for x, y in k.cells}
                      for k in judge.key_points]
        #: key points reached by standing inside them (regions) rather than facing them
        self.inside = [False] * len(judge.key_points)
        self.reached_at = judge.progress.reached_at
        self._to_go: dict[tuple[int, ...], int] | None = None

    def progress_at(self, t: int) -> tuple[int, int]:
        """(group index, mask of reached key points in it) after ``t`` actions."""
        gi = 0
        while gi < len(self.groups):
            mask = sum(1 << bit for bit, kp in enumerate(self.members[gi])
                       if (at := self.reached_at[kp]) is not None and at <= t)
            if mask != (1 << len(self.members[gi])) - 1:
                return gi, mask
            gi += 1
        return gi, 0

    def advance(self, gi: int, mask: int, front: tuple[int, int],
                here: tuple[int, int]) -> tuple[int, int]:
        while gi < len(self.groups):
            for bit, kp in enumerate(self.members[gi]):
                if (here if self.inside[kp] else front) in self.cells[kp]:
                    mask |= 1 << bit
            if mask != (1 << len(self.members[gi])) - 1:
                break
            gi, mask = gi + 1, 0
        return gi, mask

    def step(self, state: tuple[int, ...], action: Action) -> tuple[int, ...]:
        """The robot's action model and the verifier's progress rule, on the full grid."""
        x, y, d, gi, mask = state
        nx, ny, nd = x, y, d
        progress = (gi, mask)
        if action is Action.TURN_LEFT:
            nd = (d - 1) % 4
        elif action is Action.TURN_RIGHT:
            nd = (d + 1) % 4
        elif action is Action.MOVE_FORWARD:
            ahead = (x + DIR_VEC[d][0], y + DIR_VEC[d][1])
            if ahead in self.closed:
                # the door is toggled open first and the verifier looks at it; this
                # only changes anything at the start, which was never verified
                progress = self.advance(gi, mask, ahead, (x, y))
            if ahead in self.passable:
                nx, ny = ahead
        front = (nx + DIR_VEC[nd][0], ny + DIR_VEC[nd][1])
        return (nx, ny, nd, *self.advance(*progress, front, (nx, ny)))

    def plan(self, pose: tuple[int, int, int], t: int) -> list[Action]:
        """A shortest action list (Stop included) that completes the mission from a grid
        pose (x, y, MiniGrid heading) with the progress reached after ``t`` actions."""
        start: tuple[int, ...] = (*pose, *self.progress_at(t))
        parent: dict[tuple[int, ...], tuple[tuple[int, ...], Action] | None] = {start: None}
        queue = deque([start])
        while queue:
            state = queue.popleft()
            if state[3] == len(self.groups):
                actions = [Action.STOP]
                back = parent[state]
                while back is not None:
                    state, action = back
                    actions.append(action)
                    back = parent[state]
                return actions[::-1]
            for action in _MOVES:
                nxt = self.step(state, action)
                if nxt not in parent:
                    parent[nxt] = (state, action)
                    queue.append(nxt)
        raise OracleError("no action sequence completes the mission from this state")

    def distance_to_go(self, pose: tuple[int, int, int], t: int) -> int:
        """``len(self.plan(pose, t))``, looked up in a table that one reverse BFS from the
        completed states fills for every (cell, heading, progress) on the grid; a pose
        off the table is planned forwards."""
        if self._to_go is None:
            self._to_go = self._reverse_bfs()
        state = (*pose, *self.progress_at(t))
        actions = self._to_go.get(state)
        return len(self.plan(pose, t)) if actions is None else actions

    def _reverse_bfs(self) -> dict[tuple[int, ...], int]:
        """Actions to completion (Stop included) from every state that can complete: the
        action model is applied once to each state, then a BFS runs backwards from the
        states where every group is done. A step where no key point is in the cells
        the verifier could look at (before and after, ahead and underfoot) leaves the
        progress as it was, so only the others consult ``step``."""
        done = len(self.groups)
        progress = [(gi, mask) for gi, members in enumerate(self.members)
                    for mask in range((1 << len(members)) - 1)]  # full masks move on
        key_cells = set().union(*self.cells)
        before: dict[tuple[int, ...], list[tuple[int, ...]]] = {}
        for x, y in self.passable:
            for d in range(4):
                ahead = (x + DIR_VEC[d][0], y + DIR_VEC[d][1])
                for action in _MOVES:
                    nx, ny, nd, *_ = self.step((x, y, d, done, 0), action)
                    front = (nx + DIR_VEC[nd][0], ny + DIR_VEC[nd][1])
                    plain = key_cells.isdisjoint((front, (nx, ny), (x, y), ahead))
                    for gi, mask in progress:
                        state = (x, y, d, gi, mask)
                        after = (nx, ny, nd, gi, mask) if plain else self.step(state, action)
                        before.setdefault(after, []).append(state)
        to_go = {state: 1 for state in before if state[3] == done}
        queue = deque(to_go)
        while queue:
            reached = queue.popleft()
            for earlier in before.get(reached, ()):
                if earlier not in to_go:
                    to_go[earlier] = to_go[reached] + 1
                    queue.append(earlier)
        return to_go
