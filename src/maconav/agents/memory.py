"""The memory agent: the full history H of an episode and the experience bank.

>>> memory = MemoryAgent()
>>> memory.reset("go to the red ball")
>>> len(memory.history), memory.retrieve("red ball"), memory.risk("glare ahead")
(0, [], None)
"""

from __future__ import annotations

from collections.abc import Sequence

from maconav.agents.reflection import SAFE
from maconav.experience import ExperienceBank
from maconav.types import Experience, RiskAlert, StepRecord


class MemoryAgent:
    """Keeps H = {(t, s_t, a_t, O_t, M_t)} and retrieves experiences by similarity.

    ``retrieval=False`` and ``keep_history=1`` make the "no memory" ablation: no
    hints, no risk alerts, and only the latest step remembered. ``writable=False``
    keeps test episodes from writing into the bank (train/test hygiene).
    """

    def __init__(
        self,
        bank: ExperienceBank | None = None,
        tau_risk: float = 0.8,
        retrieval: bool = True,
        writable: bool = True,
        keep_history: int | None = None,
        min_probability: float = 0.5,
        k_risk: int = 8,
    ) -> None:
        self.bank = bank if bank is not None else ExperienceBank()
        self.tau_risk = tau_risk
        self.min_probability = min_probability
        self.k_risk = k_risk
        self.retrieval = retrieval
        self.writable = writable
        self.keep_history = keep_history
        self.instruction = ""
        self._history: list[StepRecord] = []

    def reset(self, instruction: str) -> None:
        self.instruction = instruction
        self._history = []

    def record(self, step: StepRecord) -> None:
        self._history.append(step)
        if self.keep_history is not None:
            del self._history[: -self.keep_history]

    @property
    def history(self) -> Sequence[StepRecord]:
        return self._history

    def retrieve(self, query: str, k: int = 3) -> list[tuple[Experience, float]]:
        if not self.retrieval or not len(self.bank):
            return []
        return self.bank.search(query, k)

    def risk(self, features: str) -> RiskAlert | None:
        """Weigh the stored experiences similar to ``features`` (Sim > τ_risk).

        Failures and success patterns ("safe passage") both count, by their support:
        ``probability`` = failures / all similar experiences. The alert is ``cleared``
        when a similar failure exists and ``probability`` >= ``min_probability``.
        None when the bank is empty.
        """
        found = self.retrieve(features, k=self.k_risk)
        if not found:
            return None
        similar = [(e, s) for e, s in found if s > self.tau_risk]
        failures = [(e, s) for e, s in similar if not e.cause.startswith(SAFE)]
        weight = {e.id: self.bank.support(e.id) for e, _ in similar}
        total = sum(weight.values())
        probability = sum(weight[e.id] for e, _ in failures) / total if total else 0.0
        experience, score = failures[0] if failures else found[0]
        return RiskAlert(experience_id=experience.id, similarity=score,
                         cleared=bool(failures) and probability >= self.min_probability,
                         probability=round(probability, 6), cause=experience.cause,
                         advice=f"{experience.cause}; instead of {experience.a_err}, "
                                f"{experience.a_corr} (p = {probability:.2f})")

    def store(self, experiences: Sequence[Experience]) -> None:
        if not self.writable:
            return
        for experience in experiences:
            self.bank.add(experience)
