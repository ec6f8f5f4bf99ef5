"""The Master: an explicit state machine that drives the sub-agents (paper §3.2.1).

The transition table is data: ``TRANSITIONS`` maps each phase to the phases it
may hand over to, and ``Master`` has one handler per phase. Every transition
is recorded as a ``TraceEvent`` with the agent that was called and a short
summary. A step budget ends the episode in FAILED; when the planner reports
the last subtask done, the Master orders Stop, which goes through ACTION like
every other action.

>>> from maconav.master import TRANSITIONS, Phase
>>> sorted(p.value for p in TRANSITIONS[Phase.ACTION])
['DONE', 'EVALUATION', 'FAILED', 'REFLECTION']
"""

from __future__ import annotations

import time
from collections.abc import Callable, Generator, Sequence
from dataclasses import dataclass, field
from typing import Any, TypeVar

from networkx import node_link_data
from pydantic import Field

from maconav.agents.conformance import check_agents
from maconav.agents.protocols import (
    Executor,
    GlobalReflector,
    LocalReflector,
    MapHolder,
    MapView,
    Memory,
    MismatchMarker,
    Observer,
    Planner,
    Replanner,
    RiskPricer,
    SubtaskChooser,
)
from maconav.agents.rooms import visited_labels
from maconav.coordination import FIXED_PIPELINE, MASTER, ChooseSubtask, Coordination
from maconav.llm.accounting import CallLedger
from maconav.map import GeoTopoMap
from maconav.robots.base import Robot
from maconav.types import (
    Action,
    ActionOutcome,
    ActionProposal,
    Assessment,
    EpisodeRecord,
    MapStats,
    Model,
    OutcomeStatus,
    Phase,
    Plan,
    Pose,
    ReflectionEvent,
    SceneDescription,
    StepRecord,
    Subtask,
    TraceEvent,
    Usage,
)
from maconav.view_policy import PolicySetting, make_view_policy

__all__ = ["TERMINAL", "TRANSITIONS", "EpisodeState", "Master", "MasterConfig", "Phase",
           "Transition"]

T = TypeVar("T")

TERMINAL = frozenset({Phase.DONE, Phase.FAILED})

#: Which phase may follow which (the paper's coordination loop, plus the budget's FAILED).
TRANSITIONS: dict[Phase, frozenset[Phase]] = {
    Phase.PLANNING: frozenset({Phase.PERCEPTION, Phase.FAILED}),
    Phase.PERCEPTION: frozenset({Phase.ACTION}),
    Phase.ACTION: frozenset({Phase.EVALUATION, Phase.REFLECTION, Phase.DONE, Phase.FAILED}),
    Phase.REFLECTION: frozenset({Phase.PERCEPTION, Phase.FAILED}),
    Phase.EVALUATION: frozenset({Phase.PERCEPTION, Phase.ACTION, Phase.FAILED}),
}

_NO_MAP = MapStats(vertices=0, edges=0, blocked_edges=0, frontiers=0, landmarks=0)


class MasterConfig(Model):
    """Budget and switches of the coordination loop."""

    max_steps_base: int = Field(default=100, ge=1)
    max_steps_per_subtask: int = Field(default=150, ge=0)
    retrieve_k: int = Field(default=3, ge=0)
    local_reflection: bool = True
    coordination: bool = Field(
        default=True, description="false: no Master (the no-master ablation): the agents "
        "run as a fixed pipeline: subtasks in plan order, only the focused one verified, no "
        "reflection, no memory checks, outcomes never compared with expectations")
    view_policy: PolicySetting = Field(default="auto", description="every-step, on-demand, "
                                       "or auto: on-demand where a panorama costs turns")
    view_every_k: int = Field(default=10, ge=1, description="on-demand: a panorama at "
                              "least every k actions")
    view_near_steps: float = Field(default=2.0, ge=0, description="on-demand: a candidate "
                                   "within this many δ triggers one panorama")


@dataclass
class Transition:
    """What a handler returns: the next phase, who was called, and why."""

    next: Phase
    agent: str
    summary: str


@dataclass
class EpisodeState:
    """The Master's global state S_global for one episode."""

    instruction: str
    plan: Plan | None = None
    budget: int = 0
    group: int = 0
    done: list[int] = field(default_factory=list)
    focus: Subtask | None = None
    description: SceneDescription | None = None
    order: ActionProposal | None = None
    """an action the Master itself ordered (Stop after the last subtask)"""
    proposal: ActionProposal | None = None
    outcome: ActionOutcome | None = None
    reflections: list[ReflectionEvent] = field(default_factory=list)
    actions: int = 0
    trace: list[TraceEvent] = field(default_factory=list)
    steps: list[StepRecord] = field(default_factory=list)
    reason: str = ""
    view_turns: int = 0
    wall_env_s: float = 0.0
    wall_agents_s: float = 0.0

    def pending(self) -> list[Subtask]:
        assert self.plan is not None
        groups = self.plan.groups()
        if self.group >= len(groups):
            return []
        return [s for s in groups[self.group] if s.index not in self.done]


