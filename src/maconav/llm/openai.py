"""An :class:`~maconav.llm.backend.LLMBackend` for any OpenAI-compatible ``/v1`` server.

OpenAI itself, vLLM, llama.cpp / llama-cpp-python, Ollama and the like, over
httpx with tenacity retries. The transport retries only what a later attempt can
fix (timeouts, dropped connections, HTTP 408/409/429/5xx); what the reply says is
checked once and reported as a :class:`~maconav.llm.errors.ReplyError` for the
agent layer to answer (a re-ask, a fall-back).

The structured-output modes differ in where the schema goes:

======================  ===================================================================
``json_schema``         ``response_format`` json_schema, ``strict: true`` (OpenAI, vLLM)
``json_object_schema``  ``response_format`` json_object with a ``schema`` (llama-cpp-python)
``tools``               one forced function tool whose parameters are the schema
``prompt``              the schema as instructions in the system message
======================  ===================================================================

>>> client = OpenAICompatibleClient("http://localhost:8080/v1", "qwen2.5-vl", api_key="sk-x")
>>> client
OpenAICompatibleClient(base_url='http://localhost:8080/v1', model='qwen2.5-vl', \
structured_mode='json_schema')
"""

from __future__ import annotations

import email.utils
import json
import logging
import os
import random
import time
from collections.abc import Callable, Mapping
from datetime import datetime, timezone
from typing import Any, Literal, get_args

import httpx
import tenacity
from pydantic import BaseModel, ConfigDict, Field

from maconav.llm.errors import (
    EmptyReplyError,
    InvalidReplyError,
    RefusalError,
    ReplyError,
    TransportError,
    TruncatedReplyError,
)
from maconav.llm.images import data_uri
from maconav.llm.schema import schema_instructions, schema_name, strict_schema
from maconav.llm.testing import check_network, parse_reply
from maconav.llm.types import ChatReply, ChatRequest, LLMUsage, Message, TextPart

log = logging.getLogger(__name__)

StructuredMode = Literal["json_schema", "json_object_schema", "tools", "prompt"]
API_KEY_ENVS = ("MACONAV_API_KEY", "OPENAI_API_KEY")
#: Statuses a later attempt may get past: timeout, conflict, rate limit (and every 5xx).
RETRY_STATUSES = frozenset({408, 409, 429})
_REDACTED = "[redacted]"
_MAX_QUOTED = 2000  # characters of a bad body quoted in an error


class RetryPolicy(BaseModel):
    """When to try a request again, and how long to wait in between.

    A server's ``retry-after-ms`` / ``retry-after`` wait is honoured up to
    ``max_retry_after_s``; otherwise the n-th wait is ``backoff_initial_s * 2**(n-1)``,
    capped at ``backoff_max_s``, plus up to ``jitter_s`` of random noise. No retry
    starts once its wait would take the call past ``time_budget_s``; an attempt in
    flight is bounded by the client's ``timeout``.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    max_attempts: int = Field(default=4, ge=1)
    time_budget_s: float = Field(default=120.0, gt=0)
    max_retry_after_s: float = Field(default=30.0, ge=0)
    backoff_initial_s: float = Field(default=0.5, ge=0)
    backoff_max_s: float = Field(default=8.0, ge=0)
    jitter_s: float = Field(default=0.5, ge=0)


class _Retryable(Exception):
    """A failed attempt worth repeating; ``retry_after`` is the server's requested wait."""

    def __init__(self, message: str, status: int | None = None,
                 retry_after: float | None = None) -> None:
        super().__init__(message)
        self.status = status
        self.retry_after = retry_after


