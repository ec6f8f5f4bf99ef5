"""The extension point: anything that turns a :class:`ChatRequest` into a :class:`ChatReply`.

A backend validates the reply against ``request.output`` itself and raises a
:class:`~maconav.llm.errors.LLMError` subclass when it cannot; agents decide
what to do about that (re-ask, fall back).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from maconav.llm.types import ChatReply, ChatRequest


@runtime_checkable
class LLMBackend(Protocol):
    """One model behind one endpoint (or a fake of it)."""

    @property
    def model(self) -> str:
        """The model name replies are attributed to."""
        ...

    def complete(self, request: ChatRequest) -> ChatReply: ...
