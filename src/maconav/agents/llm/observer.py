"""The LLM observer: D_t = F_Obs(P_t, s_current; Θ_navigation) with the model doing the semantics.

Geometry stays the sensor's: free space, obstacles, passable cells, traversability
and every landmark's position come from the rule-based
:class:`~maconav.agents.observer.SemanticObserver`. The model sees those
landmarks as numbered detections (and, with ``vision=True``, the four camera
images) and contributes the semantic part: which detection is the subtask's
target, which others are relevant (salience), and the summary M_t. No landmark
is dropped, because the map needs them all for later subtasks: salience orders
them (target 1.0, relevant 0.9 down to 0.5, the rest 0.1).

An answer must be grounded (:mod:`~maconav.agents.llm.grounding`): the target is a
detection that fits the subtask's landmark (and -1 only when none does), the summary
names no kind of thing or colour that was not detected and does not copy the prompt's
example; otherwise the model is re-asked, then the rules answer.

Detections are numbered in odometry-frame order and images ordered by absolute
heading, so the prompt does not change when the robot only turns: the economy
schedule then reuses the last answer.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Any

from pydantic import Field, create_model

from maconav.agents.llm.asking import BENCH_AFTER, Asker
from maconav.agents.llm.grounding import copy_problem, summary_problem, target_problem
from maconav.agents.llm.prompts import bullets, landmark_text, load_prompt, point, subtask_text
from maconav.agents.llm.schedule import Schedule, fingerprint
from maconav.agents.llm.schemas import Answer, Short, one_of
from maconav.agents.observer import SemanticObserver
from maconav.llm.accounting import CallLedger
from maconav.llm.backend import LLMBackend
from maconav.llm.images import encoded_image
from maconav.llm.types import Decoding, Message
from maconav.types import Landmark, SceneDescription, Subtask, Views

_MAX_RELEVANT = 8


class SceneAnswer(Answer):
    summary: Short
    relevant: list[int]
    target: int


@lru_cache(maxsize=64)
def scene_answer_model(n: int) -> type[SceneAnswer]:
    """The answer schema for ``n`` numbered detections."""
    indices: Any = list[one_of(range(n))]  # type: ignore[misc]
    return create_model(
        "SceneAnswer", __base__=SceneAnswer,
        relevant=(indices, Field(max_length=min(n, _MAX_RELEVANT),
                                 description="most relevant first")),
        target=(one_of(range(-1, n)), Field(description="-1 when the target is not seen")),
    )


def numbered(landmarks: list[Landmark]) -> list[Landmark]:
    """Detections in a pose-independent order: by odometry position, then label."""
    return sorted(landmarks, key=lambda lm: (lm.x, lm.y, lm.label, lm.color or ""))


class LLMObserver:
    """Observer protocol over a (multimodal) model; ``fallback`` supplies the geometry."""

    def __init__(self, backend: LLMBackend, ledger: CallLedger,
                 fallback: SemanticObserver | None = None, *, max_reasks: int = 2,
                 schedule: Schedule | str = Schedule.PAPER, vision: bool = False,
                 decoding: Decoding | None = None) -> None:
        self.fallback = fallback or SemanticObserver()
        self.schedule = Schedule(schedule)
        self.vision = vision
        self.asker = Asker(backend, ledger, "observer", max_reasks, decoding,
                           bench_after=BENCH_AFTER)
        self._last: tuple[str, SceneAnswer] | None = None

    def describe(self, views: Views, subtask: Subtask | None) -> SceneDescription:
        base = self.fallback.describe(views, subtask)
        detections = numbered(base.landmarks)
        messages = self.messages(views, subtask, detections)
        key = fingerprint(messages)
        if self.schedule is Schedule.ECONOMY and self._last is not None \
                and self._last[0] == key:
            self.asker.cached()
            return self._apply(base, detections, self._last[1])
        def grounded(answer: SceneAnswer) -> str | None:
            return (target_problem(answer.target, detections, subtask)
                    or summary_problem(answer.summary, detections)
                    or copy_problem("observer", answer))

        answer = self.asker.ask(messages, scene_answer_model(len(detections)), ground=grounded)
        if answer is None:
            return base
        self._last = (key, answer)
        return self._apply(base, detections, answer)

    def messages(self, views: Views, subtask: Subtask | None,
                 detections: list[Landmark]) -> list[Message]:
        """The prompt for these views (public so that tests and tools can read it)."""
        images = []
        if self.vision:
            # by absolute heading, so that a turn in place shows the same four pictures
            shots = sorted((round(math.degrees(v.yaw)) % 360, v.rgb_png) for v in views.views
                           if v.rgb_png is not None)
            images = [(deg, encoded_image(data)) for deg, data in shots]
        lines = [f"[{i}] {_phrase(lm)} at {point(lm.x, lm.y)}" for i, lm in enumerate(detections)]
        spec = subtask.landmark if subtask is not None else None
        return load_prompt("observer").render(
            images=[image for _, image in images],
            subtask=subtask_text(subtask),
            landmark=landmark_text(spec) if spec is not None else "nothing yet",
            pictures=", ".join(f"{k} at heading {deg}°" for k, (deg, _) in enumerate(images, 1))
            or "none",
            detections=bullets(lines, empty="nothing detected"))

    def _apply(self, base: SceneDescription, detections: list[Landmark],
               answer: SceneAnswer) -> SceneDescription:
        others = [i for i in dict.fromkeys(answer.relevant) if i != answer.target]
        score = {i: max(0.5, 0.9 - 0.1 * k) for k, i in enumerate(others)}
        if answer.target >= 0:
            score[answer.target] = 1.0
        landmarks = [lm.model_copy(update={"salience": score.get(i, 0.1)})
                     for i, lm in enumerate(detections)]
        target = landmarks[answer.target] if answer.target >= 0 else None
        landmarks.sort(key=lambda lm: (-lm.salience, lm.distance, lm.x, lm.y))
        return base.model_copy(update={
            "summary": answer.summary.strip() or base.summary, "landmarks": landmarks,
            "target": target,
            # the rule-based observer's relations, around the model's target
            "relations": self.fallback.relations(target, landmarks),
        })


def _phrase(landmark: Landmark) -> str:
    return " ".join(w for w in (landmark.state, landmark.color, landmark.label) if w)
