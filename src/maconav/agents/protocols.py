"""One ``typing.Protocol`` per role: implement one to replace an agent.

Agents are deciders: they return values and never touch the robot. They see only the
instruction, the robot's own pose, its views, the outcomes of its actions and their own
memory. The Master checks every agent against its protocol before the first step
(:func:`maconav.testing.check_agents`): a missing or mistyped member is one error line
naming the role and the member.

Each role has a small required contract. The Executor also has optional hooks
(``choose``, ``alternative``, ``note_risk``, ``on_mismatch``, ``map_view``): an
executor without them still runs, with the defaults each hook's docstring states, so a
researcher's executor can be a ``reset``, an ``update_map`` and a ``decide``.

>>> from maconav.agents.planner import RuleBasedPlanner
>>> isinstance(RuleBasedPlanner(), Planner)
True
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, Protocol, runtime_checkable

from maconav.types import (
    ActionOutcome,
    ActionProposal,
    Assessment,
    Experience,
    MapStats,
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

#: Retrieved experiences with their similarity, best first.
Retrieved = list[tuple[Experience, float]]
#: Memory's risk query: the features of a situation → an alert, or None (no similar failure).
RiskSource = Callable[[str], RiskAlert | None]


@runtime_checkable
class Planner(Protocol):
    """Task planning: hierarchical decomposition and dynamic verification."""

    def decompose(self, instruction: str, hints: Retrieved) -> Plan:
        """S = G(N | Θ_plan): the instruction as ordered, landmark-centred subtasks.

        ``hints`` are experiences memory retrieved for the instruction (may be empty).
        Subtasks sharing a ``group`` may be done in any order; groups run in order. An
        empty plan ends the episode FAILED; raise ``ValueError`` for an instruction that
        cannot be read (the episode ends FAILED with the message as its reason).
        """
        ...

    def verify(
        self, subtask: Subtask, description: SceneDescription, history: Sequence[StepRecord]
    ) -> Verification:
        """φ_t = V(s_i, O_t, H_t): is ``subtask`` done, judging by the latest description
        and the history (whose last entry holds the latest outcome)? ``done`` advances the
        plan; ``evidence`` says why, in a few words, for the trace."""
        ...


@runtime_checkable
class Observer(Protocol):
    """Observation: the views and the focused subtask → a task-oriented description."""

    def describe(self, views: Views, subtask: Subtask | None) -> SceneDescription:
        """D_t from the views captured at one pose (``views.pose``). The description's
        pose must be that pose; ``subtask`` (None before a plan exists) decides what is
        salient and which target to localise."""
        ...


@runtime_checkable
class Executor(Protocol):
    """Control execution: keeps its own map of the world and chooses actions.

    Optional hooks, used when present (see :class:`SubtaskChooser`, :class:`Replanner`,
    :class:`RiskPricer`, :class:`MismatchMarker`, :class:`MapHolder`).
    """

    def reset(self, pose: Pose) -> None:
        """A new episode starts at ``pose`` (the odometry origin): forget the last one."""
        ...

    def update_map(self, pose: Pose, description: SceneDescription, t: int) -> None:
        """Fold the description captured at ``pose`` (step ``t``) into the map."""
        ...

    def decide(
        self, subtask: Subtask, description: SceneDescription, history: Sequence[StepRecord]
    ) -> ActionProposal:
        """a_t = π(s_current, D_t, M_t, H_t): the next action, what it is expected to do
        (``expected``, compared with the outcome by local reflection) and why. Proposing
        Stop ends the episode FAILED (the Master itself stops after the last subtask)."""
        ...


@runtime_checkable
class SubtaskChooser(Protocol):
    """Optional Executor hook. Default: the first pending subtask."""

    def choose(self, subtasks: Sequence[Subtask], history: Sequence[StepRecord]) -> Subtask:
        """Among ``subtasks`` (non-empty; they may be done in any order) the one to
        pursue now; it must be one of them."""
        ...


@runtime_checkable
class Replanner(Protocol):
    """Optional Executor hook. Default: ``decide`` is asked again after a veto."""

    def alternative(
        self,
        subtask: Subtask,
        description: SceneDescription,
        history: Sequence[StepRecord],
        vetoed: ActionProposal,
    ) -> ActionProposal:
        """Micro-planning after local reflection vetoed ``vetoed``: a different action for
        the same situation (risk prices already noted)."""
        ...


@runtime_checkable
class RiskPricer(Protocol):
    """Optional Executor hook. Default: risk is not priced."""

    def note_risk(self, x: float, y: float, probability: float = 1.0) -> None:
        """Memory flagged the cell at (x, y) as resembling past failures with this
        probability: treat it as costly (not forbidden)."""
        ...


@runtime_checkable
class MismatchMarker(Protocol):
    """Optional Executor hook. Default: nothing is marked."""

    def on_mismatch(self, proposal: ActionProposal, outcome: ActionOutcome) -> str:
        """Local reflection found ``outcome`` differs from the proposal's expectation:
        mark the map (e.g. a blocked edge) and say in a few words what was marked."""
        ...


@runtime_checkable
class MapView(Protocol):
    """What the Master reads of an executor's map: a summary per step, a graph at the end."""

    def stats(self) -> MapStats: ...

    def to_networkx(self) -> Any:
        """The map as a ``networkx`` graph (kept with the episode, for reports)."""
        ...


