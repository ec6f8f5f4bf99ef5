"""One ``typing.Protocol`` per role. Implement one to replace an agent.

Agents are deciders: they return values and never touch the robot. They see
only the instruction, the robot's own pose, its views, the outcomes of its
actions and their own memory.

>>> from maconav.agents.planning import RuleBasedPlanner
>>> isinstance(RuleBasedPlanner(), Planner)
True
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol, runtime_checkable

from maconav.map import GeoTopoMap
from maconav.types import (
    ActionOutcome,
    ActionProposal,
    Experience,
    Plan,
    Pose,
    ReflectionEvent,
    RiskAlert,
    SceneDescription,
    StepRecord,
    Subtask,
    Verification,
    Views,
)

Retrieved = list[tuple[Experience, float]]


@runtime_checkable
class Planner(Protocol):
    """Task planning: hierarchical decomposition and dynamic verification."""

    def decompose(self, instruction: str, hints: Retrieved) -> Plan:
        """S = G(N | Θ_plan): ordered, landmark-centred subtasks."""
        ...

    def verify(
        self, subtask: Subtask, description: SceneDescription, history: Sequence[StepRecord]
    ) -> Verification:
        """φ_t = V(s_i, O_t, H_t); the last history entry holds the latest outcome."""
        ...


@runtime_checkable
class Observer(Protocol):
    """Observation: four views + the subtask → a task-oriented description D_t."""

    def describe(self, views: Views, subtask: Subtask | None) -> SceneDescription: ...


@runtime_checkable
class Executor(Protocol):
    """Control execution: keeps the GeoTopoMap and chooses actions."""

    map: GeoTopoMap

    def reset(self, pose: Pose) -> None: ...

    def update_map(self, pose: Pose, description: SceneDescription, t: int) -> None: ...

    def choose(self, subtasks: Sequence[Subtask], history: Sequence[StepRecord]) -> Subtask:
        """Among subtasks that may be done in any order, the one to pursue now."""
        ...

    def decide(
        self,
        subtask: Subtask,
        description: SceneDescription,
        history: Sequence[StepRecord],
    ) -> ActionProposal:
        """a_t = π(s_current, D_t, M_t, H_t)."""
        ...

    def alternative(
        self,
        subtask: Subtask,
        description: SceneDescription,
        history: Sequence[StepRecord],
        vetoed: ActionProposal,
    ) -> ActionProposal:
        """Micro-planning after a veto: a different action for the same situation."""
        ...

    def note_risk(self, x: float, y: float, probability: float = 1.0) -> None:
        """Memory flagged the cell at (x, y) as resembling past failures."""
        ...

    def on_mismatch(self, proposal: ActionProposal, outcome: ActionOutcome) -> str:
        """Local reflection found the outcome differs from the expectation: mark the map
        (e.g. a blocked edge) and say what was marked."""
        ...


@runtime_checkable
class Memory(Protocol):
    """Memory: the full history H and the experience bank."""

    def reset(self, instruction: str) -> None: ...

    def record(self, step: StepRecord) -> None: ...

    @property
    def history(self) -> Sequence[StepRecord]: ...

    def retrieve(self, query: str, k: int = 3) -> Retrieved: ...

    def risk(self, features: str) -> RiskAlert | None: ...

    def store(self, experiences: Sequence[Experience]) -> None: ...


@runtime_checkable
class LocalReflector(Protocol):
    """Local reflection R_local: check before acting, compare after."""

    def pre_check(
        self,
        proposal: ActionProposal,
        description: SceneDescription,
        subtask: Subtask,
        risk: RiskAlert | None,
        t: int,
    ) -> ReflectionEvent: ...

    def post_check(
        self, proposal: ActionProposal, outcome: ActionOutcome, t: int
    ) -> ReflectionEvent: ...


@runtime_checkable
class GlobalReflector(Protocol):
    """Global reflection: a post-mortem of H that yields experiences."""

    def review(
        self, history: Sequence[StepRecord], instruction: str, outcome: str
    ) -> list[Experience]: ...
