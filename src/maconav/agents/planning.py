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
from maconav.agents.qualifiers import Evidence, SeenCells
from maconav.phrases import PhraseError, RegionRef, parse_object_phrase, parse_region_phrase
from maconav.types import (
    AnchorSpec,
    Landmark,
    LandmarkSpec,
    Plan,
    Pose,
    SceneDescription,
    StepRecord,
    Subtask,
    Verification,
)
from maconav.vocabulary import COLOUR_SYNONYMS, ORDINALS, VERBS
from maconav.vocabulary import COLOURS as VOCAB_COLOURS


class InstructionError(ValueError):
    """The instruction has no clause the planner can turn into a subtask."""


COLOURS = frozenset(VOCAB_COLOURS) | frozenset(COLOUR_SYNONYMS)
_LOCATIONS = {
    "in front of you": "front",
    "behind you": "behind",
    "on your left": "left",
    "on your right": "right",
}
_VERB_RE = "|".join(sorted((re.escape(v) for v in VERBS), key=len, reverse=True))
_ORDINAL_RE = "|".join(ORDINALS)
_ADVERBS = (rf"(?:{_ORDINAL_RE}|then|next(?! to\b)|finally|lastly|afterwards|after that|and|now|"
            rf"please|start by|begin by|once you are there|when you get there|from there)")
#: Sequence markers between clauses.
_SEQ_SPLIT = re.compile(
    rf",?\s*\b(?:and\s+)?(?:then|after that|afterwards|finally|lastly|next(?! to\b))\b\s*,?"
    rf"|;|\.\s+|,\s*(?=(?:{_ADVERBS}\b[\s,]*)*(?:{_VERB_RE})\b)"
)
_LEADING = re.compile(rf"^(?:{_ADVERBS}\b[\s,]*)+")
_AND_SPLIT = re.compile(rf"\s+and\s+(?=(?:{_VERB_RE})\b)")
_AFTER_YOU = re.compile(r"\s+after you\s+")
_BEFORE_YOU = re.compile(r"\s+before you\s+")
#: "Your first stop is X" / "your final stop is X" read as "go to X".
_STOP_IS = re.compile(r"\byour (?:\w+ )?stop is\b")
_RELATION = re.compile(
    r"\s+(?=(?:by|near|next to|against|between|beside|behind|in front of|on|in|at|under|"
    r"across from|opposite|with)\s)"
)
_ARTICLES = {"the": True, "a": False, "an": False}
#: Words that end the name of a room or an area ("the print room", "the aisle").
_PLACE_HEADS = frozenset(
    "room office kitchen bedroom bathroom hallway corridor lobby reception gym laboratory "
    "lab studio study hall aisle passage area lounge".split())
_PLACE_VERBS = frozenset({"enter", "pass through"})
_PRONOUNS = frozenset({"it", "them", "there"})
#: Steps apart that make two refusals of one undecided candidate two visits.
_REVISIT = 5


def _babyai_object(text: str, phrase: str) -> LandmarkSpec:
    """BabyAI's object phrase: ``[the|a] [colour] type [relation…] [location]``."""
    location = None
    for form, loc in _LOCATIONS.items():
        if text.endswith(" " + form):
            location, text = loc, text[: -len(form) - 1]
            break
    head, *relations = _RELATION.split(text, maxsplit=1)
    tokens = head.split()
    definite = True
    if tokens and tokens[0] in _ARTICLES:
        definite = _ARTICLES[tokens.pop(0)]
    if not tokens:
        raise InstructionError(f"no object in {phrase!r}")
    colours = [COLOUR_SYNONYMS.get(t, t) for t in tokens[:-1] if t in COLOURS]
    label = tokens[-1]
    words = [t for t in tokens[:-1] if t not in COLOURS] + [r.strip() for r in relations]
    return LandmarkSpec(label=None if label == "object" else label,
                        color=colours[0] if colours else None, location=location,
                        definite=definite, words=words)


