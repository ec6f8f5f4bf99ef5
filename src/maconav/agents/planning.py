"""The rule-based task planner: instruction → landmark-centred subtasks, and verification.

Decomposition understands BabyAI's grammar exactly (``then`` and ``after you``
order clauses, ``and`` joins clauses that may be done in any order, object
phrases ``the/a [colour] type [location]``) and splits free English into
clauses at sequence markers ("then", "after that", "finally", commas before a
verb), as in the paper's example.

>>> plan = RuleBasedPlanner().decompose(
...     "go to the red ball and go to a key after you go to the grey door", [])
>>> [(s.group, s.landmark.phrase()) for s in plan.subtasks]
[(0, 'grey door'), (1, 'red ball'), (1, 'key')]
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence

from maconav.agents.protocols import Retrieved
from maconav.types import (
    Landmark,
    LandmarkSpec,
    Plan,
    Pose,
    SceneDescription,
    StepRecord,
    Subtask,
    Verification,
)


class InstructionError(ValueError):
    """The instruction has no clause the planner can turn into a subtask."""


COLOURS = frozenset(
    "red green blue purple yellow grey gray black white brown orange pink".split()
)
_LOCATIONS = {
    "in front of you": "front",
    "behind you": "behind",
    "on your left": "left",
    "on your right": "right",
}
#: Verb phrases that open a navigation clause, longest first, with their canonical verb.
_VERBS = {
    "go to": "go to", "walk to": "go to", "head to": "go to", "move to": "go to",
    "navigate to": "go to", "proceed to": "go to", "get to": "go to", "go over to": "go to",
    "walk over to": "go to", "reach": "go to", "approach": "go to", "visit": "go to",
    "finish at": "go to", "stop at": "go to", "end at": "go to", "end up at": "go to",
    "find": "find", "locate": "find", "look for": "find", "search for": "find",
    "pass through": "pass through", "go through": "pass through",
    "walk through": "pass through", "cross": "pass through", "pass": "pass through",
    "enter": "enter", "go into": "enter", "walk into": "enter",
}
_VERB_RE = "|".join(sorted((re.escape(v) for v in _VERBS), key=len, reverse=True))
_ADVERBS = r"(?:first|then|next|finally|lastly|afterwards|after that|and|now|please)"
#: Sequence markers between clauses.
_SEQ_SPLIT = re.compile(
    rf",?\s*\b(?:and\s+)?(?:then|after that|afterwards|finally|lastly|next)\b\s*,?"
    rf"|;|\.\s+|,\s*(?=(?:{_ADVERBS}\s+)*(?:{_VERB_RE})\b)"
)
_LEADING = re.compile(rf"^(?:{_ADVERBS}\b[\s,]*)+")
_AND_SPLIT = re.compile(rf"\s+and\s+(?=(?:{_VERB_RE})\b)")
_AFTER_YOU = re.compile(r"\s+after you\s+")
_BEFORE_YOU = re.compile(r"\s+before you\s+")
_RELATION = re.compile(
    r"\s+(?=(?:by|near|next to|against|between|beside|behind|in front of|on|in|at|under|"
    r"across from|opposite|with)\s)"
)
_ARTICLES = {"the": True, "a": False, "an": False}


def parse_object(phrase: str) -> LandmarkSpec:
    """Parse an object phrase into a LandmarkSpec.

    ``"the red ball on your left"`` → label "ball", color "red", location "left".
    Relations ("by the window") and other modifiers go to ``words``.
    """
    text = phrase.strip(" ,.")
    location = None
    for words, loc in _LOCATIONS.items():
        if text.endswith(" " + words):
            location, text = loc, text[: -len(words) - 1]
            break
    head, *relations = _RELATION.split(text, maxsplit=1)
    tokens = head.split()
    definite = True
    if tokens and tokens[0] in _ARTICLES:
        definite = _ARTICLES[tokens.pop(0)]
    if not tokens:
        raise InstructionError(f"no object in {phrase!r}")
    colours = [t for t in tokens[:-1] if t in COLOURS]
    label = tokens[-1]
    words = [t for t in tokens[:-1] if t not in COLOURS] + [r.strip() for r in relations]
    return LandmarkSpec(
        label=None if label == "object" else label,
        color="grey" if colours[:1] == ["gray"] else (colours[0] if colours else None),
        location=location,
        definite=definite,
        words=words,
    )


def _clause(text: str) -> tuple[str, LandmarkSpec] | None:
    match = re.match(rf"({_VERB_RE})\b\s*(.*)$", text)
    if match is None or not match.group(2):
        return None
    return _VERBS[match.group(1)], parse_object(match.group(2))


def _groups(text: str) -> list[list[tuple[str, str, LandmarkSpec]]]:
    """Ordered groups of (clause text, verb, landmark) for one sequential segment."""
    for pattern, reverse in ((_AFTER_YOU, True), (_BEFORE_YOU, False)):
        parts = pattern.split(text, maxsplit=1)
        if len(parts) == 2:
            first, second = (parts[1], parts[0]) if reverse else parts
            return _groups(first) + _groups(second)
    group = []
    for part in _AND_SPLIT.split(text):
        part = _LEADING.sub("", part.strip(" ,.")).strip()
        parsed = _clause(part)
        if parsed is not None:
            group.append((part, *parsed))
    return [group] if group else []


_PRONOUNS = frozenset({"it", "them", "there"})


def split_instruction(instruction: str) -> list[list[tuple[str, str, LandmarkSpec]]]:
    """All ordered groups of the instruction (see module docstring).

    A pronoun object ("pass through it") refers to the previous clause's landmark.
    """
    text = re.sub(r"\s+", " ", instruction.strip().lower()).rstrip(".!")
    groups: list[list[tuple[str, str, LandmarkSpec]]] = []
    for segment in _SEQ_SPLIT.split(text):
        if segment and segment.strip(" ,"):
            groups.extend(_groups(segment.strip(" ,")))
    previous: LandmarkSpec | None = None
    for group in groups:
        for i, (clause, verb, spec) in enumerate(group):
            if spec.label in _PRONOUNS and previous is not None:
                group[i] = (clause, verb, previous)
            previous = group[i][2]
    return groups


def front_point(pose: Pose, step: float) -> tuple[float, float]:
    return (pose.x + step * math.cos(pose.theta), pose.y + step * math.sin(pose.theta))


class RuleBasedPlanner:
    """Deterministic decomposition and verification, no LLM.

    Dynamic verification is robust to perception noise: a subtask is done only
    when ``evidence`` consecutive captures (the latest and the ones before it in
    H) all show a matching landmark at the cell now in front of the robot.
    ``evidence=1`` trusts a single capture (the "no-verification" ablation).
    """

    def __init__(self, step: float = 1.0, tau: float = 0.95, evidence: int = 2) -> None:
        if evidence < 1:
            raise ValueError(f"evidence must be >= 1, got {evidence}")
        self.step = step
        self.tau = tau
        self.evidence = evidence

    def decompose(self, instruction: str, hints: Retrieved) -> Plan:
        groups = split_instruction(instruction)
        if not groups:
            raise InstructionError(f"no navigable clause in instruction {instruction!r}")
        subtasks = [
            Subtask(index=0, text=text, verb=verb, landmark=spec, group=g)
            for g, group in enumerate(groups) for text, verb, spec in group
        ]
        for i, subtask in enumerate(subtasks):
            subtask.index = i
        return Plan(instruction=instruction, subtasks=subtasks)

    def matching(self, subtask: Subtask, landmarks: Sequence[Landmark]) -> list[Landmark]:
        spec = subtask.landmark
        return [lm for lm in landmarks if spec.accepts(lm.label, lm.color, lm.x, lm.y)]

    def verify(
        self, subtask: Subtask, description: SceneDescription, history: Sequence[StepRecord]
    ) -> Verification:
        """Done when a matching landmark is in the cell in front of the latest pose, in
        ``evidence`` consecutive captures."""
        pose = history[-1].outcome.pose if history else description.pose
        fx, fy = front_point(pose, self.step)
        found = self.matching(subtask, description.landmarks)
        phrase = subtask.landmark.phrase()
        if not found:
            return Verification(progress=0.0, done=False, evidence=f"no {phrase} in view")
        gap = min(math.hypot(lm.x - fx, lm.y - fy) for lm in found)
        if gap >= self.step / 2:
            # progress decays with the number of steps still needed to face the target
            progress = min(self.tau - 0.05, 1.0 / (1.0 + gap / self.step))
            return Verification(progress=round(progress, 6), done=False,
                                evidence=f"{phrase} {gap:.1f} m from the front")
        # ``description`` is the latest capture, the observation of history[-1]
        earlier = [s.observation for s in history[:-1]][-(self.evidence - 1):] \
            if self.evidence > 1 else []
        agreeing = 1 + sum(self._shows(subtask, obs, fx, fy) for obs in earlier)
        if agreeing < self.evidence:
            return Verification(progress=round(self.tau * agreeing / self.evidence, 6),
                                done=False, evidence=f"{phrase} in front, seen in {agreeing} "
                                                     f"of {self.evidence} captures")
        return Verification(progress=1.0, done=True,
                            evidence=f"facing the {phrase}, adjacent"
                                     + (f", in {agreeing} captures" if self.evidence > 1 else ""))

    def _shows(self, subtask: Subtask, obs: SceneDescription, fx: float, fy: float) -> bool:
        return any(math.hypot(lm.x - fx, lm.y - fy) < self.step / 2
                   for lm in self.matching(subtask, obs.landmarks))
