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


class LLMRunError(LLMError):
    """The run cannot go on with its models: it stops the whole run, not one episode.

    Raised before the first episode when a configured server fails its check
    (:class:`ServerCheckError`), and during a run when a role's server failed too many
    times in a row (:class:`ServerDownError`). Its message is one line for the user.
    """


class ServerCheckError(LLMRunError):
    """A configured server is unreachable, the URL is not one, the model is not served, or
    the structured-output mode is not honoured."""


class ServerDownError(LLMRunError):
    """A role's server failed ``limit`` consecutive calls after their transport retries."""

    def __init__(self, role: str, failures: int, last: str) -> None:
        super().__init__(f"the {role} server failed {failures} calls in a row ({last}); "
                         "stopping the run (--on-llm-failure fallback continues on the "
                         "rule-based agents)")
        self.role = role
        self.failures = failures