class OpenAICompatibleClient:
    """POSTs ``{base_url}/chat/completions`` and returns validated :class:`ChatReply`\\ s.

    ``api_key`` falls back to ``$MACONAV_API_KEY``, then ``$OPENAI_API_KEY``; with
    none, no ``Authorization`` header is sent (local servers). The key appears only
    in that header: not in ``repr``, logs, errors, or :attr:`ChatReply.raw` (which is
    scrubbed of it in case a server echoes it). ``timeout`` is the read timeout of
    one attempt. A request with more than ``max_images`` images raises ValueError
    rather than dropping some: which frames matter is the caller's decision.
    ``transport``, ``sleep`` and ``clock`` are for tests; with no ``transport`` each
    attempt first checks the network guard (:func:`maconav.llm.testing.network_allowed`).
    ``latency_s`` of a reply covers the whole call, retries and waits included.
    """

    def __init__(self, base_url: str, model: str, api_key: str | None = None, *,
                 structured_mode: StructuredMode = "json_schema", timeout: float = 60.0,
                 connect_timeout: float = 10.0, max_images: int | None = None,
                 retry: RetryPolicy | None = None,
                 transport: httpx.BaseTransport | None = None,
                 sleep: Callable[[float], None] = time.sleep,
                 clock: Callable[[], float] = time.monotonic) -> None:
        if structured_mode not in get_args(StructuredMode):
            raise ValueError(f"structured_mode must be one of {get_args(StructuredMode)}, "
                             f"not {structured_mode!r}")
        if max_images is not None and max_images < 0:
            raise ValueError("max_images must be >= 0 (or None for no limit)")
        self._base_url = base_url.rstrip("/")
        self._model = model
        self.structured_mode = structured_mode
        self.max_images = max_images
        self.retry = retry or RetryPolicy()
        self._key = api_key or next(
            (os.environ[name] for name in API_KEY_ENVS if os.environ.get(name)), None)
        self._guarded = transport is None
        self._sleep = sleep
        self._clock = clock
        self._http = httpx.Client(
            headers={"Authorization": f"Bearer {self._key}"} if self._key else {},
            timeout=httpx.Timeout(timeout, connect=min(connect_timeout, timeout)),
            transport=transport)

    @property
    def model(self) -> str:
        return self._model

    @property
    def url(self) -> str:
        return f"{self._base_url}/chat/completions"

    @property
    def base_url(self) -> str:
        return self._base_url

    def post(self, body: dict[str, Any]) -> tuple[int, Any, float]:
        """One raw POST of ``body`` to the chat endpoint, no retries and no checks of the
        reply: (status, JSON body or None, seconds). For measuring a server."""
        if self._guarded:
            check_network(self.url)
        started = self._clock()
        try:
            response = self._http.post(self.url, json={"model": self._model, **body})
        except httpx.HTTPError as error:
            raise TransportError(f"{type(error).__name__} from {self.url}: {error}") from error
        try:
            data = self._scrub(response.json())
        except ValueError:
            data = None
        return response.status_code, data, self._clock() - started

    def list_models(self) -> list[str]:
        """The model ids ``GET {base_url}/models`` lists (one attempt, no retries)."""
        url = f"{self._base_url}/models"
        if self._guarded:
            check_network(url)
        try:
            response = self._http.get(url)
        except httpx.HTTPError as error:
            raise TransportError(f"{type(error).__name__} from {url}: {error}") from error
        if not response.is_success:
            raise TransportError(f"HTTP {response.status_code} from {url}: "
                                 f"{self._server_message(response)}", status=response.status_code)
        try:
            data = response.json().get("data") or []
            return [str(m["id"]) for m in data if isinstance(m, dict) and "id" in m]
        except (ValueError, AttributeError) as error:
            raise TransportError(f"{url} did not answer a model list") from error

    def __repr__(self) -> str:
        return (f"{type(self).__name__}(base_url={self._base_url!r}, model={self._model!r}, "
                f"structured_mode={self.structured_mode!r})")

    def close(self) -> None:
        self._http.close()

    def __enter__(self) -> OpenAICompatibleClient:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def complete(self, request: ChatRequest) -> ChatReply:
        body = self._payload(request)
        start = self._clock()
        data, attempts = self._send(body, start)
        try:
            reply = self._reply(request, data, self._clock() - start)
        except ReplyError as error:
            if error.usage is None and isinstance(data, dict):
                error.usage = _usage(data.get("usage"))  # an unusable reply is paid for too
            raise
        return reply.model_copy(update={"attempts": attempts})

    # --- the request ------------------------------------------------------------------

    def _payload(self, request: ChatRequest) -> dict[str, Any]:
        images = sum(len(m.images()) for m in request.messages)
        if self.max_images is not None and images > self.max_images:
            raise ValueError(f"the request has {images} images but this client sends at most "
                             f"max_images={self.max_images}; choose which frames to send")
        messages = request.messages
        if request.output is not None and self.structured_mode == "prompt":
            messages = _with_system_text(messages, schema_instructions(request.output))
        decoding = request.decoding
        body: dict[str, Any] = {"model": self._model,
                                "messages": [_wire_message(m) for m in messages],
                                "temperature": decoding.temperature,
                                "max_tokens": decoding.max_tokens}
        if decoding.top_p is not None:
            body["top_p"] = decoding.top_p
        if decoding.seed is not None:
            body["seed"] = decoding.seed
        if request.output is not None:
            body.update(self._structure(request.output))
        return body

    def _structure(self, output: type[BaseModel]) -> dict[str, Any]:
        """The body fields that ask for ``output``'s schema in this client's mode."""
        name, schema = schema_name(output), strict_schema(output)
        if self.structured_mode == "json_schema":
            return {"response_format": {"type": "json_schema", "json_schema": {
                "name": name, "strict": True, "schema": schema}}}
        if self.structured_mode == "json_object_schema":
            return {"response_format": {"type": "json_object", "schema": schema}}
        if self.structured_mode == "tools":
            return {"tools": [{"type": "function", "function": {
                        "name": name, "description": f"Give the reply as a {name} object.",
                        "parameters": schema, "strict": True}}],
                    "tool_choice": {"type": "function", "function": {"name": name}}}
        return {}  # prompt mode: the schema is already in the system message

    # --- the transport ----------------------------------------------------------------

    def _send(self, body: dict[str, Any], start: float) -> tuple[Any, int]:
        """POST with retries; the reply's JSON, scrubbed of the key, and the attempts."""
        policy = self.retry

        def over_budget(state: tenacity.RetryCallState) -> bool:
            # upcoming_sleep is the wait just computed: tenacity >= 8.3 waits, then stops.
            return self._clock() - start + state.upcoming_sleep > policy.time_budget_s

        out_of_attempts = tenacity.stop_after_attempt(policy.max_attempts)

        def stop(state: tenacity.RetryCallState) -> bool:
            return out_of_attempts(state) or over_budget(state)

        retrying = tenacity.Retrying(
            retry=tenacity.retry_if_exception_type(_Retryable), wait=self._wait, stop=stop,
            sleep=self._sleep, before_sleep=_log_retry)
        try:
            for attempt in retrying:
                with attempt:
                    attempts = attempt.retry_state.attempt_number
                    data = self._post(body, attempts)
        except tenacity.RetryError as error:
            last = error.last_attempt
            cause = last.exception()
            assert isinstance(cause, _Retryable)  # nothing else is retried
            raise TransportError(f"{cause}; gave up after {last.attempt_number} attempt(s)",
                                 status=cause.status, attempts=last.attempt_number) from cause
        return data, attempts

    def _wait(self, state: tenacity.RetryCallState) -> float:
        policy = self.retry
        assert state.outcome is not None
        error = state.outcome.exception()
        if isinstance(error, _Retryable) and error.retry_after is not None:
            return min(error.retry_after, policy.max_retry_after_s)
        backoff = policy.backoff_initial_s * 2 ** (state.attempt_number - 1)
        # Jitter on top of the cap too, so that capped clients do not retry in lockstep.
        return min(backoff, policy.backoff_max_s) + random.uniform(0, policy.jitter_s)

    def _post(self, body: dict[str, Any], attempt: int) -> Any:
        if self._guarded:
            check_network(self.url)
        log.debug("POST %s (model %s, attempt %d)", self.url, self._model, attempt)
        try:
            response = self._http.post(self.url, json=body)
        except (httpx.TimeoutException, httpx.NetworkError, httpx.RemoteProtocolError) as error:
            raise _Retryable(f"{type(error).__name__} from {self.url}: {error}") from error
        except httpx.HTTPError as error:
            raise TransportError(f"{type(error).__name__} from {self.url}: {error}",
                                 attempts=attempt) from error
        status = response.status_code
        log.debug("HTTP %d from %s", status, self.url)
        if status in RETRY_STATUSES or status >= 500:
            raise _Retryable(f"HTTP {status} from {self.url}: {self._server_message(response)}",
                             status=status, retry_after=retry_after_s(response.headers))
        if not response.is_success:
            raise TransportError(f"HTTP {status} from {self.url}: "
                                 f"{self._server_message(response)}",
                                 status=status, attempts=attempt)
        try:
            return self._scrub(response.json())
        except ValueError as error:
            raise InvalidReplyError(f"HTTP {status} from {self.url} with a body that is not "
                                    "JSON", self._scrub(response.text[:_MAX_QUOTED])) from error

    def _server_message(self, response: httpx.Response) -> str:
        """The error message of an OpenAI error body, else the start of the body."""
        try:
            error = response.json().get("error")
        except (ValueError, AttributeError):
            error = None
        message = error.get("message") if isinstance(error, dict) else error
        return self._scrub(str(message) if message else response.text[:500])

    def _scrub(self, value: Any) -> Any:
        """``value`` (JSON-like) with every occurrence of the API key replaced."""
        if not self._key:
            return value
        if isinstance(value, str):
            return value.replace(self._key, _REDACTED)
        if isinstance(value, list):
            return [self._scrub(v) for v in value]
        if isinstance(value, dict):
            return {k: self._scrub(v) for k, v in value.items()}
        return value

    # --- the reply --------------------------------------------------------------------

    def _reply(self, request: ChatRequest, data: Any, latency: float) -> ChatReply:
        choices = data.get("choices") if isinstance(data, dict) else None
        choice = choices[0] if isinstance(choices, list) and choices else None
        if not isinstance(choice, dict):
            choice = {}
        message = choice.get("message")
        if not isinstance(message, dict):
            raise InvalidReplyError("the reply has no choices[0].message",
                                    json.dumps(data)[:_MAX_QUOTED])
        if message.get("refusal"):
            raise RefusalError(f"the model refused: {message['refusal']}", message["refusal"])
        text = _reply_text(message)
        finish_reason = choice.get("finish_reason")
        if finish_reason == "length":
            raise TruncatedReplyError(f"the reply was cut off at max_tokens="
                                      f"{request.decoding.max_tokens}", text)
        if not text.strip():
            raise EmptyReplyError("the reply has no content and no tool call", text)
        return ChatReply(parsed=parse_reply(request, text), text=text,
                         usage=_usage(data.get("usage")), latency_s=latency,
                         model=data.get("model") or self._model, finish_reason=finish_reason,
                         raw=data)