def _place(ref: RegionRef) -> LandmarkSpec:
    if ref.kind in ("room", "region"):
        return LandmarkSpec(place=ref.kind, room=ref.name)
    room = ref.other or ref.name or None
    return LandmarkSpec(label="door" if ref.kind != "doorway" else None, place=ref.kind,
                        room=room, words=[ref.phrase()])


def parse_object(phrase: str, verb: str = "go to") -> LandmarkSpec:
    """Parse a landmark phrase into a LandmarkSpec.

    Indoor phrases follow :mod:`maconav.phrases` ("the switched-off black printer
    against the wall in the print room"; unknown modifiers are skipped), places become
    ``place`` specs ("the kitchen", "the door into the office"), and anything else is
    read as BabyAI's ``the red ball on your left``.

    >>> spec = parse_object("the black swivel chair by the window")
    >>> spec.label, spec.color, spec.relation
    ('swivel chair', 'black', 'by_window')
    >>> parse_object("the kitchen", "enter").place
    'room'
    """
    text = " ".join(phrase.strip(" ,.").lower().split())
    body = re.sub(r"^(?:the|a|an)\s+", "", text)
    head = re.split(r" (?:between|by|along|of|behind|into|to|in|next to|near) ", body)[0]
    if body in _PRONOUNS:
        return LandmarkSpec(label=body)
    via = re.fullmatch(r"(.+?) (?:through|via) the (glass door|door|doorway)", body)
    if via is not None and verb in _PLACE_VERBS:  # "enter the lab through the glass door"
        return _place(RegionRef(via.group(2), re.sub(r"^the ", "", via.group(1))))
    looks_like_place = verb in _PLACE_VERBS or head.rpartition(" ")[2] in _PLACE_HEADS
    if looks_like_place or re.match(
            r"(?:glass door|door|doorway) (?:into|to|of|leading|between) ", body):
        region = parse_region_phrase(text)
        if region is not None and (looks_like_place or region.kind not in ("room", "region")):
            return _place(region)
    try:
        ref = parse_object_phrase(text, strict=False)
    except PhraseError:
        return _babyai_object(text, phrase)
    return LandmarkSpec(
        label=ref.category, color=ref.color, state=ref.state, relation=ref.relation,
        anchors=[AnchorSpec(label=a.category, color=a.color) for a in ref.anchors],
        room=ref.room, definite=not text.startswith(("a ", "an ")),
        words=[ref.material] if ref.material else [])


def _clause(text: str) -> tuple[str, LandmarkSpec] | None:
    match = re.match(rf"({_VERB_RE})\b\s*(.*)$", text)
    if match is None or not match.group(2):
        return None
    verb = VERBS[match.group(1)]
    return verb, parse_object(match.group(2), verb)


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


