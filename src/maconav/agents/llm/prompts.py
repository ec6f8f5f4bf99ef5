"""Prompt templates and the small renderings they are filled with.

A template is a file ``maconav/prompts/<name>.md``: the system prompt, a line
``---``, then the user message with ``$placeholders`` (:class:`string.Template`,
so JSON braces need no escaping). Edit the files to change what models are told.

>>> prompt = load_prompt("planner_decompose")
>>> "$instruction" in prompt.user.template
True
>>> point(2.0, -1.5)
'(2, -1.5)'
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from functools import cache
from importlib.resources import files
from string import Template

from maconav.llm.types import ImagePart, Message
from maconav.types import LandmarkSpec, Pose, StepRecord, Subtask

_SEPARATOR = "\n---\n"


@dataclass(frozen=True)
class Prompt:
    """One template: a fixed system prompt and a user message to fill in."""

    name: str
    system: str
    user: Template

    def render(self, images: Sequence[ImagePart] = (), **values: object) -> list[Message]:
        """The two messages; a missing placeholder value raises ``KeyError``."""
        return [Message.system(self.system),
                Message.user(self.user.substitute(values), list(images))]


@cache
def load_prompt(name: str) -> Prompt:
    """Read ``maconav/prompts/<name>.md`` (package data) once."""
    text = (files("maconav") / "prompts" / f"{name}.md").read_text(encoding="utf-8")
    system, separator, user = text.partition(_SEPARATOR)
    if not separator:
        raise ValueError(f"prompt {name!r} has no '---' line between system and user parts")
    return Prompt(name=name, system=system.strip(), user=Template(user.strip() + "\n"))


def point(x: float, y: float) -> str:
    return f"({x:g}, {y:g})"


def heading(pose: Pose) -> str:
    return f"{math.degrees(pose.theta) % 360:.0f}°"


def bullets(lines: Iterable[str], empty: str = "none") -> str:
    """Markdown bullet lines, or ``- none``."""
    return "\n".join(f"- {line}" for line in lines) or f"- {empty}"


def landmark_text(spec: LandmarkSpec) -> str:
    """The landmark a subtask looks for, with its location constraint, e.g.
    ``red ball (on the left of the start)``."""
    where = {"front": "in front of", "behind": "behind", "left": "on the left of",
             "right": "on the right of"}.get(spec.location or "")
    return spec.phrase() + (f" ({where} the start)" if where else "")


def subtask_text(subtask: Subtask | None) -> str:
    if subtask is None:
        return "none (no subtask yet)"
    return f"s{subtask.index}: {subtask.text} — target: {landmark_text(subtask.landmark)}"


def step_line(step: StepRecord) -> str:
    """One history entry, e.g. ``t=4 at (1, 0) facing 90°: MoveForward → blocked``."""
    return (f"t={step.t} at {point(step.pose.x, step.pose.y)} facing {heading(step.pose)}: "
            f"{step.action.value} → {step.outcome.status.value}")
