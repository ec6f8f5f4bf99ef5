"""A stand-in model that answers as the rule-based agents would: for dry runs and tests.

Like a real model it reads only the request: the instruction (its plan carries every
landmark field the rules read: state, relation, anchors, room, place) and the numbered
detections from the prompt, the offered vertex ids and incident numbers from the
schema's enums. Behind the LLM agents it reproduces the rule-based trajectory
(the map executor's own choice is always the first vertex offered; "done" is
what the evidence rule says), so it measures what the LLM stack would call, and
what it would send, without a model.

>>> from maconav.llm.accounting import CallLedger
>>> from maconav.agents.llm.planner import LLMPlanner
>>> planner = LLMPlanner(MirrorBackend(), CallLedger())
>>> plan = planner.decompose("go to the red ball, then go to a key", [])
>>> [s.landmark.phrase() for s in plan.subtasks]
['red ball', 'key']
"""

from __future__ import annotations

import re
from typing import Any, get_args

from pydantic import BaseModel

from maconav.agents.llm.executor import MoveAnswer
from maconav.agents.llm.observer import SceneAnswer
from maconav.agents.llm.planner import PlanAnswer, VerifyAnswer, instruction_words
from maconav.agents.llm.reflection import CAUSES, ReviewAnswer
from maconav.agents.planner import InstructionError, RuleBasedPlanner
from maconav.llm.testing import FunctionBackend
from maconav.llm.types import ChatRequest

_DETECTION = re.compile(r"^- \[(\d+)\] (.*) at \(", re.MULTILINE)


def mirror_answer(request: ChatRequest) -> BaseModel | str:
    """The rule-based agents' answer to ``request`` (invalid JSON when they have none)."""
    output = request.output
    prompt = next(m for m in request.messages if m.role == "user").text()
    if output is None:
        raise ValueError("the mirror answers structured requests only")
    if issubclass(output, PlanAnswer):
        return _plan(output, prompt)
    if issubclass(output, VerifyAnswer):
        done = re.search(r"^Consistent-evidence rule: done\b", prompt, re.MULTILINE) is not None
        return output(evidence="as the evidence rule says", progress=100 if done else 0,
                      done=done)
    if issubclass(output, SceneAnswer):
        return _scene(output, prompt)
    if issubclass(output, MoveAnswer):
        return output(reason="the path planner's choice", vertex=_choices(output, "vertex")[0])
    if issubclass(output, ReviewAnswer):
        return _review(output)
    raise ValueError(f"the mirror cannot answer {output.__name__}")


class MirrorBackend(FunctionBackend):
    """A :class:`~maconav.llm.testing.FunctionBackend` over :func:`mirror_answer`;
    ``requests`` keeps every request it was sent."""

    def __init__(self, model: str = "mirror") -> None:
        super().__init__(mirror_answer, model)


def _choices(model: type[BaseModel], field: str) -> tuple[Any, ...]:
    """The enum values of a field (of its items, for a list)."""
    annotation = model.model_fields[field].annotation
    args = get_args(annotation)
    return get_args(args[0]) if getattr(annotation, "__origin__", None) is list else args


def _plan(output: type[PlanAnswer], prompt: str) -> BaseModel | str:
    instruction = re.search(r"^Instruction: (.*)$", prompt, re.MULTILINE)
    try:
        plan = RuleBasedPlanner().decompose(instruction.group(1) if instruction else "", [])
    except InstructionError:
        return "{}"  # no plan: invalid, so the planner falls back as the rules would
    words = set(instruction_words(plan.instruction))
    subtasks = []
    for i, s in enumerate(plan.subtasks):
        spec = s.landmark
        subtasks.append({
            "with_previous": i > 0 and s.group == plan.subtasks[i - 1].group,
            "verb": s.verb, "label": spec.label or "object", "color": spec.color or "none",
            "location": spec.location or "none", "definite": spec.definite,
            "words": [w for phrase in spec.words for w in phrase.split() if w in words][:3],
            "state": spec.state or "none", "relation": spec.relation or "none",
            "anchors": [{"label": a.label, "color": a.color or "none"} for a in spec.anchors],
            "room": spec.room or "none", "place": spec.place or "none"})
    return output.model_validate({"subtasks": subtasks})


def _scene(output: type[SceneAnswer], prompt: str) -> BaseModel:
    sought = re.search(r"^Looking for: ([^(\n]*)", prompt, re.MULTILINE)
    wanted = set(sought.group(1).split()) - {"object"} if sought else set()
    target = next((int(i) for i, phrase in _DETECTION.findall(prompt)
                   if wanted and wanted <= set(phrase.split())), -1)
    return output(summary="as the rules see it", relevant=[target] if target >= 0 else [],
                  target=target)


def _review(output: type[ReviewAnswer]) -> BaseModel:
    """Keep every incident, with the first cause its kind allows."""
    lessons = {}
    for kind, causes in CAUSES.items():
        lesson = get_args(output.model_fields[kind].annotation)[0]
        ids = _choices(lesson, "incident") if output.model_fields[kind].metadata else ()
        lessons[kind] = [{"incident": i, "cause": causes[0], "why": "", "correction": ""}
                         for i in ids if i >= 0]
    passages = [i for i in _choices(output, "passages") if i >= 0]
    return output.model_validate({**lessons, "passages": passages})
