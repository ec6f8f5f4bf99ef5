"""How the Master coordinates its agents: the full policy, or the no-master pipeline.

A coordination policy answers the three questions where MA-CoNav's Master differs
from a fixed pipeline (paper §4.3, "w/o Master"): which pending subtask to pursue,
which subtasks to verify after an action, and whether local reflection (with its
memory checks and the comparison of outcomes with expectations) runs at all.

>>> from maconav.types import LandmarkSpec, Subtask
>>> a = Subtask(index=0, text="", landmark=LandmarkSpec(label="ball"), group=0)
>>> b = Subtask(index=1, text="", landmark=LandmarkSpec(label="key"), group=0)
>>> FIXED_PIPELINE.to_verify([a, b], focus=b) == [b]
True
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

from maconav.types import StepRecord, Subtask

#: The executor's choice among interchangeable subtasks (``SubtaskChooser.choose``).
ChooseSubtask = Callable[[Sequence[Subtask], Sequence[StepRecord]], Subtask]


class Coordination(Protocol):
    """The Master's choices that the no-master ablation takes away."""

    @property
    def reflects(self) -> bool:
        """Local reflection runs (pre-/post-action checks, memory risk, REFLECTION)."""
        ...

    def focus(self, pending: Sequence[Subtask], choose: ChooseSubtask,
              history: Sequence[StepRecord]) -> Subtask:
        """The subtask to pursue now, among the pending ones of the current group."""
        ...

    def to_verify(self, pending: Sequence[Subtask], focus: Subtask | None) -> list[Subtask]:
        """The pending subtasks the planner verifies after an action."""
        ...


@dataclass(frozen=True)
class MasterCoordination:
    """The Master: the executor picks among interchangeable subtasks (nearest first),
    every pending subtask is verified, and local reflection checks every action."""

    reflects: bool = True

    def focus(self, pending: Sequence[Subtask], choose: ChooseSubtask,
              history: Sequence[StepRecord]) -> Subtask:
        return choose(pending, history)

    def to_verify(self, pending: Sequence[Subtask], focus: Subtask | None) -> list[Subtask]:
        return list(pending)


@dataclass(frozen=True)
class FixedPipeline:
    """No Master: subtasks in plan order, only the focused one verified, no reflection,
    no memory checks, outcomes never compared with what was expected."""

    reflects: bool = False

    def focus(self, pending: Sequence[Subtask], choose: ChooseSubtask,
              history: Sequence[StepRecord]) -> Subtask:
        return pending[0]

    def to_verify(self, pending: Sequence[Subtask], focus: Subtask | None) -> list[Subtask]:
        return [s for s in pending if s is focus] or list(pending[:1])


MASTER = MasterCoordination()
FIXED_PIPELINE = FixedPipeline()