def retry_after_s(headers: Mapping[str, str], now: datetime | None = None) -> float | None:
    """The wait a response asks for: ``retry-after-ms``, else ``retry-after`` (seconds or
    an HTTP date); None if neither is there or parses.

    >>> retry_after_s({"retry-after-ms": "1500", "retry-after": "9"})
    1.5
    >>> retry_after_s({"retry-after": "Wed, 21 Oct 2015 07:28:30 GMT"},
    ...               now=datetime(2015, 10, 21, 7, 28, 0, tzinfo=timezone.utc))
    30.0
    """
    lowered = {k.lower(): v for k, v in headers.items()}
    milliseconds = _number(lowered.get("retry-after-ms"))
    if milliseconds is not None:
        return max(0.0, milliseconds / 1000)
    value = lowered.get("retry-after")
    if value is None:
        return None
    seconds = _number(value)
    if seconds is not None:
        return max(0.0, seconds)
    try:
        when = email.utils.parsedate_to_datetime(value)
    except (TypeError, ValueError):
        return None
    if when.tzinfo is None:
        when = when.replace(tzinfo=timezone.utc)
    return max(0.0, (when - (now or datetime.now(timezone.utc))).total_seconds())


def _number(value: str | None) -> float | None:
    try:
        return float(value) if value is not None else None
    except ValueError:
        return None


