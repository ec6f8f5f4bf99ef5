"""What a baseline is to the harness, and the bookkeeping every single-agent loop shares.

A :class:`Navigator` runs one episode on a reset robot and returns an
:class:`~maconav.types.EpisodeRecord`, as the Master does; the runner judges whatever
the robot did. Baselines use the same observation and action interface as the MA-CoNav
agents (four semantic views in, one discrete action out) and never read simulator
ground truth.

:class:`EpisodeLog` keeps the steps, trace events and timings of an episode so that a
baseline's loop is only its own logic:

>>> from maconav.types import Action, ActionOutcome, OutcomeStatus, Pose, SceneDescription
>>> log = EpisodeLog("go to the red ball")
>>> d = SceneDescription(pose=Pose(x=0, y=0, theta=0), summary="nothing")
>>> log.step(d, Action.STOP, "done", ActionOutcome(action=Action.STOP,
...          status=OutcomeStatus.STOPPED, pose=d.pose), agent="policy")
>>> record = log.finish(Phase.DONE, "stopped")
>>> record.num_actions, record.trace[0].agent
(1, 'policy')
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Protocol, TypeVar

from maconav.map import GeoTopoMap
from maconav.robots.base import Robot
from maconav.types import (
    Action,
    ActionOutcome,
    CallRecord,
    EpisodeRecord,
    MapStats,
    Phase,
    Plan,
    SceneDescription,
    StepRecord,
    TraceEvent,
    Usage,
    Views,
)

T = TypeVar("T")
_NO_MAP = MapStats(vertices=0, edges=0, blocked_edges=0, frontiers=0, landmarks=0)


class Navigator(Protocol):
    """Anything that can run an episode: the Master, or a baseline."""

    def run_episode(self, robot: Robot, instruction: str,
                    on_event: Callable[[TraceEvent], None] | None = None) -> EpisodeRecord: ...


class EpisodeLog:
    """Steps, trace events, LLM calls and timings of one baseline episode."""

    def __init__(self, instruction: str,
                 on_event: Callable[[TraceEvent], None] | None = None) -> None:
        self.instruction = instruction
        self.on_event = on_event
        self.steps: list[StepRecord] = []
        self.trace: list[TraceEvent] = []
        self.calls: list[CallRecord] = []
        self.plan: Plan | None = None
        self.view_turns = 0
        self.panoramas = 0
        self.wall_env_s = 0.0
        self._started = time.perf_counter()

    def event(self, phase: Phase, next_phase: Phase, agent: str, summary: str) -> None:
        event = TraceEvent(t=len(self.steps), phase=phase, next_phase=next_phase,
                           agent=agent, summary=summary)
        self.trace.append(event)
        if self.on_event is not None:
            self.on_event(event)

    def timed(self, call: Callable[[], T]) -> T:
        """Run a robot call, counting its time as the environment's."""
        started = time.perf_counter()
        try:
            return call()
        finally:
            self.wall_env_s += time.perf_counter() - started

    def observe(self, robot: Robot) -> Views:
        views = self.timed(robot.observe)
        self.view_turns += views.turns_used
        self.panoramas += 1
        return views

    def step(self, observation: SceneDescription, action: Action, reason: str,
             outcome: ActionOutcome, agent: str, map_: GeoTopoMap | None = None) -> None:
        """Record one executed action (and its trace event, ACTION → ACTION)."""
        self.steps.append(StepRecord(
            t=len(self.steps), pose=observation.pose, subtask=None, action=action,
            reason=reason, outcome=outcome, observation=observation,
            map=map_.stats() if map_ is not None else _NO_MAP))
        self.trace.append(TraceEvent(t=len(self.steps) - 1, phase=Phase.ACTION,
                                     next_phase=Phase.ACTION, agent=agent,
                                     summary=f"{action.value} → {outcome.status.value}: "
                                             f"{reason}"))
        if self.on_event is not None:
            self.on_event(self.trace[-1])

    def finish(self, final_phase: Phase, reason: str, usage: Usage | None = None
               ) -> EpisodeRecord:
        total = time.perf_counter() - self._started
        usage = usage or Usage()
        return EpisodeRecord(
            instruction=self.instruction, plan=self.plan, steps=self.steps, trace=self.trace,
            final_phase=final_phase.value, reason=reason, subtasks_done=[],
            view_turns=self.view_turns, panoramas=self.panoramas, usage=usage, calls=self.calls,
            wall_env_s=self.wall_env_s, wall_agents_s=max(total - self.wall_env_s, 0.0),
            wall_llm_s=usage.latency_s)
