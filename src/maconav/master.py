"""The Master: an explicit state machine that drives the sub-agents (paper §3.2.1).

The transition table is data: ``TRANSITIONS`` maps each phase to the phases it
may hand over to, and ``Master`` has one handler per phase. Every transition
is recorded as a ``TraceEvent`` with the agent that was called and a short
summary. A step budget ends the episode in FAILED; when the planner reports
the last subtask done, the Master itself sends Stop.

>>> from maconav.master import TRANSITIONS, Phase
>>> sorted(p.value for p in TRANSITIONS[Phase.ACTION])
['EVALUATION', 'FAILED', 'REFLECTION']
"""

from __future__ import annotations

import time
from collections.abc import Callable, Generator
from dataclasses import dataclass, field
from enum import Enum
from typing import TypeVar

from networkx import node_link_data
from pydantic import Field

from maconav.agents.protocols import (
    Executor,
    GlobalReflector,
    LocalReflector,
    Memory,
    Observer,
    Planner,
)
from maconav.agents.reflection import ahead_of, cell_features, situation
from maconav.agents.rooms import visited_labels
from maconav.llm.accounting import CallLedger
from maconav.robots.base import Robot
from maconav.types import (
    Action,
    ActionOutcome,
    ActionProposal,
    EpisodeRecord,
    Model,
    OutcomeStatus,
    Plan,
    Pose,
    ReflectionEvent,
    RiskAlert,
    SceneDescription,
    StepRecord,
    Subtask,
    TraceEvent,
    Usage,
)

T = TypeVar("T")


class Phase(str, Enum):
    PLANNING = "PLANNING"
    PERCEPTION = "PERCEPTION"
    ACTION = "ACTION"
    REFLECTION = "REFLECTION"
    EVALUATION = "EVALUATION"
    DONE = "DONE"
    FAILED = "FAILED"


TERMINAL = frozenset({Phase.DONE, Phase.FAILED})

