"""Cost accounting: every model call as a :class:`CallRecord`, summed per role and step.

A :class:`CallLedger` lives for one run; the runner tells it the current step
(``ledger.step = t``) and agents append a record for each call they make,
including the re-asks and the fall-backs to the rule-based agent. A
:class:`PriceTable` turns tokens into money, and ``spend_cap`` stops a run
before it costs more than that.

>>> ledger = CallLedger()
>>> ledger.add(CallRecord(role="planner", model="m", prompt_tokens=10, completion_tokens=2))
>>> ledger.totals().calls, ledger.totals().prompt_tokens
(1, 10)
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from maconav.llm.errors import BudgetExceededError, ServerDownError
from maconav.types import CallRecord, CallStatus, Usage

__all__ = ["CallLedger", "CallRecord", "CallStatus", "ModelPrice", "PriceTable", "Usage"]


class ModelPrice(BaseModel):
    """US dollars per million tokens."""

    model_config = ConfigDict(extra="forbid")

    prompt: float = Field(ge=0)
    completion: float = Field(ge=0)


class PriceTable(BaseModel):
    """Prices per model name, as data (a JSON or TOML file ``{model: {prompt, completion}}``)."""

    model_config = ConfigDict(extra="forbid")

    prices: dict[str, ModelPrice] = Field(default_factory=dict)

    @classmethod
    def load(cls, path: Path) -> PriceTable:
        text = path.read_text(encoding="utf-8")
        if path.suffix == ".toml":
            import tomllib

            data = tomllib.loads(text)
        else:
            data = json.loads(text)
        return cls(prices=data)

    def cost(self, model: str, prompt_tokens: int, completion_tokens: int) -> float:
        price = self.prices.get(model)
        if price is None:
            return 0.0
        return (prompt_tokens * price.prompt + completion_tokens * price.completion) / 1e6


class CallLedger:
    """The calls of one run; optionally priced and capped."""

    def __init__(self, prices: PriceTable | None = None, spend_cap: float | None = None,
                 max_failures: int | None = None,
                 on_failure: Literal["stop", "fallback"] = "stop") -> None:
        self.prices = prices or PriceTable()
        self.spend_cap = spend_cap
        self.max_failures = max_failures
        self.on_failure = on_failure
        self.records: list[CallRecord] = []
        self.step = 0
        self._streaks: dict[str, int] = {}
        #: role → why its server counts as down for the rest of the run
        self.offline: dict[str, str] = {}

    def server_answered(self, role: str) -> None:
        """A reply came back (usable or not): the role's server is up."""
        self._streaks[role] = 0

    def server_failed(self, role: str, error: Exception) -> None:
        """A call of ``role`` failed in transport, after its retries; the
        ``max_failures``-th in a row raises or takes the role offline."""
        streak = self._streaks[role] = self._streaks.get(role, 0) + 1
        if self.max_failures is None or streak < self.max_failures:
            return
        if self.on_failure == "stop":
            raise ServerDownError(role, streak, str(error)[:200])
        self.offline.setdefault(role, f"the {role} server failed {streak} calls in a row")

    def check_budget(self) -> None:
        """Raise before a call if the cap is already spent."""
        if self.spend_cap is not None and self.spent() >= self.spend_cap:
            raise BudgetExceededError(
                f"spending cap of ${self.spend_cap:.4f} reached (${self.spent():.4f} spent)")

    def add(self, record: CallRecord) -> None:
        if record.cost_usd == 0.0 and record.is_call:
            record = record.model_copy(update={"cost_usd": self.prices.cost(
                record.model, record.prompt_tokens, record.completion_tokens)})
        self.records.append(record)

    def spent(self) -> float:
        return sum(r.cost_usd for r in self.records)

    def totals(self, records: Iterable[CallRecord] | None = None) -> Usage:
        total = Usage()
        for r in self.records if records is None else records:
            if r.is_call:
                total.calls += 1
                total.prompt_tokens += r.prompt_tokens
                total.completion_tokens += r.completion_tokens
                total.latency_s += r.latency_s
                total.cost_usd += r.cost_usd
            total.reasks += r.status == "reask"
            total.fallbacks += r.status == "fallback"
            total.cached += r.status == "cached"
            total.rejected += r.is_call and r.failure == "grounding"
            total.guarded += r.status == "guarded"
            total.offline += r.status == "fallback" and r.failure == "offline"
        return total

    def by_role(self) -> Mapping[str, Usage]:
        roles = sorted({r.role for r in self.records})
        return {role: self.totals(r for r in self.records if r.role == role) for role in roles}
