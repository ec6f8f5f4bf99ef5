"""Whole chain-3 episodes over real HTTP against a server that misbehaves on purpose.

The executor is LLM-driven (the other roles stay rule-based) and the server
answers every request with the minimal valid reply (the first offered vertex,
which is the map executor's own choice) except the scripted faults. Each fault
must lead to its documented handling, booked in the call records, and the
episode must complete exactly as the rule-based one does.
"""

from __future__ import annotations

import json

import pytest

from maconav.config import LLMConfig, RoleLLMConfig, RunConfig
from maconav.eval.llm_runtime import llm_runtime
from maconav.eval.runner import EpisodeResult, run_episode
from maconav.llm.testing import (
    FaultServer,
    ServerReply,
    allow_network,
    chat_completion,
    error_body,
    minimal_completion,
)
from maconav.types import CallRecord

OFF = RoleLLMConfig(enabled=False)
SECRET = "sk-fault-test-0123456789"


@pytest.fixture(scope="module")
def rule_based() -> EpisodeResult:
    return run_episode(RunConfig(suite="chain-3"), 0)


def run_against(server: FaultServer, **llm: object) -> tuple[EpisodeResult, list[CallRecord]]:
    config = RunConfig(suite="chain-3", llm=LLMConfig(
        base_url=server.base_url, model="fault-model", timeout=0.3, max_attempts=3,
        roles={"planner": OFF, "observer": OFF, "global_reflector": OFF}, **llm))
    calls: list[CallRecord] = []
    runtime = llm_runtime(config.llm)
    assert runtime is not None
    with allow_network():
        try:
            result = run_episode(config, 0, runtime=runtime, on_calls=calls.extend)
        finally:
            runtime.close()
    return result, calls


def first_call(calls: list[CallRecord]) -> list[tuple[str, int]]:
    """(status, transport attempts) of the records of the episode's first executor call."""
    out = []
    for record in calls:
        out.append((record.status, record.transport_attempts))
        if record.status in ("ok", "fallback"):
            break
    return out


def content(**fields: object) -> ServerReply:
    return ServerReply(chat_completion(json.dumps(fields)))


FAULTS = {
    "429 then retry-after-ms": (
        [ServerReply(error_body("slow down", "rate_limit"), 429, {"retry-after-ms": "20"})],
        [("ok", 2)]),
    "429 then retry-after seconds": (
        [ServerReply(error_body("slow down", "rate_limit"), 429, {"retry-after": "0"})],
        [("ok", 2)]),
    "503 then success": ([ServerReply(error_body("overloaded"), 503)], [("ok", 2)]),
    "a hung reply past the read timeout": (
        [ServerReply(chat_completion("{}"), delay_s=1.0)], [("ok", 2)]),
    "broken JSON": ([ServerReply(chat_completion('{"reason": "x", "vertex": '))],
                    [("reask", 1), ("ok", 1)]),
    "JSON that violates the schema": ([content(reason="x", where="left")],
                                      [("reask", 1), ("ok", 1)]),
    "finish_reason length": ([ServerReply(chat_completion('{"reason": "a lo',
                                                          finish_reason="length"))],
                             [("reask", 1), ("ok", 1)]),
    "a refusal": ([ServerReply(chat_completion(None, refusal="I cannot help with that."))],
                  [("reask", 1), ("ok", 1)]),
    "a hallucinated vertex id": ([content(reason="the far door", vertex=987654)],
                                 [("reask", 1), ("ok", 1)]),
    "a server down for good: fall back": (
        [ServerReply(error_body("down"), 500)] * 3, [("error", 3), ("fallback", 1)]),
}


@pytest.mark.parametrize("name", list(FAULTS))
def test_a_fault_is_handled_and_the_episode_completes(name: str, rule_based: EpisodeResult,
                                                      monkeypatch) -> None:
    monkeypatch.setenv("MACONAV_API_KEY", SECRET)
    faults, expected = FAULTS[name]
    with FaultServer(faults, default=minimal_completion) as server:
        result, calls = run_against(server)
    assert first_call(calls) == expected
    # every request the server saw is booked, transport retries included
    assert len(server.requests) == sum(c.transport_attempts for c in calls if c.is_call)
    # the minimal answer is the map executor's own choice: the rule-based trajectory
    assert result.actions == rule_based.actions and result.metrics.success
    usage = result.llm["executor"]
    assert usage.reasks == sum(s == "reask" for s, _ in expected)
    assert usage.fallbacks == sum(s == "fallback" for s, _ in expected)
    assert SECRET not in json.dumps([c.model_dump() for c in calls])
    assert SECRET not in result.model_dump_json()
    assert all(r.headers.get("authorization") == f"Bearer {SECRET}" for r in server.requests)


def test_every_reply_unusable_falls_back_each_call_and_completes(
        rule_based: EpisodeResult) -> None:
    garbage = ServerReply(chat_completion("not json at all"))
    with FaultServer(default=lambda request: garbage) as server:
        result, calls = run_against(server, max_reasks=1)
    decisions = [c for c in calls if c.status in ("ok", "fallback")]
    assert decisions and all(c.status == "fallback" for c in decisions)
    asked = [c for c in decisions if c.failure != "benched"]
    assert result.llm["executor"].reasks == len(asked)  # one re-ask each, then give up
    # after 4 unusable answers in a row the executor is benched for 16 asks (guarded)
    assert result.llm["executor"].guarded == len(asked) // 4 > 0
    assert result.actions == rule_based.actions


def test_the_spending_cap_stops_calls_but_not_the_episode(tmp_path,
                                                          rule_based: EpisodeResult) -> None:
    prices = tmp_path / "prices.json"
    # minimal_completion books 1 + 1 tokens: $2 per call at $1M per million tokens
    prices.write_text(json.dumps({"fault-server": {"prompt": 1e6, "completion": 1e6}}))
    with FaultServer(default=minimal_completion) as server:
        result, calls = run_against(server, prices=prices, spend_cap_usd=5.0)
        sent = len(server.requests)
    assert sent == 3  # $2, $4, $6: the third call crosses the cap, no fourth is sent
    assert result.metrics.llm_calls == 3 and result.metrics.cost_usd == pytest.approx(6.0)
    assert any(c.status == "fallback" and "cap" in (c.error or "") for c in calls)
    assert result.actions == rule_based.actions
