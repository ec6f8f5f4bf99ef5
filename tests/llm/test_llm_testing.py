"""maconav.llm.testing: the network guard, CountingBackend, FaultServer's own behaviour;
and every llm module's doctests."""

from __future__ import annotations

import doctest
import importlib
import os
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

import httpx
import pytest
from pydantic import BaseModel, Field

from maconav.llm.errors import InvalidReplyError, LLMError, TransportError
from maconav.llm.openai import OpenAICompatibleClient
from maconav.llm.testing import (
    ALLOW_NETWORK_ENV,
    GUARD_NETWORK_ENV,
    CountingBackend,
    FaultServer,
    MinimalBackend,
    NetworkDisabledError,
    ScriptedBackend,
    ServerReply,
    allow_network,
    chat_completion,
    guard_network,
    minimal_completion,
    network_allowed,
)
from maconav.llm.types import ChatRequest, Message

MODULES = ["backend", "cassette", "errors", "images", "openai", "schema", "testing", "types",
           "accounting"]


class Probe(BaseModel):
    label: str = Field(min_length=3)
    count: int = Field(default=5, ge=2)
    flag: bool


REQUEST = ChatRequest(messages=[Message.user("probe")], output=Probe)


@pytest.fixture
def guarded(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(GUARD_NETWORK_ENV, "1")
    monkeypatch.delenv(ALLOW_NETWORK_ENV, raising=False)


@pytest.mark.parametrize("name", MODULES)
def test_doctests(name: str) -> None:
    module = importlib.import_module(f"maconav.llm.{name}")
    assert doctest.testmod(module, optionflags=doctest.ELLIPSIS).failed == 0


# --- the network guard ----------------------------------------------------------------

@pytest.mark.usefixtures("guarded")
def test_the_guard_refuses_when_on_and_allows_when_asked(
        monkeypatch: pytest.MonkeyPatch) -> None:
    assert not network_allowed()
    with allow_network():
        with allow_network():
            assert network_allowed()
        assert network_allowed()
    assert not network_allowed()
    monkeypatch.setenv(ALLOW_NETWORK_ENV, "1")
    assert network_allowed()


def test_this_test_suite_switches_the_guard_on() -> None:
    assert os.environ.get(GUARD_NETWORK_ENV) == "1"  # tests/conftest.py: guard_network()


@pytest.mark.usefixtures("guarded")
def test_the_guard_is_off_until_switched_on(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(GUARD_NETWORK_ENV)
    assert network_allowed()  # pytest is imported and a test is running: no matter
    guard_network()
    assert not network_allowed()


@pytest.mark.usefixtures("guarded")
def test_a_client_without_transport_is_refused_before_any_request(
        make_client: Callable[..., OpenAICompatibleClient]) -> None:
    with FaultServer([ServerReply(chat_completion('{"label": "abc", "flag": true}'))]) as server:
        client = make_client(base_url=server.base_url, transport=None)
        with pytest.raises(NetworkDisabledError) as caught:
            client.complete(REQUEST)
        assert server.requests == []
        message = str(caught.value)
        assert "network guard" in message and ALLOW_NETWORK_ENV in message
        assert "allow_network()" in message
        with allow_network():
            assert client.complete(REQUEST).parsed == Probe(label="abc", flag=True)
    # Agents fall back on LLMError; a refused network must fail the test instead.
    assert not isinstance(caught.value, LLMError)


# --- test backends --------------------------------------------------------------------

def test_counting_backend_counts_per_role_failed_calls_too() -> None:
    inner = ScriptedBackend(['{"label": "abc", "flag": true}', ValueError("boom")], model="s")
    counting = CountingBackend(inner)
    counting.complete(REQUEST.model_copy(update={"role": "observer"}))
    with pytest.raises(ValueError):
        counting.complete(REQUEST)
    assert counting.counts == {"observer": 1, "planner": 1} and counting.model == "s"


def test_minimal_backend_respects_bounds_and_defaults() -> None:
    assert MinimalBackend().complete(REQUEST).parsed == Probe(label="xxx", count=5, flag=False)


# --- FaultServer ----------------------------------------------------------------------

@pytest.fixture
def open_server() -> Iterator[Callable[..., FaultServer]]:
    servers: list[FaultServer] = []

    def start(*replies: ServerReply, **options: Any) -> FaultServer:
        servers.append(FaultServer(replies, **options).start())
        return servers[-1]

    with allow_network():
        yield start
    for server in servers:
        server.close()


@pytest.mark.parametrize("mode", ["json_schema", "json_object_schema", "tools"])
def test_the_minimal_default_answers_any_schema(open_server: Callable[..., FaultServer],
                                                make_client: Callable[..., Any],
                                                mode: str) -> None:
    server = open_server(default=minimal_completion)
    client = make_client(base_url=server.base_url, transport=None, structured_mode=mode)
    assert client.complete(REQUEST).parsed == Probe(label="xxx", flag=False)
    assert client.complete(ChatRequest(messages=[Message.user("hi")])).text == "ok"


def test_the_minimal_default_cannot_read_a_prompt_mode_schema(
        open_server: Callable[..., FaultServer], make_client: Callable[..., Any]) -> None:
    server = open_server(default=minimal_completion)
    client = make_client(base_url=server.base_url, transport=None, structured_mode="prompt")
    with pytest.raises(InvalidReplyError):
        client.complete(REQUEST)


def test_scripted_replies_come_first_then_the_default(open_server: Callable[..., FaultServer],
                                                      make_client: Callable[..., Any]) -> None:
    server = open_server(ServerReply(chat_completion('{"label": "one", "flag": true}')),
                         default=minimal_completion)
    server.push(ServerReply(chat_completion('{"label": "two", "flag": true}')))
    assert server.pending == 2
    client = make_client(base_url=server.base_url, transport=None)
    labels = [client.complete(REQUEST).parsed.label for _ in range(3)]  # type: ignore
    assert labels == ["one", "two", "xxx"] and server.pending == 0


def test_an_empty_script_fails_fast_and_says_so(open_server: Callable[..., FaultServer],
                                                make_client: Callable[..., Any]) -> None:
    server = open_server()
    with pytest.raises(TransportError, match="no scripted reply left") as caught:
        make_client(base_url=server.base_url, transport=None).complete(REQUEST)
    assert (caught.value.status, caught.value.attempts) == (410, 1)


def test_close_does_not_wait_for_a_hung_reply() -> None:
    server = FaultServer([ServerReply(chat_completion("late"), delay_s=30)]).start()
    url = server.base_url + "/chat/completions"
    outcome: list[object] = []
    caller = threading.Thread(target=lambda: outcome.append(_post(url)))
    caller.start()
    while not server.requests:
        time.sleep(0.01)
    started = time.monotonic()
    server.close()
    caller.join(timeout=5)
    assert time.monotonic() - started < 2 and not caller.is_alive()
    assert isinstance(outcome[0], httpx.HTTPError)  # dropped unanswered
    server.close()  # closing twice is harmless
    with pytest.raises(RuntimeError, match="not running"):
        server.base_url  # noqa: B018


def _post(url: str) -> object:
    try:
        return httpx.post(url, json={}, timeout=10)
    except httpx.HTTPError as error:
        return error
