"""Semantic re-asks and fall-backs, and how each attempt is booked."""

from __future__ import annotations

import pytest
from pydantic import BaseModel

from maconav.agents.llm.asking import Asker
from maconav.llm.accounting import CallLedger
from maconav.llm.errors import (
    BudgetExceededError,
    EmptyReplyError,
    RefusalError,
    ReplyError,
    TransportError,
    TruncatedReplyError,
)
from maconav.llm.testing import ScriptedBackend
from maconav.llm.types import Decoding, Message

QUESTION = [Message.user("How many?")]


class Count(BaseModel):
    n: int


def statuses(ledger: CallLedger) -> list[tuple[str, int]]:
    return [(r.status, r.attempt) for r in ledger.records]


def test_a_reask_after_invalid_json_then_success(ledger: CallLedger) -> None:
    backend = ScriptedBackend(["three", '{"n": 3}'])
    assert Asker(backend, ledger, "planner").ask(QUESTION, Count) == Count(n=3)
    assert statuses(ledger) == [("reask", 1), ("ok", 2)]
    assert ledger.records[0].error.startswith("InvalidReplyError")
    again = backend.requests[1].messages
    assert again[:-2] == QUESTION and again[-2] == Message.assistant("three")
    assert "cannot be used" in again[-1].text() and again[-1].role == "user"


def test_an_impossible_answer_is_reasked_with_the_checks_message(ledger: CallLedger) -> None:
    backend = ScriptedBackend(['{"n": 9}', '{"n": 2}'])
    answer = Asker(backend, ledger, "executor").ask(
        QUESTION, Count, check=lambda a: None if a.n < 5 else f"{a.n} is not among 0..4")
    assert answer == Count(n=2)
    assert ledger.records[0].error == "9 is not among 0..4"
    assert "9 is not among 0..4" in backend.requests[1].messages[-1].text()


def test_exhausted_reasks_fall_back_and_say_why(ledger: CallLedger) -> None:
    backend = ScriptedBackend(["x", "y", "z"])
    assert Asker(backend, ledger, "observer", max_reasks=2).ask(QUESTION, Count) is None
    assert statuses(ledger) == [("reask", 1), ("reask", 2), ("error", 3), ("fallback", 3)]
    totals = ledger.totals()
    assert (totals.calls, totals.reasks, totals.fallbacks) == (3, 2, 1)
    assert "InvalidReplyError" in ledger.records[-1].error


def test_no_reasks_means_one_attempt(ledger: CallLedger) -> None:
    assert Asker(ScriptedBackend(["x"]), ledger, "planner", max_reasks=0).ask(
        QUESTION, Count) is None
    assert statuses(ledger) == [("error", 1), ("fallback", 1)]
    with pytest.raises(ValueError):
        Asker(ScriptedBackend([]), ledger, "planner", max_reasks=-1)


@pytest.mark.parametrize("error", [RefusalError("refused", "I cannot help with that"),
                                   EmptyReplyError("no content"),
                                   TruncatedReplyError("cut off", '{"n": ')])
def test_reply_errors_are_reasked(ledger: CallLedger, error: ReplyError) -> None:
    backend = ScriptedBackend([error, '{"n": 1}'])
    asker = Asker(backend, ledger, "planner", decoding=Decoding(max_tokens=100))
    assert asker.ask(QUESTION, Count) == Count(n=1)
    assert statuses(ledger) == [("reask", 1), ("ok", 2)]
    second = backend.requests[1]
    # what the model said (if anything) goes back to it before the complaint
    assert len(second.messages) == len(QUESTION) + (2 if error.text else 1)
    truncated = isinstance(error, TruncatedReplyError)
    assert second.decoding.max_tokens == (200 if truncated else 100)
    assert ("more briefly" in second.messages[-1].text()) is truncated


def test_a_transport_error_falls_back_at_once(ledger: CallLedger) -> None:
    backend = ScriptedBackend([TransportError("HTTP 503; gave up after 3 attempts", 503, 3)])
    assert Asker(backend, ledger, "executor").ask(QUESTION, Count) is None
    assert statuses(ledger) == [("error", 1), ("fallback", 1)]
    assert "HTTP 503" in ledger.records[-1].error and len(backend.requests) == 1


def test_an_exhausted_budget_falls_back_without_a_call() -> None:
    ledger = CallLedger(spend_cap=0.0)
    backend = ScriptedBackend(['{"n": 1}'])
    assert Asker(backend, ledger, "planner").ask(QUESTION, Count) is None
    assert statuses(ledger) == [("fallback", 0)] and backend.requests == []
    assert ledger.records[0].error.startswith("BudgetExceededError")


def test_a_backend_that_enforces_the_budget_falls_back_too(ledger: CallLedger) -> None:
    backend = ScriptedBackend(['{"n": 1}', BudgetExceededError("cap reached")])
    asker = Asker(backend, ledger, "planner")
    assert asker.ask(QUESTION, Count, check=lambda a: "no") is None
    assert statuses(ledger) == [("reask", 1), ("fallback", 1)]


def test_records_carry_usage_model_step_and_role(ledger: CallLedger) -> None:
    ledger.step = 7
    Asker(ScriptedBackend(['{"n": 1}'], model="m-1"), ledger, "observer").ask(QUESTION, Count)
    (record,) = ledger.records
    assert (record.role, record.model, record.step, record.status) == ("observer", "m-1", 7, "ok")
    assert record.prompt_tokens > 0 and record.completion_tokens > 0 and record.latency_s >= 0


def test_keys_never_reach_the_ledger(ledger: CallLedger) -> None:
    leak = TransportError("HTTP 401: bad Authorization Bearer sk-live-0123456789abcdef")
    Asker(ScriptedBackend([leak]), ledger, "planner").ask(QUESTION, Count)
    assert all("0123456789" not in (r.error or "") for r in ledger.records)
    assert "[redacted]" in ledger.records[0].error


def test_a_skipped_call_is_cached_not_a_call(ledger: CallLedger) -> None:
    Asker(ScriptedBackend([]), ledger, "observer").cached()
    assert statuses(ledger) == [("cached", 0)]
    assert (ledger.totals().calls, ledger.totals().cached) == (0, 1)
