"""LLMExecutor: the model picks an offered vertex, the map executor plans the way there."""

from __future__ import annotations

from typing import get_args

from llm_helpers import Scene, reply

from maconav.agents import MapExecutor
from maconav.agents.llm import LLMExecutor, Schedule
from maconav.agents.llm.mirror import mirror_answer
from maconav.llm.accounting import CallLedger
from maconav.llm.backend import LLMBackend
from maconav.llm.testing import FunctionBackend
from maconav.llm.types import ChatRequest
from maconav.types import (
    Action,
    ActionOutcome,
    ActionProposal,
    MapStats,
    OutcomeStatus,
    ReflectionEvent,
    StepRecord,
)


def ready(executor: MapExecutor | LLMExecutor, scene: Scene) -> None:
    executor.reset(scene.description.pose)
    executor.update_map(scene.description.pose, scene.description, 0)


def llm(backend: LLMBackend, scene: Scene, ledger: CallLedger,
        schedule: Schedule = Schedule.PAPER) -> LLMExecutor:
    executor = LLMExecutor(backend, ledger, MapExecutor(), schedule=schedule)
    ready(executor, scene)
    return executor


def rule_based(scene: Scene) -> ActionProposal:
    executor = MapExecutor()
    ready(executor, scene)
    return executor.decide(scene.subtask, scene.description, [])


def offered(request: ChatRequest) -> tuple[int, ...]:
    assert request.output is not None
    return get_args(request.output.model_fields["vertex"].annotation)


def test_the_prompt_shows_options_map_history_and_risk_alerts(scene: Scene,
                                                              ledger: CallLedger) -> None:
    backend = FunctionBackend(mirror_answer)
    executor = llm(backend, scene, ledger)
    executor.note_risk(1.0, 0.0, 0.8)
    pose = scene.description.pose
    retrieval = ReflectionEvent(t=0, kind="retrieval", flagged=True, at=(0.0, 1.0),
                                detail="'glare ahead' ~ exp-glass (0.93): transparent obstacle")
    step = StepRecord(t=0, pose=pose, subtask=0, action=Action.TURN_LEFT, reason="look",
                      outcome=ActionOutcome(action=Action.TURN_LEFT, status=OutcomeStatus.TURNED,
                                            pose=pose),
                      observation=scene.description, reflections=[retrieval],
                      map=MapStats(vertices=1, edges=0, blocked_edges=0, frontiers=0,
                                   landmarks=0))
    executor.decide(scene.subtask, scene.description, [step])
    (request,) = backend.requests
    text = request.messages[1].text()
    ids = offered(request)
    assert len(ids) > 1 and all(f"- v{v} (" in text for v in ids)
    assert "(the path planner's choice)" in text.split(f"- v{ids[0]} (")[1].split("\n")[0]
    risky = executor.map.find_vertex(1.0, 0.0)
    assert f"- v{risky} at (1, 0): resembles past failures (p = 0.80)" in text
    assert f"v{executor.map.find_vertex(0.0, 1.0)} at (0, 1): 'glare ahead' ~ exp-glass" in text
    assert "t=0 at (0, 0) facing 0°: TurnLeft → turned" in text
    assert f"Subtask: s0: {scene.subtask.text}" in text and "Landmarks on the map:" in text


def test_choosing_the_planners_vertex_keeps_its_proposal(scene: Scene,
                                                         ledger: CallLedger) -> None:
    proposal = llm(FunctionBackend(mirror_answer), scene, ledger).decide(
        scene.subtask, scene.description, [])
    expected = rule_based(scene)
    assert proposal.model_copy(update={"reason": expected.reason}) == expected
    assert proposal.reason.startswith(expected.reason)


def test_choosing_another_vertex_plans_the_way_there(scene: Scene, ledger: CallLedger) -> None:
    backend = FunctionBackend(lambda r: reply(reason="farther", vertex=offered(r)[-1]))
    executor = llm(backend, scene, ledger)
    proposal = executor.decide(scene.subtask, scene.description, [])
    chosen = offered(backend.requests[0])[-1]
    assert proposal.target_vertex == chosen != rule_based(scene).target_vertex
    assert proposal.action is not Action.STOP and "chosen by the model: farther" in proposal.reason


def test_a_copied_reason_is_not_passed_on_but_the_vertex_is_kept(scene: Scene,
                                                                  ledger: CallLedger) -> None:
    backend = FunctionBackend(lambda r: reply(reason="<why this vertex, in a few words>",
                                              vertex=offered(r)[-1]))
    proposal = llm(backend, scene, ledger).decide(scene.subtask, scene.description, [])
    assert proposal.target_vertex == offered(backend.requests[0])[-1]
    assert "why this vertex" not in proposal.reason and "copied" in proposal.reason
    (record,) = ledger.records
    assert record.status == "ok" and "copies the prompt's example" in (record.note or "")


