"""LLM global reflection: a post-mortem of H that attributes causes and writes corrections.

The rule-based :class:`~maconav.agents.reflection.RuleBasedGlobalReflector`
compresses the history: segments (cut at subtask switches, stagnation and
oscillation) and the incidents worth a lesson: collisions in a cued cell, stuck
segments and moves through a cued cell that worked. The model sees these as
numbered incidents and answers, per kind, which to keep, the root cause (an
enum of the causes memory and the metrics understand), why, and the corrective
action. Features, F_err, a_err, the trajectory and the encounter id stay the
sensor-derived ones, so that memory retrieves the lesson in the same situation.
Incident numbers and causes are enums per kind, so an answer is valid or re-asked.
A lesson whose ``why`` or ``correction`` copies the prompt's example is rejected
(re-asked, then the rule-based lessons are kept): memory would store it, and later
episodes read it back as a hint.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache
from typing import Any

from pydantic import Field, create_model

from maconav.agents.llm.asking import BENCH_AFTER, Asker
from maconav.agents.llm.grounding import copy_problem
from maconav.agents.llm.prompts import bullets, load_prompt, point
from maconav.agents.llm.schemas import Answer, Short, one_of
from maconav.agents.reflection import (
    DEAD_END,
    OSCILLATION,
    SAFE,
    TRANSPARENT,
    UNSEEN,
    RuleBasedGlobalReflector,
)
from maconav.llm.accounting import CallLedger
from maconav.llm.backend import LLMBackend
from maconav.llm.types import Decoding, Message
from maconav.types import Experience, StepRecord

#: The causes the model may attribute to each kind of incident.
CAUSES = {"collisions": (TRANSPARENT, UNSEEN), "stuck": (DEAD_END, OSCILLATION)}
_NAMES = {"collisions": "collision", "stuck": "stuck segment", "passages": "passage"}
_LESSON_MODELS = {"collisions": "CollisionLesson", "stuck": "StuckLesson"}
_CUTS = {"subtask": "the subtask switch", "stagnation": "stagnation (no new ground)",
         "oscillation": "oscillation", "end": "the end of the episode"}


class Lesson(Answer):
    incident: int
    cause: str
    why: Short
    correction: Short


class ReviewAnswer(Answer):
    collisions: list[Lesson]
    stuck: list[Lesson]
    passages: list[int]


def incident_kind(experience: Experience) -> str:
    """``collisions``, ``stuck`` or ``passages``, from the rule-based cause."""
    if experience.cause.startswith(SAFE):
        return "passages"
    return "stuck" if experience.cause.startswith((DEAD_END, OSCILLATION)) else "collisions"


@lru_cache(maxsize=64)
def review_answer_model(collisions: tuple[int, ...], stuck: tuple[int, ...],
                        passages: tuple[int, ...]) -> type[ReviewAnswer]:
    """The answer schema for these incident numbers, per kind."""
    def items(kind: str, ids: tuple[int, ...]) -> Any:
        if kind == "passages":
            return list[one_of(ids)], Field(max_length=len(ids))  # type: ignore[misc]
        lesson = create_model(_LESSON_MODELS[kind], __base__=Lesson, incident=(one_of(ids), ...),
                              cause=(one_of(CAUSES[kind]), ...))
        return list[lesson], Field(max_length=len(ids))  # type: ignore[valid-type]

    return create_model("ReviewAnswer", __base__=ReviewAnswer,
                        collisions=items("collisions", collisions), stuck=items("stuck", stuck),
                        passages=items("passages", passages))


class LLMGlobalReflector:
    """GlobalReflector protocol over a model; ``fallback`` finds the incidents and is the
    answer when the model fails."""

    def __init__(self, backend: LLMBackend, ledger: CallLedger,
                 fallback: RuleBasedGlobalReflector | None = None, *, max_reasks: int = 2,
                 decoding: Decoding | None = None) -> None:
        self.fallback = fallback or RuleBasedGlobalReflector()
        self.asker = Asker(backend, ledger, "global_reflector", max_reasks, decoding,
                           bench_after=BENCH_AFTER)

    def review(self, history: Sequence[StepRecord], instruction: str,
               outcome: str) -> list[Experience]:
        incidents = self.fallback.review(history, instruction, outcome)
        if not incidents:  # nothing to attribute: a call could not add a lesson
            self.asker.cached()
            return []
        ids = {kind: tuple(i for i, e in enumerate(incidents) if incident_kind(e) == kind)
               for kind in ("collisions", "stuck", "passages")}
        answer = self.asker.ask(self.messages(history, instruction, outcome, incidents),
                                review_answer_model(ids["collisions"], ids["stuck"],
                                                    ids["passages"]),
                                ground=lambda a: copy_problem("global_reflector", a))
        if answer is None:
            return incidents
        kept: dict[int, Experience] = {}
        for lesson in [*answer.collisions, *answer.stuck]:
            incident = incidents[lesson.incident]
            why = lesson.why.strip()
            kept.setdefault(lesson.incident, incident.model_copy(update={
                "cause": f"{lesson.cause}: {why}" if why else lesson.cause,
                "a_corr": lesson.correction.strip() or incident.a_corr}))
        for i in answer.passages:
            kept.setdefault(i, incidents[i])
        return [kept[i] for i in sorted(kept)]

    def messages(self, history: Sequence[StepRecord], instruction: str, outcome: str,
                 incidents: Sequence[Experience]) -> list[Message]:
        """The post-mortem prompt (public so that tests and tools can read it)."""
        segments = [
            f"t={s.start}..{s.end - 1}, subtask {s.subtask}, ended by {_CUTS[s.cut]}"
            + (f", collisions at t={', '.join(map(str, s.collisions))}" if s.collisions else "")
            for s in self.fallback.segment(history)]
        lines = []
        for i, e in enumerate(incidents):
            x, y, _ = e.trajectory[-1]  # the rule-based window ends at the incident
            lines.append(f"[{i}] {_NAMES[incident_kind(e)]} at {point(x, y)}: {e.features}; "
                         f"last actions {' '.join(a for _, _, a in e.trajectory[-4:])}")
        return load_prompt("global_reflector").render(
            instruction=instruction, outcome=outcome, steps=len(history),
            segments=bullets(segments), incidents=bullets(lines))
