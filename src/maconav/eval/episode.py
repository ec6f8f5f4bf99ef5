"""One episode of a suite: run it, judge it, and what the run directory keeps of it.

:func:`run_episode` is the unit every backend (``maconav.eval.backends``) runs and the run
directory (``maconav.eval.runner``) writes; this module imports neither.

>>> from maconav.config import RunConfig
>>> result = run_episode(RunConfig(suite="chain-3"), index=0)
>>> result.metrics.success, result.metrics.NL >= result.oracle_actions
(True, True)
"""

from __future__ import annotations

import json
import time
import traceback
from collections.abc import Callable
from contextlib import closing
from dataclasses import dataclass
from functools import cache
from pathlib import Path

from pydantic import Field

from maconav.config import RunConfig
from maconav.eval.ablation_rows import encoder, get_ablation
from maconav.eval.llm_runtime import LLMRuntime, llm_runtime
from maconav.eval.metrics import EpisodeMetrics, ViewCounts, episode_metrics
from maconav.eval.reflection import reflection_counts
from maconav.eval.room_accuracy import room_accuracy
from maconav.experience import ExperienceBank
from maconav.robots.proxy import RobotProxy
from maconav.robots.timing import get_profile
from maconav.tasks.oracle import shortest_plan
from maconav.tasks.suites import get_suite
from maconav.types import CallRecord, EpisodeRecord, Model, TraceEvent, Usage


class Timing(Model):
    """Wall-clock split of one episode; excluded from determinism comparisons."""

    env_s: float
    agents_s: float
    total_s: float


class EpisodeResult(Model):
    """One line of episodes.jsonl."""

    suite: str
    index: int
    seed: int
    instruction: str
    plan: list[str]
    final_phase: str
    reason: str
    actions: list[str]
    oracle_actions: int
    view_turns: int
    metrics: EpisodeMetrics
    timing: Timing
    llm: dict[str, Usage] = Field(default_factory=dict, description="LLM use by role")
    missed: list[str] = Field(default_factory=list,
                              description="the judge's key points never reached, in order")

    def deterministic(self) -> dict[str, object]:
        """Everything but the timings: equal across reruns of the same config and seed."""
        data = self.model_dump(mode="json", exclude={"timing"})
        data["metrics"].pop("wall_s", None)
        data["metrics"].pop("mission_s", None)  # holds the LLM calls' latency
        for usage in data["llm"].values():
            usage.pop("latency_s", None)
        return data


class EpisodeFailure(Model):
    """An episode that raised instead of finishing: one line of errors.jsonl."""

    suite: str
    index: int
    seed: int
    error: str
    where: str = ""

    @classmethod
    def of(cls, config: RunConfig, index: int, exc: BaseException) -> EpisodeFailure:
        """The failure of episode ``index`` that raised ``exc``, with the raising line."""
        frame = traceback.extract_tb(exc.__traceback__)[-1] if exc.__traceback__ else None
        return cls(suite=config.suite, index=index, seed=config.seed_offset + index,
                   error=f"{type(exc).__name__}: {exc}",
                   where=f"{frame.filename}:{frame.lineno}" if frame else "")


@dataclass
class EpisodeOutput:
    """What one episode produced: its result (or failure) and its trace files' text."""

    index: int
    result: EpisodeResult | None
    failure: EpisodeFailure | None = None
    trace: str = ""
    calls: str = ""
    map: str = ""
    """the agents' final map as node-link JSON (Master rows), for reports"""


@cache
def frozen_bank(path: Path, encoder_name: str) -> ExperienceBank:
    """The stored bank at ``path``, opened read-only once per process (``config.bank``)."""
    return ExperienceBank.open(path, encoder(encoder_name), create=False, read_only=True)


class OracleViolation(AssertionError):
    """An agent succeeded in fewer actions than the oracle's minimum: the oracle is wrong."""