@runtime_checkable
class MapHolder(Protocol):
    """Optional Executor hook. Default: no map (empty statistics, no map file)."""

    def map_view(self) -> MapView:
        """Read access to the executor's current map."""
        ...


@runtime_checkable
class Memory(Protocol):
    """Memory: the history H of the episode and the experience bank."""

    def reset(self, instruction: str) -> None:
        """A new episode with this instruction: empty the history (the bank stays)."""
        ...

    def record(self, step: StepRecord) -> None:
        """Append one executed step to H."""
        ...

    @property
    def history(self) -> Sequence[StepRecord]:
        """H so far, oldest first (it may keep only a window of it)."""
        ...

    def retrieve(self, query: str, k: int = 3) -> Retrieved:
        """Up to ``k`` stored experiences most similar to ``query``, best first."""
        ...

    def risk(self, features: str) -> RiskAlert | None:
        """The stored failures similar to the situation ``features`` (F_t); None when
        nothing is stored. The alert is ``cleared`` when Sim > τ_risk."""
        ...

    def store(self, experiences: Sequence[Experience]) -> None:
        """Keep the episode's experiences (a frozen bank may decline)."""
        ...


@runtime_checkable
class LocalReflector(Protocol):
    """Local reflection R_local: proactive risk, checks before acting, comparison after.

    ``risk`` is memory's risk query (the Master passes ``memory.risk``); retrievals that
    clear τ_risk are returned as events, the cells to price as ``prices``.
    """

    def reset(self) -> None:
        """A new episode: forget which situations were already assessed."""
        ...

    def assess(self, description: SceneDescription, risk: RiskSource, t: int) -> Assessment:
        """Before the executor decides: which cells in view resemble past failures
        (their ``prices`` go to the executor's ``note_risk``)."""
        ...

    def pre_check(
        self,
        proposal: ActionProposal,
        description: SceneDescription,
        subtask: Subtask,
        risk: RiskSource,
        t: int,
    ) -> Assessment:
        """Is ``proposal`` consistent with the description and memory? ``veto`` makes the
        Master ask the executor for an alternative; ``prices`` are noted first."""
        ...

    def post_check(
        self, proposal: ActionProposal, outcome: ActionOutcome, t: int
    ) -> ReflectionEvent:
        """Did the outcome match the expectation? ``flagged`` sends the Master to
        REFLECTION (the executor marks the map) before the next perception."""
        ...


@runtime_checkable
class GlobalReflector(Protocol):
    """Global reflection: a post-mortem of H that yields experiences."""

    def review(
        self, history: Sequence[StepRecord], instruction: str, outcome: str
    ) -> list[Experience]:
        """Experiences e_k = ⟨ID, F, T, I⟩ from the finished episode's history;
        ``outcome`` is its final phase (``DONE`` or ``FAILED``)."""
        ...


#: The roles a Master is built from, and each one's protocol (``--agents`` keys).
ROLES: dict[str, type] = {
    "planner": Planner,
    "observer": Observer,
    "executor": Executor,
    "memory": Memory,
    "local_reflector": LocalReflector,
    "global_reflector": GlobalReflector,
}
#: Optional hooks per role, checked when the agent has them.
OPTIONAL_HOOKS: dict[str, tuple[type, ...]] = {
    "executor": (SubtaskChooser, Replanner, RiskPricer, MismatchMarker, MapHolder),
}
