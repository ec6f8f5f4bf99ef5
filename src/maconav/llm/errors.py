"""What can go wrong on a model call, one class per failure a caller treats differently.

Transport failures (:class:`TransportError`) are what is left after transport
retries; the rest are about the reply's content, which the agent layer may
answer with a re-ask (:class:`ReplyError` and its subclasses).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from maconav.llm.types import LLMUsage


class LLMError(RuntimeError):
    """Base of every model-call failure."""


class TransportError(LLMError):
    """The server could not be reached or kept failing (after retries), or said 4xx."""

    def __init__(self, message: str, status: int | None = None, attempts: int = 1) -> None:
        super().__init__(message)
        self.status = status
        self.attempts = attempts


class ReplyError(LLMError):
    """The server answered, but the answer is unusable; ``text`` is what it said and
    ``usage`` what it cost (an unusable reply is still paid for)."""

    def __init__(self, message: str, text: str = "", usage: LLMUsage | None = None) -> None:
        super().__init__(message)
        self.text = text
        self.usage = usage


class RefusalError(ReplyError):
    """The model refused (an OpenAI ``refusal`` field)."""


class TruncatedReplyError(ReplyError):
    """``finish_reason == "length"``: the reply was cut off at ``max_tokens``."""


class EmptyReplyError(ReplyError):
    """No content and no tool call."""


class InvalidReplyError(ReplyError):
    """Not JSON, or JSON that does not validate against the requested model."""


class BudgetExceededError(LLMError):
    """The run's spending cap would be exceeded; no further calls are made."""


class CassetteMissError(LLMError):
    """Replay mode found no recorded reply for a request."""
