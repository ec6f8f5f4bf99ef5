"""The memory agent: the full history H of an episode and the experience bank.

>>> memory = MemoryAgent()
>>> memory.reset("go to the red ball")
>>> len(memory.history), memory.retrieve("red ball")
(0, [])
"""

from __future__ import annotations

from collections.abc import Sequence

from maconav.experience import ExperienceBank
from maconav.types import Experience, RiskAlert, StepRecord


class MemoryAgent:
    """Keeps H = {(t, s_t, a_t, O_t, M_t)} and retrieves experiences by similarity."""

    def __init__(self, bank: ExperienceBank | None = None, tau_risk: float = 0.8) -> None:
        self.bank = bank if bank is not None else ExperienceBank()
        self.tau_risk = tau_risk
        self.instruction = ""
        self._history: list[StepRecord] = []

    def reset(self, instruction: str) -> None:
        self.instruction = instruction
        self._history = []

    def record(self, step: StepRecord) -> None:
        self._history.append(step)

    @property
    def history(self) -> Sequence[StepRecord]:
        return self._history

    def retrieve(self, query: str, k: int = 3) -> list[tuple[Experience, float]]:
        return self.bank.search(query, k)

    def risk(self, features: str) -> RiskAlert | None:
        """A risk alert when a stored failure scene is similar enough (Sim > τ_risk)."""
        best = self.bank.search(features, k=1)
        if not best or best[0][1] <= self.tau_risk:
            return None
        experience, score = best[0]
        return RiskAlert(experience_id=experience.id, similarity=score,
                         advice=f"{experience.cause}: instead of {experience.a_err}, "
                                f"{experience.a_corr}")

    def store(self, experiences: Sequence[Experience]) -> None:
        for experience in experiences:
            self.bank.add(experience)
