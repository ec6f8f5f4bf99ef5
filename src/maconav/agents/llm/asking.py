"""Semantic re-asks: send a request, check the answer, ask again with the error, fall back.

Transport retries are the backend's business. This layer handles what arrives
but cannot be used: a reply that is not valid JSON for the schema
(:class:`~maconav.llm.errors.InvalidReplyError`), a refusal, a truncated or
empty reply, or an *impossible answer* that an agent's check rejects (it
returns the error as a string). The model's reply and the error go back into
the conversation and the model is asked again, up to ``max_reasks`` times;
then :meth:`Asker.ask` returns None and the agent answers with its rule-based
fallback. A transport failure or an exhausted budget falls back at once: an
episode completes whatever the server does.

A model whose answers keep failing costs calls for nothing: with ``bench_after`` set
(the LLM agents set :data:`BENCH_AFTER`; the LLM baselines do not), after that many
fall-backs in a row on unusable or ungrounded answers the role is benched, booked as
``guarded``: its next ``bench_for`` asks are answered by the rules without a call
(``fallback`` records with ``failure="benched"``), then the model is tried again; each
benching of the episode lasts twice as long as the one before.

Every attempt is a :class:`~maconav.llm.accounting.CallRecord`: ``reask``
(rejected, asked again), ``ok`` (accepted) or ``error`` (rejected, nothing
left to try), and a fall-back adds one ``fallback`` record saying why.

>>> from pydantic import BaseModel
>>> from maconav.llm.accounting import CallLedger
>>> from maconav.llm.testing import ScriptedBackend
>>> class Count(BaseModel):
...     n: int
>>> ledger = CallLedger()
>>> asker = Asker(ScriptedBackend(['{"n": "many"}', '{"n": 7}', '{"n": 3}']), ledger, "planner")
>>> asker.ask([Message.user("How many?")], Count,
...           check=lambda a: None if a.n < 5 else f"{a.n} is too many")
Count(n=3)
>>> [r.status for r in ledger.records]
['reask', 'reask', 'ok']
"""

from __future__ import annotations

import re
import time
from collections.abc import Callable, Sequence
from typing import TypeVar

from pydantic import BaseModel

from maconav.llm.accounting import CallLedger, CallRecord, CallStatus
from maconav.llm.backend import LLMBackend
from maconav.llm.errors import BudgetExceededError, ReplyError, TransportError, TruncatedReplyError
from maconav.llm.types import ChatReply, ChatRequest, Decoding, LLMUsage, Message
from maconav.types import CallFailure

T = TypeVar("T", bound=BaseModel)
#: An agent's check of a parsed answer: an error message when it is impossible, else None.
Check = Callable[[T], str | None]

#: How much of an error goes into the ledger and back to the model.
_ERROR_CHARS = 400
#: Fall-backs in a row on unusable or ungrounded answers that bench an LLM agent's role.
BENCH_AFTER = 4
#: How much of an unusable reply is shown back to the model (a runaway one can be long).
_SAID_CHARS = 1000
#: Secrets must never reach the ledger, even when a server echoes a header back.
_SECRET = re.compile(r"(sk-[A-Za-z0-9_\-]{8,}|Bearer\s+\S+|api[_-]?key\W*\S+)", re.IGNORECASE)


def redact(text: str) -> str:
    """``text`` without anything that looks like a key, cut to a readable length.

    >>> redact("401 for key sk-abcdefghijkl")
    '401 for key [redacted]'
    """
    return _SECRET.sub("[redacted]", text)[:_ERROR_CHARS]


