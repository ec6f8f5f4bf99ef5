"""Backends for tests: no model, no network, full control over what the "model" says.

>>> from pydantic import BaseModel
>>> from maconav.llm.types import ChatRequest, Message
>>> class Answer(BaseModel):
...     ok: bool
>>> backend = ScriptedBackend(['{"ok": true}'])
>>> backend.complete(ChatRequest(messages=[Message.user("?")], output=Answer)).parsed
Answer(ok=True)
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

from pydantic import BaseModel, ValidationError

from maconav.llm.errors import InvalidReplyError
from maconav.llm.types import ChatReply, ChatRequest, LLMUsage

Script = str | BaseModel | Exception


def parse_reply(request: ChatRequest, text: str) -> BaseModel | None:
    """Validate ``text`` against ``request.output`` the way every backend must."""
    if request.output is None:
        return None
    try:
        return request.output.model_validate_json(text)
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


__all__ = ["FunctionBackend", "ScriptedBackend", "parse_reply"]
