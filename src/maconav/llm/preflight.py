"""Check a model server before a run: reachable, serving the model, honouring the mode.

:func:`check_server` takes seconds: it parses the URL, lists ``GET /models`` (one
attempt, a short connect timeout), checks that the model is among them (when the
server lists any), and sends one tiny request in the structured-output mode the run
will use. Any failure is a :class:`~maconav.llm.errors.ServerCheckError` with a
one-line message that names the server (without credentials) and the problem.

>>> check_server("not-a-url", "m", "json_schema")
Traceback (most recent call last):
...
maconav.llm.errors.ServerCheckError: --llm 'not-a-url' is not an http(s) URL such as \
http://127.0.0.1:8000/v1 (or 'mirror')
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal
from urllib.parse import urlsplit, urlunsplit

from pydantic import BaseModel, ConfigDict

from maconav.llm.errors import ReplyError, ServerCheckError, TransportError
from maconav.llm.openai import OpenAICompatibleClient, RetryPolicy, StructuredMode
from maconav.llm.types import ChatReply, ChatRequest, Decoding, Message

#: Seconds to wait for a TCP connection while checking: a live local server answers at once.
CONNECT_TIMEOUT_S = 3.0


class Probe(BaseModel):
    """The tiny answer every structured mode must produce."""

    model_config = ConfigDict(extra="forbid")

    answer: Literal["yes", "no"]


PROBE = [Message.system('You answer questions about numbers with {"answer": "yes"} or '
                        '{"answer": "no"}.'),
         Message.user("Is 7 greater than 3?")]


@dataclass(frozen=True)
class ServerCheck:
    """What the check found: the served model ids and the probe's reply."""

    base_url: str
    model: str
    mode: StructuredMode
    models: list[str]
    reply: ChatReply


def public_url(url: str) -> str:
    """``url`` without user info, query or fragment (they may hold secrets).

    >>> public_url("https://user:sk-1@api.example.com/v1?key=sk-2")
    'https://api.example.com/v1'
    """
    parts = urlsplit(url)
    host = parts.hostname or ""
    if parts.port is not None:
        host += f":{parts.port}"
    return urlunsplit((parts.scheme, host, parts.path, "", ""))


def check_url(url: str) -> None:
    """A ServerCheckError unless ``url`` is an http(s) URL with a host."""
    try:
        parts = urlsplit(url)
        parts.port  # noqa: B018 (a bad port raises here)
    except ValueError as error:
        raise ServerCheckError(f"--llm {url!r} is not a URL: {error}") from None
    if parts.scheme not in ("http", "https") or not parts.hostname:
        raise ServerCheckError(f"--llm {url!r} is not an http(s) URL such as "
                               "http://127.0.0.1:8000/v1 (or 'mirror')")


def probe_client(base_url: str, model: str, mode: StructuredMode, api_key: str | None = None,
                 timeout: float = 60.0) -> OpenAICompatibleClient:
    """A client for checks: one attempt per request, a short connect timeout."""
    return OpenAICompatibleClient(base_url, model, api_key, structured_mode=mode,
                                  timeout=timeout, connect_timeout=CONNECT_TIMEOUT_S,
                                  retry=RetryPolicy(max_attempts=1))


def check_server(base_url: str, model: str, mode: StructuredMode, api_key: str | None = None,
                 timeout: float = 60.0, client: OpenAICompatibleClient | None = None
                 ) -> ServerCheck:
    """Reachable, serving ``model``, answering ``mode``; else ServerCheckError."""
    check_url(base_url)
    where = public_url(base_url)
    own = client is None
    client = client or probe_client(base_url, model, mode, api_key, timeout)
    try:
        models = _models(client, where)
        if models and model not in models:
            raise ServerCheckError(f"the LLM server at {where} does not serve model {model!r}; "
                                   f"it serves: {', '.join(models[:10])} (use --model)")
        reply = probe(client, where, mode)
    finally:
        if own:
            client.close()
    return ServerCheck(base_url=where, model=model, mode=mode, models=models, reply=reply)


def _models(client: OpenAICompatibleClient, where: str) -> list[str]:
    try:
        return client.list_models()
    except TransportError as error:
        if error.status is None:
            raise ServerCheckError(f"cannot reach the LLM server at {where}: "
                                   f"{_cause(error)}") from None
        if error.status in (401, 403):
            raise ServerCheckError(f"the LLM server at {where} refused the request (HTTP "
                                   f"{error.status}): set MACONAV_API_KEY") from None
        hint = ": is it the /v1 root?" if error.status == 404 else ""
        raise ServerCheckError(f"the LLM server at {where} answered HTTP {error.status} for "
                               f"/models{hint}") from None


def probe(client: OpenAICompatibleClient, where: str, mode: StructuredMode,
          max_tokens: int = 32) -> ChatReply:
    """One tiny structured request; a ServerCheckError when ``mode`` does not work."""
    request = ChatRequest(messages=PROBE, output=Probe, role="check",
                          decoding=Decoding(temperature=0.0, max_tokens=max_tokens))
    hint = ("; llama-cpp-python's server needs --structured-mode json_object_schema, "
            "a server without structured output --structured-mode prompt")
    try:
        return client.complete(request)
    except TransportError as error:
        if error.status is None:
            raise ServerCheckError(f"the LLM server at {where} did not answer a request: "
                                   f"{_cause(error)}") from None
        raise ServerCheckError(f"the LLM server at {where} rejected a request in structured "
                               f"mode {mode} (HTTP {error.status}){hint}") from None
    except ReplyError as error:
        raise ServerCheckError(f"the LLM server at {where} did not honour structured mode "
                               f"{mode} ({type(error).__name__}: {str(error)[:120]}){hint}"
                               ) from None


def _cause(error: TransportError) -> str:
    """The first clause of a transport error, without the retry bookkeeping."""
    text = str(error).split("; gave up after")[0]
    return text.splitlines()[0][:160] if text else type(error).__name__
