"""The LLM task planner: decomposition S = G_LLM(N | Θ_plan), verification φ_t = V(s_i, O_t, H_t).

Decomposition. The answer carries every :class:`~maconav.types.LandmarkSpec` field, and
its words are enums made from the instruction itself: labels (single words, or the
object categories it names, "swivel chair" from "swivel chair", "tv" from "television"),
colours, states ("switched-on" → "on"), descriptive words and anchors must occur in it;
a location, a relation or a kind of place only when the words that name it do ("left",
"window" for ``by_window``, "between", "door" …). The ``room`` is free text that must
occur in the instruction. A field the instruction gives nothing to fill (no state word,
no relation word, no room or door word) stays out of the schema, so BabyAI's prompts do
not grow. "May be done in any order with the previous subtask" is a
boolean, so groups are well ordered by construction. A subtask that names no landmark
(label "object", no colour, no place), a room the instruction does not name, or a
relation with the wrong number of anchors is an impossible answer.
A plan must also be grounded (:func:`~maconav.agents.llm.grounding.plan_problem`):
each subtask's words from one clause, every clause covered, none twice; where an
accepted plan differs from the rule parse is noted on its call record.

Verification combines the model with the rule-based planner's consistent-evidence
rule, which stays a guard against a model that calls a subtask done too early:

- ``done`` = the model says done **and** the evidence rule says done; a "done" the rule
  cannot see is ungrounded (re-asked, then the rule answers);
- a model that keeps saying "not done" while the rule sees the subtask done
  (``patience`` verifications in a row) leads nowhere: it is asked once more with that
  evidence, and if it still denies, the rule verifies that subtask alone (booked as
  ``guarded``);
- ``progress`` = 1 when done, else the smaller of the model's and the rule's;
- ``evidence`` that copies the prompt's example is not passed on (the call record notes
  it; the verdict stands, as the rule guards it);
- on a fall-back, or when the economy schedule skips the call (the rule says not
  done, so no answer could complete the subtask), the rule's verdict is returned.

>>> from maconav.llm.accounting import CallLedger
>>> from maconav.llm.testing import ScriptedBackend
>>> reply = ('{"subtasks": [{"with_previous": false, "verb": "go to", "label": "key", '
...          '"color": "none", "location": "none", "definite": false, "words": []}]}')
>>> planner = LLMPlanner(ScriptedBackend([reply]), CallLedger())
>>> [s.landmark.phrase() for s in planner.decompose("walk over to a key", []).subtasks]
['key']
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Sequence
from functools import lru_cache
from typing import Any, Literal

from pydantic import Field, create_model
from pydantic.json_schema import SkipJsonSchema

from maconav.agents.llm.asking import BENCH_AFTER, Asker
from maconav.agents.llm.grounding import COPIED, own_text, plan_differences, plan_problem
from maconav.agents.llm.prompts import (
    bullets,
    heading,
    landmark_text,
    load_prompt,
    point,
    subtask_text,
)
from maconav.agents.llm.schedule import Schedule
from maconav.agents.llm.schemas import Answer, Short, one_of
from maconav.agents.planner import COLOURS, RuleBasedPlanner, front_point
from maconav.agents.protocols import Retrieved
from maconav.agents.reading import PLACE_HEADS, tokens
from maconav.llm.accounting import CallLedger
from maconav.llm.backend import LLMBackend
from maconav.llm.types import Decoding, Message
from maconav.types import (
    PLACE_KINDS,
    AnchorSpec,
    LandmarkSpec,
    Plan,
    SceneDescription,
    StepRecord,
    Subtask,
    Verification,
)
from maconav.vocabulary import STATE_OF_WORD, STATE_WORDS, category_of, category_words

Verb = Literal["go to", "pass through", "find", "enter"]
#: Words that cannot be a landmark's category: function words and locations.
_NOT_LABELS = frozenset(
    "a an the and then to go walk head move get after before you your first next finally "
    "lastly that of at in on by into through over up it them there please now "
    "front behind left right".split())
#: The location enum value and the instruction word that licenses it.
_LOCATIONS = {"front": "front", "behind": "behind", "left": "left", "right": "right"}
_MAX_SUBTASKS = 10
#: Each relation and the instruction words that license it (any one of them).
_RELATION_WORDS = {
    "by_window": {"window", "windows"}, "against_wall": {"wall", "walls"},
    "in_corner": {"corner"}, "by_door": {"door"}, "by_doorway": {"doorway"},
    "next_to": {"next", "beside", "near", "by", "close", "nearest", "alongside"},
    "between": {"between"}, "opposite": {"opposite", "across", "facing", "faces"},
}
_ANCHORS = {"next_to": 1, "opposite": 1, "between": 2}
#: Each kind of place and the words that license it.
_PLACE_WORDS = {"door": {"door"}, "glass door": {"glass"}, "doorway": {"doorway"}}
#: Words that license a room (or region): its name, or a word that puts a thing in one.
_ROOM_WORDS = PLACE_HEADS | {"in", "into", "inside", "enter", "through", "of"}


class AnchorAnswer(Answer):
    label: str
    color: str = "none"


class SubtaskAnswer(Answer):
    with_previous: bool
    verb: Verb
    label: str
    color: str
    location: str
    definite: bool
    words: list[str]
    state: str = "none"
    relation: str = "none"
    anchors: list[AnchorAnswer] = Field(default_factory=list)
    room: Short = "none"
    place: str = "none"


class PlanAnswer(Answer):
    subtasks: list[SubtaskAnswer]


class VerifyAnswer(Answer):
    evidence: Short
    progress: Literal[0, 10, 20, 30, 40, 50, 60, 70, 80, 90, 100] = Field(
        description="percent complete")
    done: bool


def instruction_words(instruction: str) -> list[str]:
    """The distinct lower-case words of an instruction, in order (``gray`` read as ``grey``).

    >>> instruction_words("Go to the gray box, then go to the box")
    ['go', 'to', 'the', 'grey', 'box', 'then']
    """
    words = re.findall(r"[a-z]+", instruction.lower())
    return list(dict.fromkeys("grey" if w == "gray" else w for w in words))


def categories(instruction: str) -> list[str]:
    """The object categories an instruction names, as detector labels, in order.

    >>> categories("Walk past the television to the black swivel chairs")
    ['tv', 'swivel chair']
    """
    found: dict[str, None] = {}
    words = tokens(instruction)
    i = 0
    while i < len(words):
        n = next((n for n in (3, 2, 1) if len(words[i:i + n]) == n
                  and category_words(" ".join(words[i:i + n])) == " ".join(words[i:i + n])), 0)
        if n:
            gram = " ".join(words[i:i + n])
            found.setdefault(category_of(gram) or gram)
        i += n or 1
    return list(found)


def _labels(instruction: str) -> list[str]:
    words = instruction_words(instruction)
    singles = [w for w in words if w not in _NOT_LABELS and w not in COLOURS]
    return list(dict.fromkeys(["object", *categories(instruction), *singles]))


@lru_cache(maxsize=64)
def plan_answer_model(instruction: str) -> type[PlanAnswer]:
    """The decomposition schema for ``instruction``."""
    words = instruction_words(instruction)
    present = set(words) | {STATE_OF_WORD.get(w, w) for w in tokens(instruction)}
    labels = _labels(instruction)
    colours = ["none", *(w for w in words if w in COLOURS)]
    locations = ["none", *(loc for loc, word in _LOCATIONS.items() if word in words)]
    states = ["none", *(s for s in STATE_WORDS if s in present)]
    relations = ["none", *(r for r, licence in _RELATION_WORDS.items() if licence & present)]
    places = ["none", *(["room", "region"] if present & _ROOM_WORDS else []),
              *(p for p in PLACE_KINDS if p in _PLACE_WORDS and _PLACE_WORDS[p] & present)]
    descriptive: Any = list[one_of(words)]  # type: ignore[misc]
    anchor = create_model("AnchorAnswer", __base__=AnchorAnswer,
                          label=(one_of(labels[1:]), ...), color=(one_of(colours), "none"))
    anchors: Any = list[anchor]  # type: ignore[valid-type]
    # a field the instruction gives nothing to fill stays out of the schema (small prompts)
    fields: dict[str, Any] = {
        "state": (one_of(states), "none"), "relation": (one_of(relations), "none"),
        "anchors": (anchors, Field(default_factory=list, max_length=2)),
        "room": (Short, "none"), "place": (one_of(places), "none")}
    unused = {"state": len(states) == 1, "relation": len(relations) == 1,
              "anchors": not set(relations) & set(_ANCHORS), "room": len(places) == 1,
              "place": len(places) == 1}
    hidden: Any = SkipJsonSchema[Literal["none"]]  # type: ignore[misc]
    no_anchors: Any = SkipJsonSchema[list[AnchorAnswer]]
    for name in [n for n, skip in unused.items() if skip]:
        fields[name] = (hidden, "none") if name != "anchors" else \
            (no_anchors, Field(default_factory=list, max_length=0))
    subtask = create_model(
        "SubtaskAnswer", __base__=SubtaskAnswer,
        label=(one_of(labels), Field(description="the landmark's category")),
        color=(one_of(colours), ...),
        location=(one_of(locations), Field(description="relative to the start pose")),
        words=(descriptive, Field(max_length=3)),
        **fields,
    )
    subtasks: Any = list[subtask]  # type: ignore[valid-type]
    return create_model("PlanAnswer", __base__=PlanAnswer,
                        subtasks=(subtasks, Field(min_length=1, max_length=_MAX_SUBTASKS)))


def _normal(text: str) -> str:
    return " ".join(tokens(text.replace("'s ", " ")))


def _impossible(instruction: str) -> Callable[[PlanAnswer], str | None]:
    """The check of a decomposition of ``instruction`` (see the module docstring)."""
    said = f" {_normal(instruction)} "

    def check(answer: PlanAnswer) -> str | None:
        for i, s in enumerate(answer.subtasks):
            if s.label == "object" and s.color == "none" and s.place == "none":
                return (f"subtask {i} names no landmark: give the label or the colour of what "
                        "the robot must reach, or the place")
            room = _normal(s.room)
            if s.room != "none" and (not room or f" {room} " not in said):
                return (f"subtask {i}: room {s.room!r} is not in the instruction; give the "
                        "room's name as the instruction writes it, or \"none\"")
            if len(s.anchors) != _ANCHORS.get(s.relation, 0):
                return (f"subtask {i}: relation {s.relation!r} takes "
                        f"{_ANCHORS.get(s.relation, 0)} anchors, not {len(s.anchors)}")
        return None

    return check


def _none(value: str) -> str | None:
    return None if value in ("none", "") else value


def to_plan(instruction: str, answer: PlanAnswer) -> Plan:
    """Number the subtasks and turn ``with_previous`` flags into ordered groups."""
    subtasks = []
    group = -1
    for i, s in enumerate(answer.subtasks):
        group += not (s.with_previous and i > 0)
        place = _none(s.place)
        label = None if s.label == "object" else s.label
        if place is not None:
            label = "door" if place in ("door", "glass door") else None
        spec = LandmarkSpec(label=label, color=_none(s.color), location=_none(s.location),
                            definite=s.definite, words=list(dict.fromkeys(s.words)),
                            state=_none(s.state), relation=_none(s.relation),
                            anchors=[AnchorSpec(label=a.label, color=_none(a.color))
                                     for a in s.anchors],
                            room=_none(_normal(s.room)), place=place)
        article = "the" if s.definite else "a"
        subtasks.append(Subtask(index=i, text=f"{s.verb} {article} {landmark_text(spec)}",
                                verb=s.verb, landmark=spec, group=group))
    return Plan(instruction=instruction, subtasks=subtasks)


class LLMPlanner:
    """Planner protocol over a model, with ``fallback`` for decomposition and as the guard
    of verification (see the module docstring)."""

    def __init__(self, backend: LLMBackend, ledger: CallLedger,
                 fallback: RuleBasedPlanner | None = None, *, max_reasks: int = 2,
                 schedule: Schedule | str = Schedule.PAPER,
                 decoding: Decoding | None = None, patience: int = 2) -> None:
        self.fallback = fallback or RuleBasedPlanner()
        self.schedule = Schedule(schedule)
        self.asker = Asker(backend, ledger, "planner", max_reasks, decoding,
                           bench_after=BENCH_AFTER)
        self.patience = patience
        self._denied: tuple[int, int] = (-1, 0)  # (subtask, verifications denied in a row)
        self._guarded: set[int] = set()

    def decompose(self, instruction: str, hints: Retrieved) -> Plan:
        lessons = [f"{e.cause}; instead of {e.a_err}: {e.a_corr}" for e, _ in hints]
        messages = load_prompt("planner_decompose").render(instruction=instruction,
                                                           hints=bullets(lessons))
        output = plan_answer_model(instruction)
        self._denied, self._guarded = (-1, 0), set()
        impossible = _impossible(instruction)
        answer = self.asker.ask(messages, output, ground=lambda a: impossible(a) or (
            plan_problem(instruction, to_plan(instruction, a))))
        if answer is None:
            return self.fallback.decompose(instruction, hints)
        plan = to_plan(instruction, answer)
        differences = plan_differences(instruction, plan)
        if differences:
            self.asker.annotate("differs from the rule parse: " + "; ".join(differences))
        return plan

    def verify(self, subtask: Subtask, description: SceneDescription,
               history: Sequence[StepRecord]) -> Verification:
        guard = self.fallback.verify(subtask, description, history)
        if subtask.index in self._guarded or (self.schedule is Schedule.ECONOMY
                                              and not guard.done):
            self.asker.cached()
            return guard
        messages = self.messages(subtask, description, history, guard)
        index, denied = self._denied
        if guard.done and index == subtask.index and denied >= self.patience:
            if denied > self.patience:  # told once with the evidence, and still denying
                self._guarded.add(subtask.index)
                self.asker.guarded(f"s{subtask.index}: the model denied {denied} times in a "
                                   f"row what the evidence rule sees ({guard.evidence}); "
                                   "the rule verifies this subtask")
                return guard
            messages.append(Message.user(
                f"You have said 'not done' {denied} times in a row, while the evidence "
                f"shows the subtask done: {guard.evidence}. Unless the scene contradicts "
                "that, answer done."))

        def grounded(answer: VerifyAnswer) -> str | None:
            if answer.done and not guard.done:
                return f"'done' needs evidence the robot can see, and it shows: {guard.evidence}"
            return None

        answer = self.asker.ask(messages, VerifyAnswer, ground=grounded)
        if answer is None:
            return guard
        if guard.done and not answer.done:
            self._denied = (subtask.index, denied + 1 if index == subtask.index else 1)
        else:
            self._denied = (-1, 0)
        done = answer.done and guard.done
        evidence = own_text("planner_verify", answer, "evidence")
        if evidence is None:
            self.asker.annotate("the evidence copies the prompt's example; the verdict is kept")
        return Verification(progress=1.0 if done else min(answer.progress / 100, guard.progress),
                            done=done, evidence=f"{evidence or COPIED} (rule: {guard.evidence})")

    def messages(self, subtask: Subtask, description: SceneDescription,
                 history: Sequence[StepRecord], guard: Verification) -> list[Message]:
        """The verification prompt (public so that tests and tools can read it)."""
        pose = history[-1].outcome.pose if history else description.pose
        last = (f"{history[-1].action.value} → {history[-1].outcome.status.value}"
                if history else "none yet")
        step = self.fallback.step
        fx, fy = front_point(pose, step)
        matches = [f"{lm.phrase()} at {point(lm.x, lm.y)}, {lm.distance:.1f} m"
                   for lm in self.fallback.matching(subtask, description.landmarks)]
        return load_prompt("planner_verify").render(
            subtask=subtask_text(subtask), position=point(pose.x, pose.y),
            heading=heading(pose), last_action=last, scene=description.to_text(),
            front=_cell(description, fx, fy, step), matches=bullets(matches),
            rule=f"{'done' if guard.done else 'not done'} ({guard.evidence})")


def _cell(description: SceneDescription, x: float, y: float, step: float) -> str:
    """What the description holds at (x, y)."""
    def near(p: tuple[float, float]) -> bool:
        return math.hypot(p[0] - x, p[1] - y) < step / 2

    things = [lm.phrase() for lm in description.landmarks if near((lm.x, lm.y))]
    if things:
        return ", ".join(things)
    if any(near(p) for p in description.obstacles):
        return "a wall or obstacle"
    if any(near(p) for p in description.free_space):
        return "free floor"
    return "not seen"
