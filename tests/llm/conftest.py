"""Fixtures for the LLM transport tests: a fake clock, a scripted httpx transport, a client."""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

import httpx
import pytest

from maconav.llm.openai import OpenAICompatibleClient, RetryPolicy
from maconav.llm.testing import FakeClock

#: The key of every test client; tests assert that it never leaks.
API_KEY = "sk-test-0123456789-SECRET"


class Wire:
    """An ``httpx.MockTransport`` that answers from a script and keeps what it was sent.

    A script item is an ``httpx.Response``, or an httpx exception class to raise.
    """

    def __init__(self) -> None:
        self.script: list[httpx.Response | type[httpx.HTTPError]] = []
        self.requests: list[httpx.Request] = []
        self.transport = httpx.MockTransport(self._handle)

    def push(self, *items: httpx.Response | type[httpx.HTTPError]) -> None:
        self.script.extend(items)

    def bodies(self) -> list[dict[str, Any]]:
        return [json.loads(r.content) for r in self.requests]

    def _handle(self, request: httpx.Request) -> httpx.Response:
        self.requests.append(request)
        item = self.script.pop(0)
        if isinstance(item, type):
            raise item("scripted failure", request=request)  # type: ignore[call-arg]
        return item


@pytest.fixture
def clock() -> FakeClock:
    return FakeClock()


@pytest.fixture
def wire() -> Wire:
    return Wire()


@pytest.fixture
def api_key() -> str:
    """The key of :func:`make_client`'s clients."""
    return API_KEY


@pytest.fixture
def make_client(clock: FakeClock, wire: Wire) -> Callable[..., OpenAICompatibleClient]:
    """Clients on the test's :class:`Wire` (``transport=None``: real HTTP), with the fake
    clock and no jitter; keyword options override."""

    def make(**options: Any) -> OpenAICompatibleClient:
        options.setdefault("retry", RetryPolicy(jitter_s=0.0))
        options.setdefault("transport", wire.transport)
        return OpenAICompatibleClient(
            options.pop("base_url", "http://llm.test/v1"), options.pop("model", "test-model"),
            api_key=options.pop("api_key", API_KEY), sleep=clock.sleep, clock=clock, **options)

    return make
