"""Backends, a network guard and a fault-injecting server, for tests.

* :class:`ScriptedBackend`, :class:`FunctionBackend`, :class:`MinimalBackend` — no
  model, no network, full control over what the "model" says.
* :class:`CountingBackend` — counts another backend's calls per agent role.
* :class:`FakeClock` — a clock and a sleep for a client, so retry waits take no time.
* :func:`guard_network` / :func:`network_allowed` / :func:`allow_network` — once a test
  suite switches the guard on, real HTTP is refused unless a test asks for it (or
  ``MACONAV_ALLOW_NETWORK=1``).
* :class:`FaultServer` — an OpenAI-compatible HTTP server on 127.0.0.1 that answers
  from a script of :class:`ServerReply`\\ s: errors, delays, broken bodies; with
  ``default=ungrounded_completion``, schema-valid answers that ignore the situation.

>>> from pydantic import BaseModel
>>> from maconav.llm.types import ChatRequest, Message
>>> class Answer(BaseModel):
...     ok: bool
>>> backend = ScriptedBackend(['{"ok": true}'])
>>> backend.complete(ChatRequest(messages=[Message.user("?")], output=Answer)).parsed
Answer(ok=True)
>>> MinimalBackend().complete(ChatRequest(messages=[Message.user("?")], output=Answer)).parsed
Answer(ok=False)
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import threading
from collections import Counter, deque
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

from pydantic import BaseModel, ValidationError

from maconav.llm.backend import LLMBackend
from maconav.llm.errors import InvalidReplyError
from maconav.llm.schema import example_strings, resolve_ref, restore_defaults, strict_schema
from maconav.llm.types import ChatReply, ChatRequest, LLMUsage

Script = str | BaseModel | Exception

# A fenced block anywhere in the reply: what prompt-mode models wrap their JSON in.
_FENCE = re.compile(r"```(?:json)?\s*(.*?)\s*```", re.DOTALL)


def parse_reply(request: ChatRequest, text: str) -> BaseModel | None:
    """Validate ``text`` against ``request.output`` the way every backend must.

    A JSON object inside a ```json fence is accepted (prompt-mode models write
    that; strict modes never do, so accepting it everywhere keeps a cassette replay
    parsing exactly as the recording did). Nulls that a strict schema allowed for
    defaulted fields are dropped first, so the defaults apply.
    """
    if request.output is None:
        return None
    body = text
    if not text.lstrip().startswith(("{", "[")) and (fence := _FENCE.search(text)):
        body = fence.group(1)
    try:
        data = json.loads(body)
    except json.JSONDecodeError as error:
        raise InvalidReplyError(f"reply is not JSON: {error}", text) from error
    restored = restore_defaults(request.output, data)
    try:
        return request.output.model_validate_json(
            body if restored == data else json.dumps(restored))
    except ValidationError as error:
        raise InvalidReplyError(f"reply does not match {request.output.__name__}: "
                                f"{error.errors(include_url=False)}", text) from error


def _reply(request: ChatRequest, item: Script, model: str) -> ChatReply:
    if isinstance(item, Exception):
        raise item
    text = item.model_dump_json() if isinstance(item, BaseModel) else item
    prompt = sum(len(m.text().split()) for m in request.messages)
    return ChatReply(parsed=parse_reply(request, text), text=text, model=model,
                     finish_reason="stop",
                     usage=LLMUsage(prompt_tokens=prompt, completion_tokens=len(text.split()),
                                    total_tokens=prompt + len(text.split())))


class ScriptedBackend:
    """Replies from a list, in order: JSON text, a model instance, or an exception to raise."""

    def __init__(self, replies: Iterable[Script], model: str = "scripted") -> None:
        self._replies = list(replies)
        self.model = model
        self.requests: list[ChatRequest] = []

    def complete(self, request: ChatRequest) -> ChatReply:
        self.requests.append(request)
        if not self._replies:
            raise AssertionError(f"script exhausted after {len(self.requests) - 1} replies")
        return _reply(request, self._replies.pop(0), self.model)


class FunctionBackend:
    """Replies computed by a Python function of the request."""

    def __init__(self, function: Callable[[ChatRequest], Script], model: str = "function") -> None:
        self.function = function
        self.model = model
        self.requests: list[ChatRequest] = []

    def complete(self, request: ChatRequest) -> ChatReply:
        self.requests.append(request)
        return _reply(request, self.function(request), self.model)


class MinimalBackend:
    """Replies with the smallest valid instance of ``request.output`` (free text: ``""``).

    The value comes from the strict schema (see :func:`minimal_value`), so optional
    fields arrive as null exactly as a strict-mode server would send them.
    """

    def __init__(self, model: str = "minimal") -> None:
        self.model = model
        self.requests: list[ChatRequest] = []

    def complete(self, request: ChatRequest) -> ChatReply:
        self.requests.append(request)
        if request.output is None:
            return _reply(request, "", self.model)
        return _reply(request, json.dumps(minimal_value(strict_schema(request.output))),
                      self.model)


def minimal_value(schema: Mapping[str, Any], root: Mapping[str, Any] | None = None) -> Any:
    """The least value a JSON schema accepts: null where allowed, the first enum member,
    False, 0 (or the bound), the shortest string, the shortest list, every property.

    ``pattern`` and ``format`` are not solved for; validation reports them.

    >>> minimal_value({"type": "object", "properties": {
    ...     "n": {"type": "integer", "minimum": 2}, "s": {"type": "string", "minLength": 3},
    ...     "e": {"enum": ["b", "a"]}, "o": {"type": ["array", "null"]}}})
    {'n': 2, 's': 'xxx', 'e': 'b', 'o': None}
    """
    root = schema if root is None else root
    if "$ref" in schema:
        return minimal_value(resolve_ref(root, schema["$ref"]), root)
    if "const" in schema:
        return schema["const"]
    if "enum" in schema:
        return schema["enum"][0]
    branches = schema.get("anyOf", schema.get("oneOf"))
    if branches:
        if any(branch.get("type") == "null" for branch in branches):
            return None
        return minimal_value(branches[0], root)
    kind = schema.get("type")
    if isinstance(kind, list):
        kind = "null" if "null" in kind else kind[0]
    if kind in (None, "null"):
        return None
    if kind == "boolean":
        return False
    if kind in ("integer", "number"):
        return _minimal_number(schema, kind == "integer")
    if kind == "string":
        return "x" * schema.get("minLength", 0)
    if kind == "array":
        if "prefixItems" in schema:
            return [minimal_value(item, root) for item in schema["prefixItems"]]
        return [minimal_value(schema.get("items", {}), root)] * schema.get("minItems", 0)
    if kind == "object":
        return {name: minimal_value(sub, root)
                for name, sub in schema.get("properties", {}).items()}
    raise ValueError(f"no minimal value for a schema of type {kind!r}")


def _minimal_number(schema: Mapping[str, Any], integer: bool) -> float:
    """The lower bound (an exclusive one stepped past), else 0; then pulled under the upper."""
    value = schema.get("minimum")
    if value is None:
        low = schema.get("exclusiveMinimum")
        value = 0 if low is None else math.floor(low) + 1
    value = min(value, schema.get("maximum", value))
    high = schema.get("exclusiveMaximum")
    if high is not None and value >= high:
        # Squeezed between exclusive bounds: the integer just below, or the midpoint.
        value = (math.ceil(high) - 1 if integer
                 else (high + schema.get("exclusiveMinimum", high - 1)) / 2)
    return value


class CountingBackend:
    """Delegates to ``inner`` and counts the calls per ``request.role`` (failed ones too)."""

    def __init__(self, inner: LLMBackend) -> None:
        self.inner = inner
        self.counts: Counter[str] = Counter()

    @property
    def model(self) -> str:
        return self.inner.model

    def complete(self, request: ChatRequest) -> ChatReply:
        self.counts[request.role] += 1
        return self.inner.complete(request)


class FakeClock:
    """Time that passes only when slept: give a client ``sleep=clock.sleep, clock=clock``
    and its retry waits take no time, and are kept in ``slept``.

    >>> clock = FakeClock()
    >>> clock.sleep(1.5)
    >>> clock(), clock.slept
    (1.5, [1.5])
    """

    def __init__(self) -> None:
        self.now = 0.0
        self.slept: list[float] = []

    def __call__(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        self.slept.append(seconds)
        self.now += seconds


# --- the network guard ----------------------------------------------------------------

ALLOW_NETWORK_ENV = "MACONAV_ALLOW_NETWORK"
#: the switch itself: "1" turns the guard on (inherited by worker processes)
GUARD_NETWORK_ENV = "MACONAV_GUARD_NETWORK"
_allowances = 0
_allowances_lock = threading.Lock()


class NetworkDisabledError(RuntimeError):
    """A real request was attempted while the guard refuses the network.

    Deliberately not an :class:`~maconav.llm.errors.LLMError`: agents fall back to
    rule-based behaviour on those, and a test must fail loudly instead.
    """


def guard_network() -> None:
    """Switch the guard on for this process and the processes it starts: from now on a
    client refuses real requests unless :func:`allow_network` or
    ``MACONAV_ALLOW_NETWORK=1`` lifts it. A test suite calls this once (maconav's own
    ``tests/conftest.py`` does); ``MACONAV_GUARD_NETWORK=1`` in the environment is the
    same switch."""
    os.environ[GUARD_NETWORK_ENV] = "1"


def network_allowed() -> bool:
    """May a client make a real request? Yes, unless the guard is switched on
    (:func:`guard_network`) and neither a test nor the env lifts it."""
    if os.environ.get(ALLOW_NETWORK_ENV) == "1" or _allowances > 0:
        return True
    return os.environ.get(GUARD_NETWORK_ENV) != "1"


@contextlib.contextmanager
def allow_network() -> Iterator[None]:
    """Lift the guard inside the block (process-wide; also usable as a decorator)."""
    global _allowances
    with _allowances_lock:
        _allowances += 1
    try:
        yield
    finally:
        with _allowances_lock:
            _allowances -= 1


def check_network(url: str) -> None:
    """Raise :class:`NetworkDisabledError` unless :func:`network_allowed`."""
    if not network_allowed():
        raise NetworkDisabledError(
            f"refused a real request to {url}: the maconav.llm.testing network guard is on "
            f"({GUARD_NETWORK_ENV}=1, a test suite's switch). Set {ALLOW_NETWORK_ENV}=1, "
            "wrap the call in maconav.llm.testing.allow_network(), or give the client an "
            "httpx transport.")


# --- the fault server -----------------------------------------------------------------

def chat_completion(content: str | None = "", *, finish_reason: str = "stop",
                    refusal: str | None = None, tool_arguments: str | None = None,
                    model: str = "fault-server",
                    usage: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The JSON body of an OpenAI chat completion (for :class:`ServerReply` or a mock)."""
    message: dict[str, Any] = {"role": "assistant", "content": content, "refusal": refusal}
    if tool_arguments is not None:
        message["tool_calls"] = [{"id": "call_0", "type": "function",
                                  "function": {"name": "reply", "arguments": tool_arguments}}]
    return {"id": "chatcmpl-fault", "object": "chat.completion", "created": 0, "model": model,
            "choices": [{"index": 0, "message": message, "finish_reason": finish_reason}],
            "usage": dict(usage or {"prompt_tokens": 1, "completion_tokens": 1,
                                    "total_tokens": 2})}


def error_body(message: str, kind: str = "server_error") -> dict[str, Any]:
    """The JSON body of an OpenAI error response."""
    return {"error": {"message": message, "type": kind, "code": None}}


@dataclass(frozen=True)
class ServerReply:
    """One scripted response: a JSON ``body`` (a mapping) or raw bytes, sent after ``delay_s``.

    A delay longer than the client's read timeout makes it give up; the late answer
    then goes nowhere.
    """

    body: Mapping[str, Any] | bytes = field(default_factory=dict)
    status: int = 200
    headers: Mapping[str, str] = field(default_factory=dict)
    delay_s: float = 0.0


@dataclass(frozen=True)
class ReceivedRequest:
    """What the server was sent; header names are lower-cased."""

    method: str
    path: str
    headers: dict[str, str]
    body: bytes

    def json(self) -> Any:
        return json.loads(self.body)


def minimal_completion(request: ReceivedRequest) -> ServerReply:
    """A :class:`FaultServer` ``default``: the minimal valid reply to the request's schema.

    Reads the schema from ``response_format`` or the forced tool; a request without
    one (free text, or ``prompt`` mode) gets the content ``"ok"``.
    """
    body = request.json()
    if body.get("tools"):
        arguments = minimal_value(body["tools"][0]["function"]["parameters"])
        return ServerReply(chat_completion(None, tool_arguments=json.dumps(arguments)))
    response_format = body.get("response_format") or {}
    schema = response_format.get("json_schema", {}).get("schema") or response_format.get("schema")
    return ServerReply(chat_completion(json.dumps(minimal_value(schema)) if schema else "ok"))


def ungrounded_value(schema: Mapping[str, Any], example: Mapping[str, str] | None = None,
                     root: Mapping[str, Any] | None = None, name: str = "") -> Any:
    """A valid value that ignores the situation: the first enum member, False, the lower
    bound, one item in every list that may hold one, every nullable field filled in, and
    each free string copied from ``example`` (the prompt's example reply, field by field,
    see :func:`~maconav.llm.schema.example_strings`), else "ok".

    >>> ungrounded_value({"type": "object", "properties": {
    ...     "reason": {"type": "string"}, "vertex": {"enum": [4, 9]},
    ...     "ids": {"type": "array", "items": {"enum": [3, 1]}, "maxItems": 2}}},
    ...     {"reason": "v12 is close"})
    {'reason': 'v12 is close', 'vertex': 4, 'ids': [3]}
    """
    root = schema if root is None else root
    example = example or {}
    if "$ref" in schema:
        return ungrounded_value(resolve_ref(root, schema["$ref"]), example, root, name)
    branches = schema.get("anyOf", schema.get("oneOf"))
    if branches:
        filled = [b for b in branches if b.get("type") != "null"] or branches
        return ungrounded_value(filled[0], example, root, name)
    kind = schema.get("type")
    if isinstance(kind, list):
        kind = next((k for k in kind if k != "null"), "null")
    if kind == "string" and "enum" not in schema and "const" not in schema:
        text = example.get(name, "ok")
        return text[:schema.get("maxLength", len(text))]
    if kind == "array":
        count = max(min(1, schema.get("maxItems", 1)), schema.get("minItems", 0))
        return [ungrounded_value(schema.get("items", {}), example, root, name)
                for _ in range(count)]
    if kind == "object":
        return {key: ungrounded_value(sub, example, root, key)
                for key, sub in schema.get("properties", {}).items()}
    return minimal_value(schema, root)


def ungrounded_completion(request: ReceivedRequest) -> ServerReply:
    """A :class:`FaultServer` ``default``: schema-valid but ungrounded replies
    (:func:`ungrounded_value`, with the example reply of the request's system prompt),
    the answers of a model that reads the schema and the example but not the situation."""
    body = request.json()
    system = next((m.get("content") for m in body.get("messages", [])
                   if m.get("role") == "system"), "")
    example = example_strings(system if isinstance(system, str) else "")
    if body.get("tools"):
        arguments = ungrounded_value(body["tools"][0]["function"]["parameters"], example)
        return ServerReply(chat_completion(None, tool_arguments=json.dumps(arguments)))
    response_format = body.get("response_format") or {}
    schema = response_format.get("json_schema", {}).get("schema") or response_format.get("schema")
    return ServerReply(chat_completion(json.dumps(ungrounded_value(schema, example))
                                       if schema else "ok"))


class FaultServer:
    """An OpenAI-compatible server on 127.0.0.1 (a free port) that answers from a script.

    Each request takes the next :class:`ServerReply` pushed (in arrival order); when
    the script is empty it asks ``default`` (e.g. :func:`minimal_completion`, to run
    whole episodes with a few faults pushed first), else answers 410 with an error
    naming the empty script. Every request is kept in ``requests``, except ``GET
    /v1/models``, which lists ``models`` (none by default: a server that does not say).
    Clients without an injected transport need the network guard lifted
    (:func:`allow_network`).

    >>> import httpx
    >>> with FaultServer([ServerReply(chat_completion("hi"))]) as server:
    ...     reply = httpx.post(server.base_url + "/chat/completions", json={"model": "m"})
    ...     reply.json()["choices"][0]["message"]["content"], server.requests[0].json()
    ('hi', {'model': 'm'})
    """

    def __init__(self, replies: Iterable[ServerReply] = (), *,
                 default: Callable[[ReceivedRequest], ServerReply] | None = None,
                 models: Iterable[str] = ()) -> None:
        self._script: deque[ServerReply] = deque(replies)
        self._default = default
        self.models = list(models)
        self._lock = threading.Lock()
        self._stopping = threading.Event()
        self._httpd: _HTTPServer | None = None
        self._thread: threading.Thread | None = None
        self.requests: list[ReceivedRequest] = []

    def push(self, *replies: ServerReply) -> None:
        """Append replies to the script."""
        with self._lock:
            self._script.extend(replies)

    @property
    def pending(self) -> int:
        """Scripted replies not yet sent."""
        with self._lock:
            return len(self._script)

    @property
    def base_url(self) -> str:
        """The ``/v1`` root to give a client."""
        if self._httpd is None:
            raise RuntimeError("FaultServer is not running (use it as a context manager)")
        return f"http://127.0.0.1:{self._httpd.server_address[1]}/v1"

    def start(self) -> FaultServer:
        self._stopping.clear()
        self._httpd = _HTTPServer(self)
        # A short poll interval: shutdown() waits for the serving loop's next poll.
        self._thread = threading.Thread(target=self._httpd.serve_forever, name="FaultServer",
                                        kwargs={"poll_interval": 0.02}, daemon=True)
        self._thread.start()
        return self

    def close(self) -> None:
        """Stop serving; requests still waiting out a delay are dropped unanswered."""
        if self._httpd is None:
            return
        self._stopping.set()
        self._httpd.shutdown()
        self._httpd.server_close()
        if self._thread is not None:
            self._thread.join()
        self._httpd = self._thread = None

    def __enter__(self) -> FaultServer:
        return self.start()

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def _answer(self, request: ReceivedRequest) -> ServerReply:
        with self._lock:
            self.requests.append(request)
            if self._script:
                return self._script.popleft()
        if self._default is not None:
            return self._default(request)
        return ServerReply(error_body(f"FaultServer: no scripted reply left for request "
                                      f"{len(self.requests)}", "script_exhausted"), status=410)


class _HTTPServer(ThreadingHTTPServer):
    daemon_threads = True

    def __init__(self, fault: FaultServer) -> None:
        self.fault = fault
        super().__init__(("127.0.0.1", 0), _Handler)


class _Handler(BaseHTTPRequestHandler):
    server: _HTTPServer

    def do_POST(self) -> None:
        fault = self.server.fault
        body = self.rfile.read(int(self.headers.get("Content-Length") or 0))
        reply = fault._answer(ReceivedRequest(
            self.command, self.path, {k.lower(): v for k, v in self.headers.items()}, body))
        if reply.delay_s and fault._stopping.wait(reply.delay_s):
            return
        payload = reply.body if isinstance(reply.body, bytes) else json.dumps(reply.body).encode()
        headers = {"Content-Type": "application/json", **reply.headers,
                   "Content-Length": str(len(payload))}
        try:
            self.send_response(reply.status)
            for name, value in headers.items():
                self.send_header(name, value)
            self.end_headers()
            self.wfile.write(payload)
        except (BrokenPipeError, ConnectionResetError):
            pass  # the client stopped waiting (a read timeout): nothing to answer

    def do_GET(self) -> None:
        if self.path.rstrip("/").endswith("/models"):
            body = json.dumps({"object": "list", "data": [
                {"id": m, "object": "model"} for m in self.server.fault.models]}).encode()
            self.send_response(200)
            self.send_header("Content-Type", "application/json")
            self.send_header("Content-Length", str(len(body)))
            self.end_headers()
            self.wfile.write(body)
            return
        self.do_POST()

    def log_message(self, format: str, *args: Any) -> None:
        """Silent: the test output should show the test, not an access log."""


__all__ = ["ALLOW_NETWORK_ENV", "CountingBackend", "FakeClock", "FaultServer", "FunctionBackend",
           "MinimalBackend", "NetworkDisabledError", "ReceivedRequest", "ScriptedBackend",
           "ServerReply", "allow_network", "chat_completion", "check_network", "error_body",
           "minimal_completion", "minimal_value", "network_allowed",
           "parse_reply", "ungrounded_completion", "ungrounded_value"]
