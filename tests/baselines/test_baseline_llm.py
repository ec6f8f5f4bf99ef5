"""The LLM brains with scripted models: what they send, that they obey, re-ask and fall
back, and how many calls they make. A model that answers what the rule brain decided
must reproduce the rule counterpart's episode exactly."""

from __future__ import annotations

import json
import re
from collections.abc import Iterator
from typing import Any

import pytest
from baseline_helpers import actions, decisions, play, rules

from maconav.agents.baselines.coela import ChoiceAnswer
from maconav.agents.baselines.mapgpt import MapAnswer
from maconav.agents.baselines.navgpt import StepAnswer
from maconav.llm.accounting import CallLedger
from maconav.llm.testing import FunctionBackend, ScriptedBackend
from maconav.llm.types import ChatRequest

SEED = 3
INSTRUCTION = "first go to the purple box, then go to the blue box, and finally go to the red ball"
OUTPUT = {"navgpt": StepAnswer, "mapgpt": MapAnswer, "coela": ChoiceAnswer}


def user_text(request: ChatRequest) -> str:
    return next(m for m in request.messages if m.role == "user").text()


def altered(answer: str, **changes: Any) -> str:
    return json.dumps({**json.loads(answer), **changes})


def replies(items: list[str]) -> FunctionBackend:
    """A model that says ``items`` in order."""
    said: Iterator[str] = iter(items)
    return FunctionBackend(lambda request: next(said))


# --------------------------------------------------------------------------- all three


@pytest.mark.parametrize("name", ["navgpt", "mapgpt", "coela"])
def test_a_model_answering_as_the_rules_reproduces_their_episode(name: str) -> None:
    ruled, ruled_report = rules(name, SEED)
    script = decisions(ruled)
    backend, ledger = ScriptedBackend(script), CallLedger()
    record, report = play(name, SEED, backend, ledger)
    assert actions(record) == actions(ruled) and report.actions == ruled_report.actions
    assert report.success and record.final_phase == "DONE"
    assert len(backend.requests) == len(script) == record.usage.calls
    assert [r.status for r in ledger.records] == ["ok"] * len(script)
    assert {r.role for r in ledger.records} == {name} and record.calls == ledger.records
    assert all(r.output is OUTPUT[name] and r.role == name for r in backend.requests)
    assert {e.agent for e in record.trace if e.next_phase == "ACTION"} == {name}
    assert [s.reason for s in record.steps] == [s.reason for s in ruled.steps]


@pytest.mark.parametrize("name", ["navgpt", "mapgpt", "coela"])
def test_garbage_falls_back_to_the_rules(name: str) -> None:
    ruled, _ = rules(name, SEED)
    ledger = CallLedger()
    record, report = play(name, SEED, FunctionBackend(lambda request: "no JSON at all"),
                          ledger, max_reasks=1)
    assert actions(record) == actions(ruled) and report.success
    decided = len(decisions(ruled))
    assert [r.status for r in ledger.records] == ["reask", "error", "fallback"] * decided
    assert record.usage.fallbacks == decided and record.usage.calls == 2 * decided
    assert {e.agent for e in record.trace if e.next_phase == "ACTION"} == {f"{name}-rules"}


# --------------------------------------------------------------------------- NavGPT


def test_navgpt_asks_once_per_step_with_the_observation_and_the_history() -> None:
    ruled, _ = rules("navgpt", SEED)
    backend, ledger = ScriptedBackend(decisions(ruled)), CallLedger()
    record, _ = play("navgpt", SEED, backend, ledger)
    assert [r.step for r in ledger.records] == list(range(record.num_actions))
    first = backend.requests[0]
    assert "MoveForward" in first.messages[0].text() and first.messages[0].role == "system"
    text = user_text(first)
    assert f"Instruction: {INSTRUCTION}" in text
    assert "- none: this is the first step" in text
    assert "Step 0: you are at (0, 0) facing 0°" in text
    for view in ("front", "left", "right", "back"):
        assert re.search(rf"^- {view}: (open|blocked); sees ", text, re.MULTILINE), view
    assert re.search(r"\d+\.\d m at [+-]\d+°", text)  # landmarks with distance and bearing
    assert "- directly in front: " in text
    later = user_text(backend.requests[20])
    history = re.findall(r"^- t=(\d+) at ", later, re.MULTILINE)
    assert history == [str(t) for t in range(8, 20)]  # the last 12 steps only
    step = record.steps[19]
    assert f"thought: {step.reason}; action: {step.action.value} → " \
           f"{step.outcome.status.value}" in later
    assert "Step 20: " in later