def run_episode(
    config: RunConfig,
    index: int,
    on_event: Callable[[TraceEvent], None] | None = None,
    bank: ExperienceBank | None = None,
    writable: bool = True,
    runtime: LLMRuntime | None = None,
    on_calls: Callable[[list[CallRecord]], None] | None = None,
    on_record: Callable[[EpisodeRecord], None] | None = None,
) -> EpisodeResult:
    """Run episode ``index`` of ``config.suite`` (seed = seed_offset + index) and judge it.

    ``bank`` carries experience across episodes (a fresh empty bank otherwise);
    ``writable=False`` keeps this episode's post-mortem out of it. ``runtime`` holds
    the run's LLM backends (built from ``config.llm`` for this episode alone if None);
    ``on_calls`` receives the episode's LLM call records, ``on_record`` the agents'
    whole record (steps, trace, and the map graph in ``extra["map"]`` for the Master).
    """
    if runtime is None:
        own = llm_runtime(get_ablation(config.ablation).llm_config(config.llm))
        if own is not None:
            with closing(own):
                return run_episode(config, index, on_event, bank, writable, own, on_calls,
                                   on_record)
    suite = get_suite(config.suite)
    seed = config.seed_offset + index
    if bank is None and config.bank is not None:
        bank, writable = frozen_bank(config.bank, config.encoder), False
    ablation = get_ablation(config.ablation)
    navigator = ablation.navigator_for(
        config, suite.cell_size, bank=bank, writable=writable, runtime=runtime)
    started = time.perf_counter()
    with suite.make_robot(seed, include_rgb=runtime is not None and config.llm.vision,
                          repeat=config.repeat) as robot:
        robot.reset()
        judge = robot.judge
        judge.oracle_actions = len(shortest_plan(judge))
        # agents get the Robot protocol alone; only a privileged reference reads the grid
        agents_robot = robot if ablation.privileged else RobotProxy.of(robot)
        record = navigator.run_episode(agents_robot, robot.env.mission, on_event=on_event)
        report = judge.report()
        reflection = reflection_counts(record, judge)
        rooms = room_accuracy(judge, record.extra.get("rooms"))
    total = time.perf_counter() - started
    usage = record.usage
    metrics = episode_metrics(report, radius=config.radius_m, wall_s=total,
                              llm_calls=usage.calls, prompt_tokens=usage.prompt_tokens,
                              completion_tokens=usage.completion_tokens,
                              cost_usd=usage.cost_usd, reflection=reflection,
                              views=ViewCounts(panoramas=record.panoramas,
                                               front_views=record.front_views),
                              llm_latency_s=sum(c.latency_s for c in record.calls),
                              profile=get_profile(config.timing), rooms=rooms)
    if on_calls is not None:
        on_calls(record.calls)
    if on_record is not None:
        on_record(record)
    if metrics.success and metrics.NL < judge.oracle_actions:
        raise OracleViolation(f"seed {seed}: success in {metrics.NL} < L* = "
                              f"{judge.oracle_actions} actions")
    plan = [s.landmark.phrase() for s in record.plan.subtasks] if record.plan else []
    return EpisodeResult(
        suite=config.suite, index=index, seed=seed, instruction=record.instruction, plan=plan,
        final_phase=record.final_phase, reason=record.reason, actions=report.actions,
        oracle_actions=judge.oracle_actions, view_turns=record.view_turns, metrics=metrics,
        timing=Timing(env_s=record.wall_env_s, agents_s=record.wall_agents_s, total_s=total),
        llm={role: runtime.ledger.totals([c for c in record.calls if c.role == role])
             for role in sorted({c.role for c in record.calls})} if runtime else {},
        missed=[k.phrase for k, at in zip(report.key_points, report.reached_at, strict=True)
                if at is None],
    )


def episode_output(index: int, result: EpisodeResult, trace: list[TraceEvent],
                   calls: list[CallRecord], record: EpisodeRecord) -> EpisodeOutput:
    """What the run directory keeps of a finished episode."""
    graph = record.extra.get("map")
    return EpisodeOutput(index, result, None,
                         "".join(e.model_dump_json() + "\n" for e in trace),
                         "".join(c.model_dump_json() + "\n" for c in calls),
                         json.dumps(graph) if graph is not None else "")
