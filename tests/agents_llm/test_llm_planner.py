"""LLMPlanner: decomposition validated against the instruction; verification guarded by the
consistent-evidence rule."""

from __future__ import annotations

from typing import Any

import pytest
from llm_helpers import reply

from maconav.agents import RuleBasedPlanner
from maconav.agents.llm import LLMPlanner, Schedule
from maconav.llm.accounting import CallLedger
from maconav.llm.testing import FunctionBackend, ScriptedBackend
from maconav.types import Experience, Landmark, Pose, SceneDescription, Verification

INSTRUCTION = "go to the red ball and go to a key after you go to the grey door"
GARBAGE = FunctionBackend(lambda request: "no idea")


def subtask(label: str, color: str = "none", with_previous: bool = False,
            **extra: Any) -> dict[str, Any]:
    return {"with_previous": with_previous, "verb": "go to", "label": label, "color": color,
            "location": "none", "definite": True, "words": [], **extra}


def test_the_models_plan_becomes_ordered_groups(ledger: CallLedger) -> None:
    answer = reply(subtasks=[subtask("door", "grey"), subtask("ball", "red"),
                             subtask("key", with_previous=True, definite=False)])
    plan = LLMPlanner(ScriptedBackend([answer]), ledger).decompose(INSTRUCTION, [])
    assert [(s.group, s.landmark.phrase(), s.index) for s in plan.subtasks] == [
        (0, "grey door", 0), (1, "red ball", 1), (1, "key", 2)]
    assert plan.subtasks[2].text == "go to a key" and not plan.subtasks[2].landmark.definite
    assert [r.status for r in ledger.records] == ["ok"]


def grounded_plan() -> str:
    return reply(subtasks=[subtask("door", "grey"), subtask("ball", "red"),
                           subtask("key", with_previous=True, definite=False)])


def test_a_label_not_in_the_instruction_is_reasked(ledger: CallLedger) -> None:
    backend = ScriptedBackend([reply(subtasks=[subtask("chair")]), grounded_plan()])
    plan = LLMPlanner(backend, ledger).decompose(INSTRUCTION, [])
    assert plan.subtasks[0].landmark.label == "door"
    assert [r.status for r in ledger.records] == ["reask", "ok"]
    assert "label" in ledger.records[0].error and "'ball'" in ledger.records[0].error


def test_a_subtask_without_a_landmark_is_an_impossible_answer(ledger: CallLedger) -> None:
    backend = ScriptedBackend([reply(subtasks=[subtask("object")]), grounded_plan()])
    plan = LLMPlanner(backend, ledger).decompose(INSTRUCTION, [])
    assert plan.subtasks[0].landmark.phrase() == "grey door"
    assert "names no landmark" in ledger.records[0].error
    assert "names no landmark" in backend.requests[1].messages[-1].text()


def test_decomposition_falls_back_to_the_rules(ledger: CallLedger) -> None:
    plan = LLMPlanner(GARBAGE, ledger).decompose(INSTRUCTION, [])
    assert plan == RuleBasedPlanner().decompose(INSTRUCTION, [])
    assert ledger.totals().fallbacks == 1


def test_the_decomposition_prompt_shows_instruction_and_lessons(ledger: CallLedger) -> None:
    backend = ScriptedBackend([grounded_plan()])
    lesson = Experience(id="e1", features="glare ahead", f_err="glare ahead",
                        a_err="MoveForward", cause="transparent obstacle: glass",
                        a_corr="route through another doorway")
    LLMPlanner(backend, ledger).decompose(INSTRUCTION, [(lesson, 0.9)])
    system, user = backend.requests[0].messages
    assert system.role == "system" and "landmark-centred" in system.text()
    assert f"Instruction: {INSTRUCTION}" in user.text()
    assert "transparent obstacle: glass; instead of MoveForward: route through" in user.text()


UNGROUNDED_PLANS = {
    # the Gemma plan: a colour and a label that never occur together
    "words from two clauses": ([subtask("door", "red")], "'red', 'door' never occur together"),
    "a clause left out": ([subtask("door", "grey"), subtask("ball", "red")],
                          "no subtask for the clause 'go to a key'"),
    "a clause twice": ([subtask("door", "grey"), subtask("ball", "red"),
                        subtask("ball", "red", with_previous=True), subtask("key")],
                       "repeats the clause 'go to the red ball'"),
}


@pytest.mark.parametrize("name", list(UNGROUNDED_PLANS))
def test_an_ungrounded_plan_is_rejected(ledger: CallLedger, name: str) -> None:
    subtasks, why = UNGROUNDED_PLANS[name]
    backend = ScriptedBackend([reply(subtasks=subtasks), grounded_plan()])
    plan = LLMPlanner(backend, ledger).decompose(INSTRUCTION, [])
    assert [s.landmark.phrase() for s in plan.subtasks] == ["grey door", "red ball", "key"]
    assert [(r.status, r.failure) for r in ledger.records] == [("reask", "grounding"),
                                                                ("ok", None)]
    assert why in (ledger.records[0].error or "")
    assert ledger.totals().rejected == 1