#: Which phase may follow which (the paper's coordination loop, plus the budget's FAILED).
TRANSITIONS: dict[Phase, frozenset[Phase]] = {
    Phase.PLANNING: frozenset({Phase.PERCEPTION, Phase.FAILED}),
    Phase.PERCEPTION: frozenset({Phase.ACTION}),
    Phase.ACTION: frozenset({Phase.EVALUATION, Phase.REFLECTION, Phase.FAILED}),
    Phase.REFLECTION: frozenset({Phase.PERCEPTION, Phase.FAILED}),
    Phase.EVALUATION: frozenset({Phase.PERCEPTION, Phase.DONE, Phase.FAILED}),
}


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
    proposal: ActionProposal | None = None
    outcome: ActionOutcome | None = None
    reflections: list[ReflectionEvent] = field(default_factory=list)
    assessed: set[tuple[tuple[int, int], str]] = field(default_factory=set)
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
    ) -> None:
        """``ledger`` is where LLM-driven agents book their calls; the Master keeps its
        step current, so every call is charged to the step that made it."""
        self.planner = planner
        self.observer = observer
        self.executor = executor
        self.memory = memory
        self.local = local
        self.global_reflector = global_reflector
        self.config = config or MasterConfig()
        self.ledger = ledger
        self.handlers: dict[Phase, Callable[[Robot, EpisodeState], Transition]] = {
            Phase.PLANNING: self._planning,
            Phase.PERCEPTION: self._perception,
            Phase.ACTION: self._action,
            Phase.REFLECTION: self._reflection,
            Phase.EVALUATION: self._evaluation,
        }

    # -- the loop ----------------------------------------------------------------------------

    def run(self, robot: Robot, instruction: str) -> Generator[TraceEvent, None, EpisodeRecord]:
        """Run one episode on a reset robot, yielding each transition as it happens.

        The finished ``EpisodeRecord`` is the generator's return value; use
        ``run_episode`` to get it directly.
        """
        state = EpisodeState(instruction=instruction)
        first_call = len(self.ledger.records) if self.ledger is not None else 0
        self.memory.reset(instruction)
        self.executor.reset(robot.pose())
        phase = Phase.PLANNING
        while phase not in TERMINAL:
            started = time.perf_counter()
            if self.ledger is not None:
                self.ledger.step = state.actions
            step = self.handlers[phase](robot, state)
            if step.next not in TRANSITIONS[phase]:
                raise RuntimeError(f"illegal transition {phase.value} → {step.next.value}")
            event = TraceEvent(t=state.actions, phase=phase.value, next_phase=step.next.value,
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
        return EpisodeRecord(
            instruction=instruction, plan=state.plan, steps=state.steps,
            trace=state.trace,
            final_phase=phase.value, reason=state.reason, subtasks_done=state.done,
            view_turns=state.view_turns, wall_env_s=state.wall_env_s,
            wall_agents_s=max(state.wall_agents_s, 0.0), usage=usage, calls=list(calls),
            wall_llm_s=usage.latency_s,
            extra={"map": node_link_data(self.executor.map.to_networkx(), edges="edges"),
                   "rooms": visited_labels(self.executor.map)},
        )

    def run_episode(self, robot: Robot, instruction: str,
                    on_event: Callable[[TraceEvent], None] | None = None) -> EpisodeRecord:
        """Run one episode to the end; ``on_event`` sees each transition as it happens."""
        events = self.run(robot, instruction)
        while True:
            try:
                event = next(events)
            except StopIteration as stop:
                return stop.value  # type: ignore[no-any-return]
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
        pending = state.pending()
        state.focus = self.executor.choose(pending, self.memory.history) \
            if self.config.coordination else pending[0]
        views = self._timed_env(state, robot.observe)
        state.view_turns += views.turns_used
        state.description = self.observer.describe(views, state.focus)
        return Transition(Phase.ACTION, "observer",
                          f"[s{state.focus.index}] {state.description.to_text()}")

    def _action(self, robot: Robot, state: EpisodeState) -> Transition:
        assert state.focus is not None and state.description is not None
        subtask, description, t = state.focus, state.description, state.actions
        history = self.memory.history
        self.executor.update_map(description.pose, description, t)
        state.reflections = []
        local = self.local if self.config.local_reflection and self.config.coordination \
            else None
        if local is not None:
            self._assess_cues(state, description, t)
        proposal = self.executor.decide(subtask, description, history)
        if local is not None:
            risk = self._risk(state, proposal, description, t)
            check = local.pre_check(proposal, description, subtask, risk, t)
            state.reflections.append(check)
            if check.flagged:
                state.reflections.append(ReflectionEvent(
                    t=t, kind="veto", flagged=True, action=proposal.action, detail=check.detail))
                if risk is not None and check.experience_id is not None:
                    # a memory veto: the executor re-plans with the risk priced in
                    self.executor.note_risk(*ahead_of(description.pose, self.executor.map.step),
                                            risk.probability)
                proposal = self.executor.alternative(subtask, description, history, proposal)
                state.reflections.append(ReflectionEvent(
                    t=t, kind="alternative", flagged=False, action=proposal.action,
                    detail=proposal.reason))
        outcome = self._timed_env(state, lambda: robot.execute(proposal.action))
        mismatch = False
        if local is not None:
            check = local.post_check(proposal, outcome, t)
            state.reflections.append(check)
            mismatch = check.flagged
        self._record(state, proposal, outcome, description.pose)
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

    def _assess_cues(self, state: EpisodeState, description: SceneDescription, t: int) -> None:
        """Proactive risk: each floor cue is matched against stored failures whenever its
        features change (a far "glare ahead" becomes "glare ahead, doorway" up close); a
        match makes the executor price that cell's risk (a cost, not a ban)."""
        step = self.executor.map.step
        for cue in description.cues:
            cell = (round(cue.x / step), round(cue.y / step))
            features = cell_features((cue.x, cue.y), description, step)
            if (cell, features) in state.assessed:
                continue
            state.assessed.add((cell, features))
            alert = self._retrieve(state, features, t, None, (cue.x, cue.y))
            if alert is not None:
                self.executor.note_risk(cue.x, cue.y, alert.probability)

    def _risk(self, state: EpisodeState, proposal: ActionProposal,
              description: SceneDescription, t: int) -> RiskAlert | None:
        """Match the proposal's situation F_t against stored failures."""
        if proposal.risk_accepted:
            return None
        features = situation(proposal, description, self.executor.map.step)
        if features is None:
            return None
        return self._retrieve(state, features, t, proposal.action, None)

    def _retrieve(self, state: EpisodeState, features: str, t: int, action: Action | None,
                  at: tuple[float, float] | None) -> RiskAlert | None:
        """A risk query; a retrieval that clears τ_risk is logged and returned."""
        alert = self.memory.risk(features)
        if alert is None or not alert.cleared:
            return None
        state.reflections.append(ReflectionEvent(
            t=t, kind="retrieval", flagged=True, action=action, features=features, at=at,
            experience_id=alert.experience_id, similarity=alert.similarity, cause=alert.cause,
            detail=f"{features!r} ~ {alert.experience_id} ({alert.similarity:.2f}): "
                   f"{alert.advice}"))
        return alert

    def _reflection(self, robot: Robot, state: EpisodeState) -> Transition:
        """Local reflection found a mismatch: mark the map, then re-decide."""
        assert state.proposal is not None and state.outcome is not None
        marked = self.executor.on_mismatch(state.proposal, state.outcome)
        if state.actions >= state.budget:
            return self._out_of_budget(state, "executor")
        return Transition(Phase.PERCEPTION, "executor",
                          f"expected {state.proposal.expected.value}, got "
                          f"{state.outcome.status.value}; {marked}; re-deciding")

    def _evaluation(self, robot: Robot, state: EpisodeState) -> Transition:
        assert state.plan is not None and state.description is not None
        evidence = []
        while True:
            pending = state.pending()
            if not self.config.coordination:
                pending = [s for s in pending if s is state.focus] or pending[:1]
            for subtask in pending:
                verdict = self.planner.verify(subtask, state.description, self.memory.history)
                if verdict.done:
                    state.done.append(subtask.index)
                    evidence.append(f"s{subtask.index} done: {verdict.evidence}")
            if state.pending():
                break
            state.group += 1
            if not state.pending():  # that was the last group: the Master sends Stop
                assert state.outcome is not None
                pose = state.outcome.pose
                outcome = self._timed_env(state, lambda: robot.execute(Action.STOP))
                proposal = ActionProposal(action=Action.STOP, expected=OutcomeStatus.STOPPED,
                                          reason="all subtasks verified done")
                state.reflections = []
                self._record(state, proposal, outcome, pose)
                state.reason = "all subtasks done; Stop sent"
                return Transition(Phase.DONE, "planner", "; ".join(evidence + ["Stop"]))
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
        step = StepRecord(
            t=state.actions, pose=pose,
            subtask=state.focus.index if state.focus else None, action=proposal.action,
            reason=proposal.reason, outcome=outcome, observation=state.description,
            map=self.executor.map.stats(), reflections=state.reflections,
        )
        state.actions += 1
        state.steps.append(step)  # the record keeps every step, whatever memory keeps
        self.memory.record(step)
