"""Transport retries on a mock transport: which failures, how long the waits, when to stop."""

from __future__ import annotations

from collections.abc import Callable
from datetime import datetime, timedelta, timezone
from email.utils import format_datetime
from typing import Any

import httpx
import pytest
from pydantic import BaseModel

from maconav.llm.errors import TransportError
from maconav.llm.openai import OpenAICompatibleClient, RetryPolicy, retry_after_s
from maconav.llm.testing import FakeClock, chat_completion, error_body
from maconav.llm.types import ChatRequest, Message

MakeClient = Callable[..., OpenAICompatibleClient]


class Ok(BaseModel):
    ok: bool


REQUEST = ChatRequest(messages=[Message.user("ready?")], output=Ok)


def ok() -> httpx.Response:
    return httpx.Response(200, json=chat_completion('{"ok": true}'))


def failing(status: int, message: str = "try later", **headers: str) -> httpx.Response:
    return httpx.Response(status, json=error_body(message), headers=headers)


@pytest.mark.parametrize("status", [408, 409, 429, 500, 502, 503, 504])
def test_retryable_statuses_are_retried(make_client: MakeClient, wire: Any, clock: FakeClock,
                                        status: int) -> None:
    wire.push(failing(status), ok())
    assert make_client().complete(REQUEST).parsed == Ok(ok=True)
    assert len(wire.requests) == 2 and clock.slept == [0.5]


@pytest.mark.parametrize("error", [httpx.ReadTimeout, httpx.ConnectTimeout, httpx.ConnectError,
                                   httpx.ReadError, httpx.RemoteProtocolError])
def test_timeouts_and_dropped_connections_are_retried(make_client: MakeClient, wire: Any,
                                                      error: type[httpx.HTTPError]) -> None:
    wire.push(error, ok())
    assert make_client().complete(REQUEST).parsed == Ok(ok=True)
    assert len(wire.requests) == 2


@pytest.mark.parametrize("status", [400, 401, 403, 404, 422])
def test_other_client_errors_fail_at_once(make_client: MakeClient, wire: Any, clock: FakeClock,
                                          status: int) -> None:
    wire.push(failing(status, f"bad request {status}: unknown field 'x'"))
    with pytest.raises(TransportError, match=f"HTTP {status} .*unknown field 'x'") as caught:
        make_client().complete(REQUEST)
    assert (caught.value.status, caught.value.attempts) == (status, 1)
    assert len(wire.requests) == 1 and clock.slept == []


def test_a_client_error_after_retries_counts_the_attempts(make_client: MakeClient,
                                                          wire: Any) -> None:
    wire.push(failing(503), failing(400, "context too long"))
    with pytest.raises(TransportError, match="context too long") as caught:
        make_client().complete(REQUEST)
    assert (caught.value.status, caught.value.attempts) == (400, 2)


def test_a_non_retryable_transport_failure_fails_at_once(make_client: MakeClient,
                                                         wire: Any) -> None:
    wire.push(httpx.UnsupportedProtocol)
    with pytest.raises(TransportError, match="UnsupportedProtocol") as caught:
        make_client().complete(REQUEST)
    assert (caught.value.status, caught.value.attempts) == (None, 1)


def test_the_attempt_budget_stops_retries(make_client: MakeClient, wire: Any,
                                          clock: FakeClock) -> None:
    wire.push(*[failing(503, "overloaded")] * 3)
    client = make_client(retry=RetryPolicy(max_attempts=3, jitter_s=0))
    with pytest.raises(TransportError, match="HTTP 503 .*overloaded.*after 3 attempt") as caught:
        client.complete(REQUEST)
    assert (caught.value.status, caught.value.attempts) == (503, 3)
    assert clock.slept == [0.5, 1.0]


def test_exhausted_timeouts_have_no_status(make_client: MakeClient, wire: Any) -> None:
    wire.push(*[httpx.ReadTimeout] * 2)
    with pytest.raises(TransportError, match="ReadTimeout") as caught:
        make_client(retry=RetryPolicy(max_attempts=2)).complete(REQUEST)
    assert (caught.value.status, caught.value.attempts) == (None, 2)


def test_backoff_doubles_up_to_its_cap_plus_jitter(make_client: MakeClient, wire: Any,
                                                   clock: FakeClock) -> None:
    wire.push(*[failing(500)] * 5, ok())
    policy = RetryPolicy(max_attempts=6, backoff_initial_s=1, backoff_max_s=5, jitter_s=0.25)
    make_client(retry=policy).complete(REQUEST)
    for slept, base in zip(clock.slept, [1, 2, 4, 5, 5], strict=True):
        assert base <= slept <= base + 0.25


def test_the_time_budget_stops_retries(make_client: MakeClient, wire: Any,
                                       clock: FakeClock) -> None:
    wire.push(*[failing(503)] * 10)
    policy = RetryPolicy(max_attempts=10, time_budget_s=5, backoff_initial_s=2, jitter_s=0)
    with pytest.raises(TransportError) as caught:
        make_client(retry=policy).complete(REQUEST)
    # 0 s: fail, wait 2; 2 s: fail, and a 4 s wait would end past 5 s: stop.
    assert clock.slept == [2] and caught.value.attempts == 2


def test_a_retry_after_past_the_time_budget_stops_retries(make_client: MakeClient, wire: Any,
                                                          clock: FakeClock) -> None:
    wire.push(failing(429, **{"retry-after": "20"}))
    policy = RetryPolicy(time_budget_s=10, max_retry_after_s=60)
    with pytest.raises(TransportError) as caught:
        make_client(retry=policy).complete(REQUEST)
    assert (caught.value.status, caught.value.attempts) == (429, 1) and clock.slept == []


@pytest.mark.parametrize("headers, wait", [
    ({"retry-after-ms": "1500"}, 1.5),
    ({"retry-after": "2"}, 2.0),
    ({"retry-after": "0.25"}, 0.25),
    ({"retry-after-ms": "250", "retry-after": "7"}, 0.25),  # the finer one wins
    ({"retry-after": "3600"}, 5.0),  # capped
    ({"retry-after-ms": "-40"}, 0.0),
    ({"retry-after": "soon"}, 0.5),  # unreadable: the backoff instead
])
def test_retry_after_headers_set_the_wait(make_client: MakeClient, wire: Any, clock: FakeClock,
                                          headers: dict[str, str], wait: float) -> None:
    wire.push(failing(429, **headers), ok())
    make_client(retry=RetryPolicy(max_retry_after_s=5, jitter_s=0)).complete(REQUEST)
    assert clock.slept == [pytest.approx(wait)]


def test_retry_after_as_an_http_date(make_client: MakeClient, wire: Any,
                                     clock: FakeClock) -> None:
    when = datetime.now(timezone.utc) + timedelta(seconds=4)
    wire.push(failing(503, **{"retry-after": format_datetime(when, usegmt=True)}), ok())
    make_client().complete(REQUEST)
    (slept,) = clock.slept
    assert 2.5 <= slept <= 4.0  # the header has whole seconds


def test_retry_after_parsing() -> None:
    now = datetime(2024, 5, 1, 12, 0, 0, tzinfo=timezone.utc)
    assert retry_after_s({"Retry-After": "Wed, 01 May 2024 12:00:09 GMT"}, now) == 9.0
    assert retry_after_s({"retry-after": "Wed, 01 May 2024 11:00:00 GMT"}, now) == 0.0
    assert retry_after_s({"retry-after": "Wed, 01 May 2024 12:00:03 -0000"}, now) == 3.0
    assert retry_after_s({"retry-after": "not a date"}, now) is None
    assert retry_after_s({}, now) is None
