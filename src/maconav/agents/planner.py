"""The rule-based task planner: instruction → landmark-centred subtasks, and verification.

Decomposition reads clauses with :mod:`maconav.agents.reading` (landmark mentions
from the object lexicon, whatever the verbs are) and orders them as BabyAI's grammar
does: ``then`` and ``after you`` order clauses, ``and`` joins clauses that may be done
in any order; any other separator (a comma, a full stop, "finally", …) orders them.

>>> plan = RuleBasedPlanner().decompose(
...     "go to the red ball and go to a key after you go to the grey door", [])
>>> [(s.group, s.landmark.phrase()) for s in plan.subtasks]
[(0, 'grey door'), (1, 'red ball'), (1, 'key')]
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from maconav.agents.protocols import Retrieved
from maconav.agents.qualifiers import Evidence, SeenCells
from maconav.agents.reading import Clause, read_clauses, read_landmark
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
from maconav.vocabulary import COLOUR_SYNONYMS
from maconav.vocabulary import COLOURS as VOCAB_COLOURS


class InstructionError(ValueError):
    """The instruction has no clause the planner can turn into a subtask."""


COLOURS = frozenset(VOCAB_COLOURS) | frozenset(COLOUR_SYNONYMS)
#: Steps apart that make two refusals of one undecided candidate two visits.
_REVISIT = 5


def parse_object(phrase: str, verb: str = "go to") -> LandmarkSpec:
    """Parse a landmark phrase into a LandmarkSpec (:func:`maconav.agents.reading.read_landmark`).

    Indoor phrases follow :mod:`maconav.phrases` ("the switched-off black printer
    against the wall in the print room"; unknown modifiers are skipped), places become
    ``place`` specs ("the kitchen", "the door into the office"), and BabyAI's phrases
    read as before ("the red ball on your left").

    >>> spec = parse_object("the black swivel chair by the window")
    >>> spec.label, spec.color, spec.relation
    ('swivel chair', 'black', 'by_window')
    >>> parse_object("the kitchen", "enter").place
    'room'
    """
    spec = read_landmark(phrase, verb)
    if spec is None:
        raise InstructionError(f"no landmark in {phrase!r}")
    return spec


def _groups(clauses: list[Clause]) -> list[list[Clause]]:
    """Ordered groups of clauses joined by "and", "after you" or "before you"."""
    for k, clause in enumerate(clauses[1:], start=1):
        if clause.join in ("after", "before"):
            first, second = clauses[:k], clauses[k:]
            if clause.join == "after":
                first, second = second, first
            return _groups(first) + _groups(second)
    return [clauses] if clauses else []


def split_instruction(instruction: str) -> list[list[tuple[str, str, LandmarkSpec]]]:
    """All ordered groups of the instruction, as (clause text, verb, landmark).

    Clauses come from :func:`maconav.agents.reading.read_clauses`; a clause joined to
    the previous one by any separator but a plain "and" (or "after you" / "before you")
    starts a new sequential segment.
    """
    segments: list[list[Clause]] = []
    for clause in read_clauses(instruction):
        if clause.join in ("first", "then") or not segments:
            segments.append([clause])
        else:
            segments[-1].append(clause)
    return [[(c.text, c.verb, c.spec) for c in group]
            for segment in segments for group in _groups(segment)]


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