def split_instruction(instruction: str) -> list[list[tuple[str, str, LandmarkSpec]]]:
    """All ordered groups of the instruction (see module docstring).

    A pronoun object ("pass through it") refers to the previous clause's landmark.
    """
    text = re.sub(r"\s+", " ", instruction.strip().lower()).rstrip(".!")
    text = _STOP_IS.sub("go to", text)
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
        self._seen = SeenCells(step)
        self._refused: dict[tuple[int, tuple[int, int]], list[int]] = {}

    def decompose(self, instruction: str, hints: Retrieved) -> Plan:
        self._refused = {}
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
        return [lm for lm in landmarks if spec.accepts(lm.label, lm.color, lm.x, lm.y, lm.state)]

    def verify(
        self, subtask: Subtask, description: SceneDescription, history: Sequence[StepRecord]
    ) -> Verification:
        """Done when a matching landmark is in the cell in front of the latest pose, in
        ``evidence`` consecutive captures, and its relation (if any) is not contradicted
        by what the capture shows around it. A door to pass through is done when the robot
        stands in it; rooms, regions and open doorways are not observable to rules."""
        pose = history[-1].outcome.pose if history else description.pose
        spec = subtask.landmark
        if spec.place is not None:
            return self._verify_place(subtask, description, history, pose)
        fx, fy = front_point(pose, self.step)
        found = self.matching(subtask, description.landmarks)
        phrase = spec.phrase()
        if (spec.relation is not None or spec.room is not None or spec.state is not None) \
                and found:
            found, why = self._qualified(subtask, description, history, found, (fx, fy))
            if not found:
                return Verification(progress=0.0, done=False, evidence=why)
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

    def _qualified(self, subtask: Subtask, description: SceneDescription,
                   history: Sequence[StepRecord], found: list[Landmark],
                   front: tuple[float, float]) -> tuple[list[Landmark], str]:
        """The candidates whose relation and room hold on everything seen so far
        (:mod:`maconav.agents.qualifiers`); one still undecided is kept only when no
        other candidate of the phrase has been seen, and never if a verified one has."""
        spec = subtask.landmark
        evidence = Evidence(self._seen.from_history(history, description))
        around = evidence.around
        verdicts = {id(lm): evidence.qualifiers(spec, around.cell(lm.x, lm.y), lm.state)
                    for lm in found}
        kept = [lm for lm in found if verdicts[id(lm)] is True]
        if kept:
            return kept, ""
        open_ = [lm for lm in found if verdicts[id(lm)] is None]
        if not open_:
            return [], f"a {spec.label} in view, but what is seen around it contradicts " \
                       f"'{spec.phrase()}'"
        mine = set().union(*(around.footprint(around.cell(lm.x, lm.y)) for lm in open_))
        rivals = [c for c, (label, color) in around.things.items()
                  if c not in mine and spec.matches(label, color)
                  and evidence.qualifiers(spec, c, spec.state) is not False]
        facing = {around.cell(*front)}
        if rivals:
            # Facing it again on a later visit: the executor came back because nothing
            # better was left to look at; take it.
            now = len(history)
            key = (subtask.index, min(facing))
            earlier = self._refused.setdefault(key, [])
            if not any(t < now - _REVISIT for t in earlier):
                earlier.append(now)
                return [], f"{len(open_)} {spec.label} in view that may be " \
                           f"'{spec.phrase()}', but so may another one seen; not decided yet"
        return open_, ""

    def _verify_place(self, subtask: Subtask, description: SceneDescription,
                      history: Sequence[StepRecord], pose: Pose) -> Verification:
        """Standing in the place: on a cell known to be it (rooms from the seen map,
        regions by geometry, doors and doorways joining the named rooms). A door whose
        rooms cannot be told yet does, once no other door has been seen; a place rules
        cannot tell at all passes, saying so."""
        spec = subtask.landmark
        evidence = Evidence(self._seen.from_history(history, description))
        here = evidence.around.cell(pose.x, pose.y)
        cells = evidence.place_cells(spec)
        if cells is None:
            if spec.label is None:
                return Verification(progress=1.0, done=True,
                                    evidence=f"the {spec.place} '{spec.phrase()}' is not "
                                             f"observable to rules; left to the next "
                                             f"target's route")
            captures = [description, *(s.observation for s in history[-3:-1])]
            if any(math.hypot(lm.x - pose.x, lm.y - pose.y) < self.step / 2
                   for obs in captures for lm in self.matching(subtask, obs.landmarks)):
                return Verification(progress=1.0, done=True,
                                    evidence=f"standing in the {spec.place}")
            return Verification(progress=0.0, done=False, evidence=f"not in a {spec.place} yet")
        if here in cells[0]:
            return Verification(progress=1.0, done=True,
                                evidence=f"standing in the {spec.phrase()}")
        return Verification(progress=0.0, done=False,
                            evidence=f"not in the {spec.phrase()} yet")

    def _shows(self, subtask: Subtask, obs: SceneDescription, fx: float, fy: float) -> bool:
        return any(math.hypot(lm.x - fx, lm.y - fy) < self.step / 2
                   for lm in self.matching(subtask, obs.landmarks))