@dataclass(frozen=True)
class _ExecutorHooks:
    """The executor's optional hooks, or the defaults ``protocols`` documents."""

    choose: ChooseSubtask
    alternative: Callable[[Subtask, SceneDescription, Sequence[StepRecord], ActionProposal],
                          ActionProposal]
    note_risk: Callable[[float, float, float], None]
    on_mismatch: Callable[[ActionProposal, ActionOutcome], str]
    map_view: Callable[[], MapView | None]

    @classmethod
    def of(cls, executor: Executor) -> _ExecutorHooks:
        def again(subtask: Subtask, description: SceneDescription,
                  history: Sequence[StepRecord], vetoed: ActionProposal) -> ActionProposal:
            return executor.decide(subtask, description, history)

        return cls(
            choose=executor.choose if isinstance(executor, SubtaskChooser)
            else lambda pending, history: pending[0],
            alternative=executor.alternative if isinstance(executor, Replanner) else again,
            note_risk=executor.note_risk if isinstance(executor, RiskPricer)
            else lambda x, y, p: None,
            on_mismatch=executor.on_mismatch if isinstance(executor, MismatchMarker)
            else lambda proposal, outcome: "nothing marked",
            map_view=executor.map_view if isinstance(executor, MapHolder) else lambda: None,
        )


