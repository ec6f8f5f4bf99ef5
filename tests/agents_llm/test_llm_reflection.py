"""LLMGlobalReflector: the model attributes causes to the incidents the rules found."""

from __future__ import annotations

from typing import Any

from llm_helpers import reply

from maconav.agents.llm import LLMGlobalReflector
from maconav.agents.reflection import RuleBasedGlobalReflector
from maconav.llm.accounting import CallLedger
from maconav.llm.testing import FunctionBackend, ScriptedBackend
from maconav.types import (
    Action,
    ActionOutcome,
    Cue,
    MapStats,
    OutcomeStatus,
    Pose,
    SceneDescription,
    StepRecord,
)

INSTRUCTION = "go to the red ball"
START = Pose(x=0, y=0, theta=0)


def history(cue: bool = True) -> list[StepRecord]:
    """One blocked MoveForward into a cell that glares (or looks like plain floor)."""
    seen = SceneDescription(pose=START, summary="", free_space=[(1.0, 0.0)],
                            cues=[Cue(x=1, y=0, kind="glare")] if cue else [])
    blocked = ActionOutcome(action=Action.MOVE_FORWARD, status=OutcomeStatus.BLOCKED,
                            pose=START)
    return [StepRecord(t=0, pose=START, subtask=0, action=Action.MOVE_FORWARD,
                       reason="exploring", outcome=blocked, observation=seen,
                       map=MapStats(vertices=1, edges=0, blocked_edges=0, frontiers=0,
                                    landmarks=0))]


def lesson(cause: str, **extra: Any) -> dict[str, Any]:
    return {"incident": 0, "cause": cause, "why": "it looked like floor",
            "correction": "look again before moving", **extra}


def review(backend: Any, steps: list[StepRecord] | None = None) -> tuple[list, CallLedger]:
    ledger = CallLedger()
    found = LLMGlobalReflector(backend, ledger).review(steps or history(), INSTRUCTION, "FAILED")
    return found, ledger


def test_the_prompt_lists_segments_and_incidents() -> None:
    backend = ScriptedBackend([reply(collisions=[], stuck=[], passages=[])])
    review(backend)
    text = backend.requests[0].messages[1].text()
    assert f"Instruction: {INSTRUCTION}" in text and "Outcome: FAILED after 1 actions" in text
    assert "- t=0..0, subtask 0, ended by the end of the episode, collisions at t=0" in text
    assert "- [0] collision at (0, 0): glare ahead; last actions MoveForward" in text


def test_the_models_cause_and_correction_keep_the_sensed_features() -> None:
    backend = ScriptedBackend([reply(collisions=[lesson("unseen obstacle")], stuck=[],
                                     passages=[])])
    (experience,), _ = review(backend)
    (rules,) = RuleBasedGlobalReflector().review(history(), INSTRUCTION, "FAILED")
    assert experience.cause == "unseen obstacle: it looked like floor"
    assert experience.a_corr == "look again before moving"
    assert (experience.id, experience.features, experience.f_err, experience.a_err) == (
        rules.id, rules.features, rules.f_err, rules.a_err)


def test_a_cause_of_another_kind_is_reasked() -> None:
    backend = ScriptedBackend([reply(collisions=[lesson("dead end")], stuck=[], passages=[]),
                               reply(collisions=[lesson("transparent obstacle", why="")],
                                     stuck=[], passages=[])])
    (experience,), ledger = review(backend)
    assert experience.cause == "transparent obstacle"
    assert [r.status for r in ledger.records] == ["reask", "ok"]


def test_incidents_the_model_leaves_out_are_not_stored() -> None:
    found, _ = review(ScriptedBackend([reply(collisions=[], stuck=[], passages=[])]))
    assert found == []


def test_without_incidents_there_is_no_call() -> None:
    backend = ScriptedBackend([])
    found, ledger = review(backend, history(cue=False))
    assert found == [] and backend.requests == []
    assert [r.status for r in ledger.records] == ["cached"]


def test_the_rule_based_review_is_the_fallback() -> None:
    found, ledger = review(FunctionBackend(lambda r: "[]"))
    assert found == RuleBasedGlobalReflector().review(history(), INSTRUCTION, "FAILED")
    assert ledger.totals().fallbacks == 1


def test_a_lesson_copied_from_the_prompts_example_is_rejected_not_stored() -> None:
    copied = lesson("unseen obstacle", why="<what the incident shows, in a few words>",
                    correction="<what to do instead next time>")
    found, ledger = review(FunctionBackend(
        lambda r: reply(collisions=[copied], stuck=[], passages=[])))
    assert found == RuleBasedGlobalReflector().review(history(), INSTRUCTION, "FAILED")
    assert [(r.status, r.failure) for r in ledger.records] == [
        ("reask", "grounding"), ("reask", "grounding"), ("error", "grounding"),
        ("fallback", "grounding")]
    assert ledger.totals().rejected == 3