class Asker:
    """Asks one backend on behalf of one role, and books every attempt in the ledger."""

    def __init__(self, backend: LLMBackend, ledger: CallLedger, role: str, max_reasks: int = 2,
                 decoding: Decoding | None = None, bench_after: int | None = None,
                 bench_for: int = 16) -> None:
        if max_reasks < 0:
            raise ValueError(f"max_reasks must be >= 0, got {max_reasks}")
        self.backend = backend
        self.ledger = ledger
        self.role = role
        self.max_reasks = max_reasks
        self.decoding = decoding or Decoding()
        self.bench_after = bench_after
        self.bench_for = bench_for
        self._failed = 0  # fall-backs on unusable answers in a row
        self._benched = 0  # asks still to answer without a call

    def ask(self, messages: Sequence[Message], output: type[T],
            check: Check[T] | None = None, ground: Check[T] | None = None) -> T | None:
        """The first usable and grounded answer, or None (recorded as a fall-back) when
        there is none. ``check`` rejects impossible answers, ``ground`` ungrounded ones."""
        down = self.ledger.offline.get(self.role)
        if down is not None:
            self._fall_back(0, f"{down}; the rule-based agent answers for the rest of the "
                               "run (--on-llm-failure fallback)", "offline")
            return None
        if self._benched:
            self._benched -= 1
            self._fall_back(0, "benched after unusable answers in a row", "benched")
            return None
        answer = self._ask(messages, output, check, ground)
        if answer is not None:
            self._failed = 0
        elif self.ledger.records and self.ledger.records[-1].failure in ("reply", "grounding"):
            self._failed += 1
            if self.bench_after is not None and self._failed >= self.bench_after:
                self._failed, self._benched = 0, self.bench_for
                self.guarded(f"{self.bench_after} answers in a row were unusable or "
                             f"ungrounded; the rules answer the next {self.bench_for} asks")
                self.bench_for *= 2  # a model that keeps failing is asked less and less
        return answer

    def _ask(self, messages: Sequence[Message], output: type[T], check: Check[T] | None,
             ground: Check[T] | None) -> T | None:
        conversation = list(messages)
        decoding = self.decoding
        attempt = 0
        while True:
            attempt += 1
            started = time.perf_counter()
            reply: ChatReply | None = None
            failure: CallFailure = "reply"
            try:
                self.ledger.check_budget()
                reply = self.backend.complete(ChatRequest(
                    messages=conversation, output=output, decoding=decoding, role=self.role))
            except BudgetExceededError as error:
                self._fall_back(attempt - 1, error, "budget")
                return None
            except TransportError as error:
                self._record(attempt, "error", started, error=error,
                             transport_attempts=error.attempts, failure="transport")
                self._fall_back(attempt, error, "transport")
                if error.status is None or error.status >= 500 or error.status in (408, 429):
                    self.ledger.server_failed(self.role, error)  # a 4xx is about the request
                return None
            except ReplyError as error:
                self.ledger.server_answered(self.role)
                problem: str | Exception = error
                said = error.text
                unusable = error.usage
            else:
                self.ledger.server_answered(self.role)
                unusable = None
                answer, problem = self._judge(reply, output, check)
                if answer is not None and ground is not None:
                    ungrounded = ground(answer)
                    if ungrounded is not None:
                        answer, problem, failure = None, ungrounded, "grounding"
                if answer is not None:
                    self._record(attempt, "ok", started, reply=reply)
                    return answer
                said = reply.text
            if attempt > self.max_reasks:
                self._record(attempt, "error", started, error=problem, reply=reply,
                             usage=unusable, failure=failure)
                self._fall_back(attempt, problem, failure)
                return None
            self._record(attempt, "reask", started, error=problem, reply=reply, usage=unusable,
                         failure=failure)
            # the request, the last reply and why it was refused: a re-ask does not grow
            # with every attempt (a small model's context fills fast)
            conversation = [*messages, *([Message.assistant(said[:_SAID_CHARS])] if said else []),
                            Message.user(_reask_text(problem))]
            if isinstance(problem, TruncatedReplyError):
                decoding = decoding.model_copy(update={"max_tokens": decoding.max_tokens * 2})

    def cached(self) -> None:
        """Book a call the schedule skipped because its answer is known or cannot matter."""
        self.ledger.add(CallRecord(role=self.role, model=self.backend.model,
                                   step=self.ledger.step, attempt=0, status="cached"))

    def guarded(self, why: str) -> None:
        """Book a subtask the progress guard handed to the rule-based agent."""
        self.ledger.add(CallRecord(role=self.role, model=self.backend.model,
                                   step=self.ledger.step, attempt=0, status="guarded",
                                   error=_describe(why)))

    def annotate(self, note: str) -> None:
        """Attach a note to the answer just accepted (its ``ok`` record)."""
        records = self.ledger.records
        if records and records[-1].role == self.role and records[-1].status == "ok":
            records[-1] = records[-1].model_copy(update={"note": redact(note)})

    @staticmethod
    def _judge(reply: ChatReply, output: type[T],
               check: Check[T] | None) -> tuple[T | None, str]:
        if not isinstance(reply.parsed, output):  # a backend that skipped validation
            return None, f"the reply is not a {output.__name__}"
        problem = check(reply.parsed) if check is not None else None
        return (reply.parsed, "") if problem is None else (None, problem)

    def _record(self, attempt: int, status: CallStatus, started: float,
                error: str | Exception | None = None, reply: ChatReply | None = None,
                transport_attempts: int | None = None, usage: LLMUsage | None = None,
                failure: CallFailure | None = None) -> None:
        latency = (reply.latency_s if reply else 0.0) or time.perf_counter() - started
        usage = reply.usage if reply is not None else usage or LLMUsage()
        self.ledger.add(CallRecord(
            role=self.role, model=(reply.model if reply else "") or self.backend.model,
            step=self.ledger.step, attempt=attempt, status=status,
            prompt_tokens=usage.prompt_tokens, completion_tokens=usage.completion_tokens,
            latency_s=latency, error=_describe(error) if error is not None else None,
            failure=failure if error is not None else None,
            transport_attempts=transport_attempts or (reply.attempts if reply else 1)))

    def _fall_back(self, attempts: int, why: str | Exception, failure: CallFailure) -> None:
        self.ledger.add(CallRecord(role=self.role, model=self.backend.model,
                                   step=self.ledger.step, attempt=attempts, status="fallback",
                                   error=_describe(why), failure=failure))


def _describe(error: str | Exception) -> str:
    text = error if isinstance(error, str) else f"{type(error).__name__}: {error}"
    return redact(text)


def _reask_text(problem: str | Exception) -> str:
    if isinstance(problem, TruncatedReplyError):
        hint = "It was cut off at the length limit: answer more briefly."
    else:
        hint = f"It cannot be used: {_describe(problem)}"
    return (f"{hint}\nAnswer the same request again, as one JSON object that matches the "
            "schema, choosing only among the values offered.")