class Master:
    """Holds the robot and passes typed messages between the sub-agents."""

    def __init__(
        self,
        planner: Planner,
        observer: Observer,
        executor: Executor,
        memory: Memory,
        local: LocalReflector | None = None,
        global_reflector: GlobalReflector | None = None,
        config: MasterConfig | None = None,
        ledger: CallLedger | None = None,
        coordination: Coordination | None = None,
    ) -> None:
        """``ledger`` is where LLM-driven agents book their calls; the Master keeps its
        step current, so every call is charged to the step that made it. Agents are
        checked against their protocols when an episode starts (they may be swapped in
        between, e.g. by an LLM runtime). ``coordination`` defaults to the Master's own
        policy, or the fixed pipeline when ``config.coordination`` is false."""
        self.planner = planner
        self.observer = observer
        self.executor = executor
        self.memory = memory
        self.local = local
        self.global_reflector = global_reflector
        self.config = config or MasterConfig()
        self.ledger = ledger
        self.coordination: Coordination = coordination or (
            MASTER if self.config.coordination else FIXED_PIPELINE)
        self.hooks = _ExecutorHooks.of(executor)
        self.views = make_view_policy(self.config.view_policy)  # remade per episode
        self.handlers: dict[Phase, Callable[[Robot, EpisodeState], Transition]] = {
            Phase.PLANNING: self._planning,
            Phase.PERCEPTION: self._perception,
            Phase.ACTION: self._action,
            Phase.REFLECTION: self._reflection,
            Phase.EVALUATION: self._evaluation,
        }

    @property
    def agents(self) -> dict[str, Any]:
        """Role → agent, as ``maconav.testing.check_agents`` takes them."""
        return {"planner": self.planner, "observer": self.observer,
                "executor": self.executor, "memory": self.memory,
                "local_reflector": self.local, "global_reflector": self.global_reflector}

    @property
    def reflector(self) -> LocalReflector | None:
        """Local reflection, when it is switched on and the coordination policy uses it."""
        on = self.config.local_reflection and self.coordination.reflects
        return self.local if on else None

    # -- the loop ----------------------------------------------------------------------------

    def run(self, robot: Robot, instruction: str) -> Generator[TraceEvent, None, EpisodeRecord]:
        """Run one episode on a reset robot, yielding each transition as it happens.

        The finished ``EpisodeRecord`` is the generator's return value; use
        ``run_episode`` to get it directly. Raises ``AgentCheckError`` before the
        first step when an agent does not satisfy its role's protocol.
        """
        if not isinstance(instruction, str) or not instruction.strip():
            raise TypeError(f"instruction must be a non-empty str, got {instruction!r}")
        check_agents(self.agents)
        self.hooks = _ExecutorHooks.of(self.executor)
        state = EpisodeState(instruction=instruction)
        first_call = len(self.ledger.records) if self.ledger is not None else 0
        self.memory.reset(instruction)
        self.executor.reset(robot.pose())
        if self.local is not None:
            self.local.reset()
        cfg = self.config
        self.views = make_view_policy(cfg.view_policy, robot, every_k=cfg.view_every_k,
                                      near_steps=cfg.view_near_steps)
        phase = Phase.PLANNING
        while phase not in TERMINAL:
            started = time.perf_counter()
            if self.ledger is not None:
                self.ledger.step = state.actions
            step = self.handlers[phase](robot, state)
            if step.next not in TRANSITIONS[phase]:
                raise RuntimeError(f"illegal transition {phase.value} → {step.next.value}")
            event = TraceEvent(t=state.actions, phase=phase, next_phase=step.next,
                               agent=step.agent, summary=step.summary)
            state.trace.append(event)
            state.wall_agents_s += time.perf_counter() - started
            yield event
            phase = step.next
        state.wall_agents_s -= state.wall_env_s  # agents' time, their model calls included
        if self.ledger is not None:
            self.ledger.step = state.actions
        if self.global_reflector is not None:
            self.memory.store(self.global_reflector.review(
                self.memory.history, instruction, phase.value))
        calls = self.ledger.records[first_call:] if self.ledger is not None else []
        usage = self.ledger.totals(calls) if self.ledger is not None else Usage()
        view = self.hooks.map_view()
        return EpisodeRecord(
            instruction=instruction, plan=state.plan, steps=state.steps,
            trace=state.trace,
            final_phase=phase.value, reason=state.reason, subtasks_done=state.done,
            view_turns=state.view_turns, panoramas=self.views.panoramas,
            front_views=self.views.front_views, wall_env_s=state.wall_env_s,
            wall_agents_s=max(state.wall_agents_s, 0.0), usage=usage, calls=list(calls),
            wall_llm_s=usage.latency_s,
            extra={} if view is None else {
                "map": node_link_data(view.to_networkx(), edges="edges"),
                **({"rooms": visited_labels(view)} if isinstance(view, GeoTopoMap) else {})},
        )

    def run_episode(self, robot: Robot, instruction: str,
                    on_event: Callable[[TraceEvent], None] | None = None) -> EpisodeRecord:
        """Run one episode to the end; ``on_event`` sees each transition as it happens."""
        events = self.run(robot, instruction)
        while True:
            try:
                event = next(events)
            except StopIteration as stop:
                return stop.value
            if on_event is not None:
                on_event(event)

    # -- handlers ----------------------------------------------------------------------------

    def _planning(self, robot: Robot, state: EpisodeState) -> Transition:
        hints = self.memory.retrieve(state.instruction, self.config.retrieve_k)
        try:
            state.plan = self.planner.decompose(state.instruction, hints)
        except ValueError as exc:
            state.reason = f"planning failed: {exc}"
            return Transition(Phase.FAILED, "planner", state.reason)
        if not state.plan.subtasks:
            state.reason = "the plan has no subtasks"
            return Transition(Phase.FAILED, "planner", state.reason)
        cfg = self.config
        state.budget = cfg.max_steps_base + cfg.max_steps_per_subtask * len(state.plan.subtasks)
        names = " → ".join(s.landmark.phrase() for s in state.plan.subtasks)
        return Transition(Phase.PERCEPTION, "planner",
                          f"{len(state.plan.subtasks)} subtasks: {names}")

    def _perception(self, robot: Robot, state: EpisodeState) -> Transition:
        state.focus = self.coordination.focus(state.pending(), self.hooks.choose,
                                              self.memory.history)
        world = self.hooks.map_view()
        views = self._timed_env(state, lambda: self.views.capture(
            robot, state, world if isinstance(world, GeoTopoMap) else None))
        state.view_turns += views.turns_used
        state.description = self.observer.describe(views, state.focus)
        return Transition(Phase.ACTION, "observer",
                          f"[s{state.focus.index}] {state.description.to_text()}")

    def _action(self, robot: Robot, state: EpisodeState) -> Transition:
        """Execute the Master's own order, or the executor's vetted proposal."""
        assert state.description is not None
        if state.order is not None:
            return self._execute_order(robot, state, state.order)
        proposal = self._propose(state)
        return self._execute(robot, state, proposal)

    def _propose(self, state: EpisodeState) -> ActionProposal:
        """Map update, proactive risk, the executor's decision and local reflection's
        pre-check (a veto asks the executor for an alternative)."""
        assert state.focus is not None and state.description is not None
        subtask, description, t = state.focus, state.description, state.actions
        history = self.memory.history
        self.executor.update_map(description.pose, description, t)
        state.reflections = []
        local = self.reflector
        if local is not None:
            self._apply(state, local.assess(description, self.memory.risk, t))
        proposal = self.executor.decide(subtask, description, history)
        if local is None:
            return proposal
        check = self._apply(state, local.pre_check(proposal, description, subtask,
                                                   self.memory.risk, t))
        if not check.veto:
            return proposal
        proposal = self.hooks.alternative(subtask, description, history, proposal)
        state.reflections.append(ReflectionEvent(
            t=t, kind="alternative", flagged=False, action=proposal.action,
            detail=proposal.reason))
        return proposal

    def _apply(self, state: EpisodeState, assessment: Assessment) -> Assessment:
        """Record local reflection's events and pass its risk prices to the executor."""
        state.reflections.extend(assessment.events)
        for price in assessment.prices:
            self.hooks.note_risk(price.x, price.y, price.probability)
        return assessment

    def _execute(self, robot: Robot, state: EpisodeState, proposal: ActionProposal
                 ) -> Transition:
        """Run the proposal on the robot, compare the outcome, record the step."""
        assert state.description is not None
        outcome = self._timed_env(state, lambda: robot.execute(proposal.action))
        local = self.reflector
        mismatch = False
        if local is not None:
            check = local.post_check(proposal, outcome, state.actions)
            state.reflections.append(check)
            mismatch = check.flagged
        self._record(state, proposal, outcome, state.description.pose)
        summary = f"{proposal.action.value} → {outcome.status.value}: {proposal.reason}"
        if proposal.action is Action.STOP:
            state.reason = f"executor stopped early: {proposal.reason}"
            return Transition(Phase.FAILED, "executor", summary)
        if outcome.status is OutcomeStatus.EPISODE_OVER:
            state.reason = "the robot reported the episode over"
            return Transition(Phase.FAILED, "executor", summary)
        if mismatch:
            return Transition(Phase.REFLECTION, "executor", summary)
        return Transition(Phase.EVALUATION, "executor", summary)

    def _execute_order(self, robot: Robot, state: EpisodeState, order: ActionProposal
                       ) -> Transition:
        """The Master's Stop after the last subtask: executed from the current pose."""
        assert state.outcome is not None
        pose = state.outcome.pose
        outcome = self._timed_env(state, lambda: robot.execute(order.action))
        state.reflections = []
        self._record(state, order, outcome, pose)
        state.order = None
        state.reason = "all subtasks done; Stop sent"
        return Transition(Phase.DONE, "master",
                          f"{order.action.value} → {outcome.status.value}: {order.reason}")

    def _reflection(self, robot: Robot, state: EpisodeState) -> Transition:
        """Local reflection found a mismatch: mark the map, then re-decide."""
        assert state.proposal is not None and state.outcome is not None
        marked = self.hooks.on_mismatch(state.proposal, state.outcome)
        if state.actions >= state.budget:
            return self._out_of_budget(state, "executor")
        return Transition(Phase.PERCEPTION, "executor",
                          f"expected {state.proposal.expected.value}, got "
                          f"{state.outcome.status.value}; {marked}; re-deciding")

    def _evaluation(self, robot: Robot, state: EpisodeState) -> Transition:
        assert state.plan is not None and state.description is not None
        evidence = []
        while True:
            for subtask in self.coordination.to_verify(state.pending(), state.focus):
                verdict = self.planner.verify(subtask, state.description, self.memory.history)
                if verdict.done:
                    state.done.append(subtask.index)
                    evidence.append(f"s{subtask.index} done: {verdict.evidence}")
            if state.pending():
                break
            state.group += 1
            if not state.pending():  # that was the last group: the Master orders Stop
                state.order = ActionProposal(action=Action.STOP,
                                             expected=OutcomeStatus.STOPPED,
                                             reason="all subtasks verified done")
                return Transition(Phase.ACTION, "planner", "; ".join(evidence + ["Stop"]))
        if state.actions >= state.budget:
            return self._out_of_budget(state, "planner")
        return Transition(Phase.PERCEPTION, "planner", "; ".join(evidence) or "not done yet")

    # -- helpers -----------------------------------------------------------------------------

    def _out_of_budget(self, state: EpisodeState, agent: str) -> Transition:
        state.reason = f"step budget of {state.budget} actions exhausted"
        return Transition(Phase.FAILED, agent, state.reason)

    def _timed_env(self, state: EpisodeState, call: Callable[[], T]) -> T:
        started = time.perf_counter()
        try:
            return call()
        finally:
            state.wall_env_s += time.perf_counter() - started

    def _record(self, state: EpisodeState, proposal: ActionProposal,
                outcome: ActionOutcome, pose: Pose) -> None:
        assert state.description is not None
        state.proposal, state.outcome = proposal, outcome
        view = self.hooks.map_view()
        step = StepRecord(
            t=state.actions, pose=pose,
            subtask=state.focus.index if state.focus else None, action=proposal.action,
            reason=proposal.reason, outcome=outcome, observation=state.description,
            map=view.stats() if view is not None else _NO_MAP, reflections=state.reflections,
        )
        state.actions += 1
        state.steps.append(step)  # the record keeps every step, whatever memory keeps
        self.memory.record(step)
