"""Whole chain-3 episodes with every role LLM-driven: a sensible model, a broken one, a
failing server, no budget; and the economy schedule against the paper's."""

from __future__ import annotations

from types import ModuleType

import pytest

from maconav.agents.llm import MirrorBackend
from maconav.config import RunConfig
from maconav.eval.runner import run_episode
from maconav.llm.accounting import CallLedger
from maconav.llm.errors import RefusalError, TransportError
from maconav.llm.testing import FunctionBackend
from maconav.llm.types import ChatRequest

SEED = 1  # a short episode (83 actions)


@pytest.fixture(scope="module")
def rule_based_actions() -> list[str]:
    return run_episode(RunConfig(suite="chain-3"), index=SEED).actions


def test_a_mirror_model_completes_the_episode_as_the_rules_do(
        llm_calls: ModuleType, rule_based_actions: list[str]) -> None:
    ledger = CallLedger()
    backend = MirrorBackend()
    record, report = llm_calls.run_episode("chain-3", SEED, backend, ledger, "paper")
    assert record.final_phase == "DONE" and report.success
    assert report.actions == rule_based_actions
    totals, roles = ledger.totals(), ledger.by_role()
    assert totals.fallbacks == totals.reasks == 0 and totals.calls == len(backend.requests)
    perceptions = sum(e.phase == "PERCEPTION" for e in record.trace)
    assert roles["observer"].calls == roles["executor"].calls == perceptions
    assert roles["planner"].calls > perceptions  # one decomposition, then verifications


@pytest.mark.parametrize("failure", ["garbage", "transport", "refusal"])
def test_a_failing_model_still_completes_the_episode_on_fallbacks(
        llm_calls: ModuleType, rule_based_actions: list[str], failure: str) -> None:
    def fail(request: ChatRequest) -> str | Exception:
        return {"garbage": "Sure! Here is my answer:", "refusal": RefusalError("no", "I won't"),
                "transport": TransportError("HTTP 503; gave up after 3 attempts", 503, 3)
                }[failure]

    ledger = CallLedger()
    record, report = llm_calls.run_episode("chain-3", SEED, FunctionBackend(fail), ledger,
                                           "paper")
    assert record.final_phase == "DONE" and report.actions == rule_based_actions
    totals = ledger.totals()
    attempts = 1 if failure == "transport" else 3  # a transport error is not re-asked
    benched = sum(r.failure == "benched" for r in ledger.records)
    asked = totals.fallbacks - benched
    assert totals.fallbacks > len(record.steps) and totals.calls == attempts * asked
    assert totals.reasks == (attempts - 1) * asked
    # unusable answers in a row bench the role (guarded); a transport failure does not
    assert (benched > 0 and totals.guarded > 0) is (failure != "transport")


def test_no_budget_means_no_calls_and_the_rule_based_episode(
        llm_calls: ModuleType, rule_based_actions: list[str]) -> None:
    ledger = CallLedger(spend_cap=0.0)
    backend = MirrorBackend()
    record, report = llm_calls.run_episode("chain-3", SEED, backend, ledger, "paper")
    assert report.actions == rule_based_actions and backend.requests == []
    assert ledger.totals().calls == 0 and ledger.totals().fallbacks > 0


def test_economy_asks_at_most_half_as_often_as_the_paper(llm_calls: ModuleType) -> None:
    paper = llm_calls.calls_per_step("chain-3", [SEED], "paper")
    economy = llm_calls.calls_per_step("chain-3", [SEED], "economy")
    assert economy["successes"] == paper["successes"] == 1
    assert economy["calls_per_step"] < paper["calls_per_step"] / 2
    assert economy["skipped"] > 0 and paper["calls_per_step"] >= 3  # observer+executor+verifier