def test_navgpt_obeys_the_model() -> None:
    backend = ScriptedBackend([StepAnswer(thought="look right first", action="TurnRight"),
                               StepAnswer(thought="I believe I am done", action="Stop")])
    record, report = play("navgpt", SEED, backend)
    assert actions(record) == ["TurnRight", "Stop"] and report.actions == actions(record)
    assert record.final_phase == "DONE" and record.reason == "I believe I am done"
    assert not report.success
    assert "thought: look right first; action: TurnRight → turned" in \
        user_text(backend.requests[1])


# --------------------------------------------------------------------------- MapGPT


def test_mapgpt_asks_once_per_plan_with_the_map_in_the_prompt() -> None:
    ruled, _ = rules("mapgpt", SEED)
    script = decisions(ruled)
    backend, ledger = ScriptedBackend(script), CallLedger()
    record, _ = play("mapgpt", SEED, backend, ledger)
    assert 4 * len(script) < record.num_actions  # far fewer calls than steps
    planned = [e.t for e in record.trace if e.phase == "PLANNING"]
    assert [r.step for r in ledger.records] == planned
    text = user_text(backend.requests[0])
    assert f"Instruction: {INSTRUCTION}" in text
    assert "- 0: go to the purple box\n- 1: go to the blue box\n- 2: go to the red ball" in text
    assert "Your progress and plan so far: nothing done yet; no plan yet" in text
    assert "You are at v0 (0, 0) facing 0°" in text and "Why you are asked: the episode starts" \
        in text
    nodes = re.findall(r"^- v(\d+) \([-\d., ]+\): (.*)$", text, re.MULTILINE)
    assert nodes and all("steps" in what for _, what in nodes)
    assert any("frontier" in what for _, what in nodes)
    assert json.loads(script[0])["next_node"] in [int(v) for v, _ in nodes]
    second = user_text(backend.requests[1])
    plan = json.loads(script[0])["plan"]
    assert f"Your progress and plan so far: parts done []; plan: {plan}" in second
    assert "Why you are asked: the last plan (to v" in second
    assert re.search(r"^Trajectory \(nodes visited, latest last\): v0 v\d+", second, re.MULTILINE)


def test_mapgpt_re_asks_impossible_answers() -> None:
    ruled, _ = rules("mapgpt", SEED)
    script = decisions(ruled)
    wrong = [altered(script[0], next_node=9999), altered(script[0], next_node=0),
             altered(script[0], progress=[7])]
    backend, ledger = replies(wrong + script), CallLedger()
    record, _ = play("mapgpt", SEED, backend, ledger, max_reasks=3)
    assert actions(record) == actions(ruled)
    assert [r.status for r in ledger.records[:4]] == ["reask", "reask", "reask", "ok"]
    errors = [r.error for r in ledger.records[:3]]
    assert "there is no node v9999 on the map" in errors[0]
    assert "the robot is at v0 already" in errors[1]
    assert "progress [7]: the parts are numbered 0 to 2" in errors[2]
    retry = backend.requests[1].messages
    assert retry[-2].role == "assistant" and retry[-2].text() == wrong[0]
    assert "there is no node v9999 on the map" in retry[-1].text()


