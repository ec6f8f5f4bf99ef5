"""Helpers for the baseline tests: chain-3 episodes run directly on a robot, and the rule
brains' decisions read back from a record so that a scripted model can replay them."""

from __future__ import annotations

import json
from functools import cache
from types import ModuleType

from maconav.agents.baselines import coela, mapgpt, navgpt
from maconav.llm.accounting import CallLedger
from maconav.llm.backend import LLMBackend
from maconav.tasks.judge import JudgeReport
from maconav.tasks.suites import get_suite
from maconav.types import EpisodeRecord

MODULES: dict[str, ModuleType] = {"navgpt": navgpt, "mapgpt": mapgpt, "coela": coela}


def play(name: str, seed: int, backend: LLMBackend | None = None,
         ledger: CallLedger | None = None, max_reasks: int = 2
         ) -> tuple[EpisodeRecord, JudgeReport]:
    """One chain-3 episode of baseline ``name`` (its rule counterpart without a backend)."""
    navigator = MODULES[name].build(1.0, backend=backend, ledger=ledger, max_reasks=max_reasks)
    with get_suite("chain-3").make_robot(seed) as robot:
        robot.reset()
        record = navigator.run_episode(robot, robot.env.mission)
        return record, robot.judge.report()


@cache
def rules(name: str, seed: int) -> tuple[EpisodeRecord, JudgeReport]:
    """The rule counterpart's episode (cached: it is deterministic)."""
    return play(name, seed)


def decisions(record: EpisodeRecord) -> list[str]:
    """The answers that drove an episode, as the JSON a model would send: one per step
    for NavGPT, one per plan (the PLANNING events) for MapGPT and CoELA."""
    planned = [e.summary for e in record.trace if e.phase == "PLANNING"]
    if planned:
        return planned
    return [json.dumps({"thought": s.reason, "action": s.action.value}) for s in record.steps]


def actions(record: EpisodeRecord) -> list[str]:
    return [s.action.value for s in record.steps]
