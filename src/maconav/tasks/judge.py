"""Ground truth for scoring: key points, their ordered progress, the judge's report.

Only ``tasks/``, the robots' judge side and ``eval/`` use this module; agents
never see a ``JudgeReport``.

Progress follows BabyAI's verifier exactly: key points come in groups that are
done in order; inside a group any order is fine ("go to A and go to B"). After
every action the cell in front of the robot is tested against the pending key
points of the current group; when a group completes, the next group is tested
against the same cell at once (as ``BeforeInstr`` does).

>>> p = OrderedProgress([KeyPoint(phrase="a", group=0, cells=[(1, 0)]),
...                      KeyPoint(phrase="b", group=1, cells=[(2, 0)])])
>>> p.update(front=(1, 0), t=3); p.update(front=(2, 0), t=5); p.reached_at
[3, 5]
"""

from __future__ import annotations

from pydantic import Field

from maconav.types import Model

Cell = tuple[float, float]


class KeyPoint(Model):
    """One target of the instruction: any of ``cells`` satisfies it (metres, judge frame)."""

    phrase: str
    group: int
    cells: list[Cell]


class JudgeReport(Model):
    """Everything the metrics need about one episode, from the judge's side."""

    key_points: list[KeyPoint]
    positions: list[Cell] = Field(description="x_0..x_T, metres, judge frame")
    actions: list[str] = Field(description="a_1..a_T, Stop included")
    stopped: bool
    stop_required: bool = True
    completed_at: int | None = Field(description="action count when the mission completed")
    reached_at: list[int | None] = Field(description="per key point, action count when reached")
    oracle_actions: int | None = Field(default=None, description="L*, Stop included")
    cell_size: float = 1.0
    verifier_completed_at: int | None = Field(
        default=None, description="what the simulator's own verifier reported, for cross-checks"
    )

    @property
    def success(self) -> bool:
        if self.completed_at is None:
            return False
        return self.stopped or not self.stop_required

    @property
    def key_points_reached(self) -> int:
        return sum(t is not None for t in self.reached_at)


class OrderedProgress:
    """Tracks which key points are reached, in order, under the verifier's semantics."""

    def __init__(self, key_points: list[KeyPoint]) -> None:
        self.key_points = key_points
        self.groups = sorted({k.group for k in key_points})
        self.reached_at: list[int | None] = [None] * len(key_points)
        self._group = 0
        self._cells = [set(k.cells) for k in key_points]

    @property
    def complete(self) -> bool:
        return self._group >= len(self.groups)

    @property
    def completed_at(self) -> int | None:
        return max(self.reached_at) if self.complete and self.reached_at else None  # type: ignore[type-var]

    def update(self, front: Cell, t: int) -> None:
        """Test the cell in front of the robot after action number ``t``."""
        while not self.complete:
            group = self.groups[self._group]
            pending = [i for i, k in enumerate(self.key_points)
                       if k.group == group and self.reached_at[i] is None]
            for i in pending:
                if front in self._cells[i]:
                    self.reached_at[i] = t
            if any(self.reached_at[i] is None for i in pending):
                return
            self._group += 1