def _log_retry(state: tenacity.RetryCallState) -> None:
    error = state.outcome.exception() if state.outcome else None
    log.debug("attempt %d failed (%s); retrying in %.2f s", state.attempt_number, error,
              state.upcoming_sleep)


def _with_system_text(messages: list[Message], text: str) -> list[Message]:
    """``text`` appended to the first system message (one is added in front if none)."""
    for i, message in enumerate(messages):
        if message.role == "system":
            extended = message.model_copy(update={"content": [*message.content,
                                                              TextPart(text=text)]})
            return [*messages[:i], extended, *messages[i + 1:]]
    return [Message.system(text), *messages]


def _wire_message(message: Message) -> dict[str, Any]:
    if not message.images():
        return {"role": message.role, "content": message.text()}
    return {"role": message.role, "content": [
        {"type": "text", "text": part.text} if isinstance(part, TextPart)
        else {"type": "image_url", "image_url": {"url": data_uri(part)}}
        for part in message.content]}


def _reply_text(message: Mapping[str, Any]) -> str:
    """The tool call's arguments if there is one, else the content."""
    tool_calls = message.get("tool_calls") or []
    if tool_calls:
        arguments = tool_calls[0].get("function", {}).get("arguments", "")
        # Some servers (older Ollama) send the arguments as an object, not a string.
        return arguments if isinstance(arguments, str) else json.dumps(arguments)
    content = message.get("content")
    return content if isinstance(content, str) else ""


def _usage(usage: Any) -> LLMUsage:
    """Token counts; ``*_tokens_details`` flattened as ``prompt_cached_tokens`` and the like."""
    if not isinstance(usage, dict):
        return LLMUsage()
    prompt = int(usage.get("prompt_tokens") or 0)
    completion = int(usage.get("completion_tokens") or 0)
    details = {f"{kind}_{name}": value
               for kind in ("prompt", "completion")
               for name, value in (usage.get(f"{kind}_tokens_details") or {}).items()
               if isinstance(value, int) and not isinstance(value, bool)}
    return LLMUsage(prompt_tokens=prompt, completion_tokens=completion,
                    total_tokens=int(usage.get("total_tokens") or prompt + completion),
                    details=details)


__all__ = ["API_KEY_ENVS", "OpenAICompatibleClient", "RETRY_STATUSES", "RetryPolicy",
           "StructuredMode", "retry_after_s"]