def test_a_vertex_that_was_not_offered_is_reasked(scene: Scene, ledger: CallLedger) -> None:
    def hallucinate_once(request: ChatRequest) -> str:
        if len(backend.requests) == 1:
            return reply(reason="there", vertex=9999)
        return reply(reason="ok", vertex=offered(request)[0])

    backend = FunctionBackend(hallucinate_once)
    llm(backend, scene, ledger).decide(scene.subtask, scene.description, [])
    assert [r.status for r in ledger.records] == ["reask", "ok"]
    assert "vertex" in ledger.records[0].error
    assert "9999" in backend.requests[1].messages[-2].text()  # its answer, then the error


def test_the_map_executor_decides_when_the_model_fails(scene: Scene, ledger: CallLedger) -> None:
    proposal = llm(FunctionBackend(lambda r: "v3"), scene, ledger).decide(
        scene.subtask, scene.description, [])
    assert proposal == rule_based(scene)
    assert ledger.totals().fallbacks == 1


def test_economy_follows_the_chosen_vertex_without_asking(scene: Scene,
                                                          ledger: CallLedger) -> None:
    backend = FunctionBackend(lambda r: reply(reason="far", vertex=offered(r)[-1]))
    executor = llm(backend, scene, ledger, Schedule.ECONOMY)
    first = executor.decide(scene.subtask, scene.description, [])
    again = executor.decide(scene.subtask, scene.description, [])
    assert len(backend.requests) == 1 and [r.status for r in ledger.records] == ["ok", "cached"]
    assert again.target_vertex == first.target_vertex
    executor.on_mismatch(first, ActionOutcome(action=first.action,
                                              status=OutcomeStatus.BLOCKED,
                                              pose=scene.description.pose))
    executor.decide(scene.subtask, scene.description, [])  # a surprise: decide afresh
    assert len(backend.requests) == 2


# -- grounding and the progress guard -------------------------------------------------------

def test_a_frontier_while_the_target_is_mapped_is_rejected() -> None:
    from maconav.agents.llm.executor import MoveAnswer, Option, _move_problem

    options = {4: Option(4, "target", (4, 0), 3.0), 9: Option(9, "frontier", (9, 1), 7.0)}
    why = _move_problem(MoveAnswer(reason="", vertex=9), options, frozenset({4}))
    assert why is not None and "v4 is next to it (3 actions); v9 is a frontier" in why
    assert _move_problem(MoveAnswer(reason="", vertex=4), options, frozenset({4})) is None
    assert _move_problem(MoveAnswer(reason="", vertex=9), {9: options[9]}, frozenset()) is None


def test_the_guard_warns_then_hands_over_after_idle_model_driven_steps() -> None:
    from maconav.agents.llm.executor import _Guard

    guard = _Guard()
    said = []
    for here in [1, 2, 1, 2, 1, 2, 1, 2, 1]:  # oscillating between two known vertices
        said.append(guard.observe(0, here, 5.0, steps=3))
        guard.driven = True
    assert said == ["", "", "", "", "warn", "", "", "hand over", ""]
    assert "(v1 → v2 → v1)" in guard.evidence()
    # progress (a new vertex, or a target stand closer) resets the count
    fresh = _Guard()
    steps = [fresh.observe(0, v, cost, steps=2) for v, cost in [(1, 9), (1, 8), (1, 7)]]
    assert steps == ["", "", ""]
    # steps the map executor chose are not the model's to answer for
    rules = _Guard()
    assert [rules.observe(0, v, 5.0, steps=1) for v in [1, 1, 1]] == ["", "", ""]


def test_the_guard_charges_choices_dearer_than_the_map_executors_own() -> None:
    from maconav.agents.llm.executor import _Guard

    guard = _Guard()
    said = []
    for here, extra in [(1, 5.0), (2, 4.0), (3, 0.0), (4, 9.0), (5, -3.0)]:
        said.append(guard.observe(0, here, 5.0, steps=8))  # always new ground
        guard.driven = True
        guard.charge(extra)
    # 9 extra actions by the third step: warn; 18 by the fifth (a cheaper choice earns
    # nothing back): hand over
    assert said == ["", "", "warn", "", "hand over"]
    assert "cost 18 actions more" in guard.evidence() and guard.costly
    # a new subtask starts from nothing
    assert guard.observe(1, 7, 5.0, steps=8) == "" and not guard.costly