def test_mapgpt_walks_to_the_node_the_model_names_then_stops() -> None:
    ruled, _ = rules("mapgpt", SEED)
    rule_node = json.loads(decisions(ruled)[0])["next_node"]
    asked: list[str] = []

    def model(request: ChatRequest) -> MapAnswer:
        """First the last node offered that the rules did not choose, then Stop."""
        asked.append(user_text(request))
        nodes = [int(v) for v in re.findall(r"^- v(\d+) ", asked[-1], re.MULTILINE)]
        other = next(v for v in reversed(nodes) if v != rule_node) if len(asked) == 1 else None
        return MapAnswer(thought="try another way", plan="see what is there", progress=[],
                         next_node=other)

    record, _ = play("mapgpt", SEED, FunctionBackend(model))
    chosen = record.steps[0].reason.split(":")[0]
    assert chosen != f"to v{rule_node}" and chosen.startswith("to v")
    assert all(s.reason.startswith(chosen) for s in record.steps[:-1])
    assert record.final_phase == "DONE" and record.steps[-1].action.value == "Stop"
    assert len(asked) == 2 and 1 < record.num_actions <= 9  # at most 8 actions, then Stop


# --------------------------------------------------------------------------- CoELA


def test_coela_offers_numbered_plans_and_asks_once_per_plan() -> None:
    ruled, _ = rules("coela", SEED)
    script = decisions(ruled)
    backend, ledger = ScriptedBackend(script), CallLedger()
    record, _ = play("coela", SEED, backend, ledger)
    assert 4 * len(script) < record.num_actions
    text = user_text(backend.requests[0])
    assert "there is no one to\ntalk to" in backend.requests[0].messages[0].text()
    assert "Task progress (memory): reached 0 of 3 targets (none); next: go to the purple " \
           "box" in text
    assert "Previous plans (latest last):\n- none yet" in text
    options = re.findall(r"^(\d+)\. (.*)$", text, re.MULTILINE)
    assert [int(i) for i, _ in options] == list(range(len(options)))
    assert options[-1][1] == "stop"
    assert all(re.fullmatch(r"(go to the .+|explore the frontier) at \([-\d., ]+\)", what)
               for _, what in options[:-1])
    later = user_text(backend.requests[2])
    assert re.search(r"^- explore the frontier at \(.*\) → (explored|arrived)", later,
                     re.MULTILINE)
    # one of the targets reached: the progress says so
    assert any("reached 1 of 3 targets (go to the purple box); next: go to the blue box"
               in user_text(r) for r in backend.requests)


def test_coela_re_asks_a_choice_out_of_range() -> None:
    ruled, _ = rules("coela", SEED)
    script = decisions(ruled)
    backend, ledger = replies([altered(script[0], choice=99)] + script), CallLedger()
    record, _ = play("coela", SEED, backend, ledger)
    assert actions(record) == actions(ruled)
    assert [r.status for r in ledger.records[:2]] == ["reask", "ok"]
    assert "choice 99 is not offered: choose 0 to" in ledger.records[0].error
    assert "choice 99 is not offered" in backend.requests[1].messages[-1].text()


def test_coela_carries_out_the_plan_the_model_picks() -> None:
    ruled, _ = rules("coela", SEED)
    rule_choice = json.loads(decisions(ruled)[0])["choice"]
    picked: list[str] = []

    def model(request: ChatRequest) -> ChoiceAnswer:
        """First the last frontier offered that the rules did not choose, then stop."""
        options = re.findall(r"^(\d+)\. (.*)$", user_text(request), re.MULTILINE)
        if picked:
            return ChoiceAnswer(thought="enough", choice=int(options[-1][0]))
        i, what = next(o for o in reversed(options)
                       if o[1].startswith("explore") and int(o[0]) != rule_choice)
        picked.append(what)
        return ChoiceAnswer(thought="elsewhere first", choice=int(i))

    record, _ = play("coela", SEED, FunctionBackend(model))
    assert record.num_actions > 1 and all(s.reason == picked[0] for s in record.steps[:-1])
    assert record.final_phase == "DONE" and record.reason == "enough"
