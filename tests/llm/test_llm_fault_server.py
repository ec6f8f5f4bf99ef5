"""The client against FaultServer over real HTTP: each fault, and how many attempts it took."""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Iterator
from typing import Any

import pytest
from pydantic import BaseModel, Field

from maconav.llm.errors import (
    InvalidReplyError,
    RefusalError,
    TransportError,
    TruncatedReplyError,
)
from maconav.llm.openai import OpenAICompatibleClient, RetryPolicy
from maconav.llm.testing import (
    FakeClock,
    FaultServer,
    ServerReply,
    allow_network,
    chat_completion,
    error_body,
)
from maconav.llm.types import ChatRequest, Message


class Turn(BaseModel):
    degrees: int = Field(ge=0, le=360)
    reason: str = ""


REQUEST = ChatRequest(messages=[Message.system("You steer."), Message.user("Which way?")],
                      output=Turn)
GOOD = ServerReply(chat_completion('{"degrees": 90, "reason": null}'))


@pytest.fixture
def server() -> Iterator[FaultServer]:
    with FaultServer() as server, allow_network():
        yield server


@pytest.fixture
def connect(make_client: Callable[..., OpenAICompatibleClient],
            server: FaultServer) -> Callable[..., OpenAICompatibleClient]:
    """A client for the fault server (real HTTP, the fake clock for retry waits)."""

    def make(**options: Any) -> OpenAICompatibleClient:
        options.setdefault("timeout", 5.0)
        return make_client(base_url=server.base_url, transport=None, **options)

    return make


def test_rate_limit_with_retry_after_then_success(server: FaultServer, connect: Callable[..., Any],
                                                  clock: FakeClock) -> None:
    server.push(ServerReply(error_body("slow down"), status=429, headers={"Retry-After": "1"}),
                GOOD)
    assert connect().complete(REQUEST).parsed == Turn(degrees=90)
    assert len(server.requests) == 2 and clock.slept == [1.0]


def test_unavailable_then_success(server: FaultServer, connect: Callable[..., Any],
                                  clock: FakeClock) -> None:
    server.push(ServerReply(error_body("overloaded"), status=503), GOOD)
    assert connect().complete(REQUEST).parsed == Turn(degrees=90)
    assert len(server.requests) == 2 and clock.slept == [0.5]


def test_a_hung_reply_times_out_then_success(server: FaultServer,
                                             connect: Callable[..., Any]) -> None:
    server.push(ServerReply(GOOD.body, delay_s=5.0), GOOD)
    started = time.monotonic()
    assert connect(timeout=0.3).complete(REQUEST).parsed == Turn(degrees=90)
    assert len(server.requests) == 2
    assert time.monotonic() - started < 3.0  # gave up on the hung one, did not wait it out


def test_persistent_failure_exhausts_the_attempts(server: FaultServer,
                                                  connect: Callable[..., Any]) -> None:
    server.push(*[ServerReply(error_body("down"), status=500)] * 3)
    with pytest.raises(TransportError, match="HTTP 500 .*down") as caught:
        connect(retry=RetryPolicy(max_attempts=3, jitter_s=0)).complete(REQUEST)
    assert (caught.value.status, caught.value.attempts) == (500, 3)
    assert len(server.requests) == 3 and server.pending == 0


def test_a_refused_connection_is_retried_then_reported(make_client: Callable[..., Any]) -> None:
    with FaultServer() as gone:
        base_url = gone.base_url  # a port nobody listens on once the server is closed
    with allow_network(), pytest.raises(TransportError, match="ConnectError") as caught:
        make_client(base_url=base_url, transport=None,
                    retry=RetryPolicy(max_attempts=2)).complete(REQUEST)
    assert (caught.value.status, caught.value.attempts) == (None, 2)


@pytest.mark.parametrize("reply, error, text", [
    (ServerReply(chat_completion('{"degrees": 90,')), InvalidReplyError, '{"degrees": 90,'),
    (ServerReply(b'{"choices": [{"message": '), InvalidReplyError, '{"choices": [{"message": '),
    (ServerReply(chat_completion('{"degrees": 720}')), InvalidReplyError, '{"degrees": 720}'),
    (ServerReply(chat_completion('{"degrees": 9', finish_reason="length")), TruncatedReplyError,
     '{"degrees": 9'),
    (ServerReply(chat_completion(None, refusal="I won't steer.")), RefusalError,
     "I won't steer."),
])
def test_unusable_replies_are_not_retried(server: FaultServer, connect: Callable[..., Any],
                                          reply: ServerReply, error: type[Exception],
                                          text: str) -> None:
    server.push(reply)
    with pytest.raises(error) as caught:
        connect().complete(REQUEST)
    assert caught.value.text == text  # type: ignore[attr-defined]
    assert len(server.requests) == 1


def test_tools_mode_over_http(server: FaultServer, connect: Callable[..., Any]) -> None:
    server.push(ServerReply(chat_completion(None, tool_arguments='{"degrees": 45}')))
    assert connect(structured_mode="tools").complete(REQUEST).parsed == Turn(degrees=45)
    assert server.requests[0].json()["tool_choice"]["function"]["name"] == "Turn"


def test_the_key_is_sent_as_a_header_and_nowhere_else(server: FaultServer,
                                                      connect: Callable[..., Any],
                                                      api_key: str) -> None:
    server.push(GOOD)
    connect().complete(REQUEST)
    (received,) = server.requests
    assert received.method == "POST" and received.path == "/v1/chat/completions"
    assert received.headers["authorization"] == f"Bearer {api_key}"
    others = {k: v for k, v in received.headers.items() if k != "authorization"}
    assert api_key not in json.dumps(others) and api_key.encode() not in received.body
    assert received.json()["response_format"]["json_schema"]["name"] == "Turn"