def test_a_grounded_plan_that_differs_from_the_rule_parse_is_noted(ledger: CallLedger) -> None:
    # "a key" read as definite and the two "and" clauses as strictly ordered: grounded
    answer = reply(subtasks=[subtask("door"), subtask("ball", "red"), subtask("key")])
    plan = LLMPlanner(ScriptedBackend([answer]), ledger).decompose(INSTRUCTION, [])
    assert [s.group for s in plan.subtasks] == [0, 1, 2]
    assert ledger.records[-1].status == "ok"
    assert ledger.records[-1].note == ("differs from the rule parse: subtask 0: 'door', the "
                                       "rules 'grey door'")


def test_a_verifier_that_keeps_denying_what_the_rule_sees_is_guarded() -> None:
    ledger = CallLedger()
    backend = FunctionBackend(lambda request: reply(evidence="no", progress=0, done=False))
    planner = LLMPlanner(backend, ledger, RuleBasedPlanner(evidence=1), patience=2)
    verdicts = [planner.verify(BALL, scene(1.0), []) for _ in range(5)]
    assert [v.done for v in verdicts] == [False, False, False, True, True]
    assert "You have said 'not done' 2 times" in backend.requests[2].messages[-1].text()
    assert len(backend.requests) == 3  # after the guard, the rule verifies alone
    assert [r.status for r in ledger.records] == ["ok", "ok", "ok", "guarded", "cached"]
    assert ledger.totals().guarded == 1


# -- verification ------------------------------------------------------------------------------

PLAN = RuleBasedPlanner().decompose("go to the red ball", [])
BALL = PLAN.subtasks[0]


def scene(ball_x: float) -> SceneDescription:
    """The robot at the origin facing +x, a red ball ``ball_x`` metres ahead."""
    ball = Landmark(label="ball", color="red", x=ball_x, y=0, bearing=0, distance=ball_x,
                    salience=1.0)
    return SceneDescription(pose=Pose(x=0, y=0, theta=0), summary="a ball", landmarks=[ball],
                            free_space=[(1.0, 0.0)] if ball_x > 1 else [])


def verify(answer: str | None, ball_x: float, schedule: str = "paper"
           ) -> tuple[Verification, FunctionBackend, CallLedger]:
    """Verify with a model that always gives ``answer`` (None: a model that must not be
    asked)."""
    ledger = CallLedger()
    backend = FunctionBackend(lambda request: answer or AssertionError("asked"))
    planner = LLMPlanner(backend, ledger, RuleBasedPlanner(evidence=1), schedule=schedule)
    return planner.verify(BALL, scene(ball_x), []), backend, ledger


@pytest.mark.parametrize(("model_done", "progress", "ball_x", "done", "expected"), [
    (True, 100, 1.0, True, 1.0),     # both agree
    (True, 100, 3.0, False, 1 / 3),  # the model is early: ungrounded, the rule answers
    (False, 50, 1.0, False, 0.5),    # the model is not convinced: not done
])
def test_done_needs_the_model_and_the_evidence_rule(model_done: bool, progress: int,
                                                    ball_x: float, done: bool,
                                                    expected: float) -> None:
    answer = reply(evidence="ball", progress=progress, done=model_done)
    verdict, _, _ = verify(answer, ball_x)
    assert verdict.done is done and verdict.progress == pytest.approx(expected)
    early = model_done and not done
    assert verdict.evidence.startswith("red ball 2" if early else "ball (rule: ")


def test_copied_evidence_is_not_passed_on_but_the_verdict_is_kept() -> None:
    answer = reply(evidence="<what you relied on, in a few words>", progress=100, done=True)
    verdict, _, ledger = verify(answer, 1.0)
    assert verdict.done and "relied on" not in verdict.evidence
    assert verdict.evidence.startswith("(the model copied the prompt's example) (rule: ")
    assert "copies the prompt's example" in (ledger.records[-1].note or "")


def test_verification_falls_back_to_the_rule() -> None:
    verdict, _, ledger = verify("maybe", 1.0)
    assert verdict == RuleBasedPlanner(evidence=1).verify(BALL, scene(1.0), [])
    assert ledger.totals().fallbacks == 1


def test_economy_asks_only_when_the_rule_says_done() -> None:
    verdict, backend, ledger = verify(None, 3.0, Schedule.ECONOMY)
    assert not verdict.done and backend.requests == []
    assert [r.status for r in ledger.records] == ["cached"]
    answer = reply(evidence="adjacent", progress=100, done=True)
    verdict, backend, _ = verify(answer, 1.0, "economy")
    assert verdict.done and len(backend.requests) == 1


def test_the_verification_prompt_shows_the_cell_in_front_and_the_rule() -> None:
    _, backend, _ = verify(reply(evidence="", progress=0, done=False), 1.0)
    text = backend.requests[0].messages[1].text()
    assert "s0: go to the red ball — target: red ball" in text
    assert "In the cell in front: red ball" in text
    assert "Consistent-evidence rule: done (facing the red ball, adjacent)" in text
    assert "last action: none yet" in text
