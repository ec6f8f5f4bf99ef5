"""Grounding checks: is a schema-valid answer supported by what the agent can see?

A JSON grammar makes every answer *possible* (its ids and words are offered ones);
these checks ask whether it is *grounded*: a plan whose subtasks come from the
instruction's clauses, an observer target that is a detection of the sought
landmark, a summary that names only detected things, an executor move that goes
somewhere. Each check returns None for a grounded answer, else the reason, which
goes back to the model in a re-ask (:class:`~maconav.agents.llm.asking.Asker`) and
is counted as ``rejected``. They read the agent's inputs only, never the simulator.

>>> from maconav.types import LandmarkSpec, Plan, Subtask
>>> def plan(*specs):
...     return Plan(instruction="", subtasks=[Subtask(index=i, text="", landmark=s, group=i)
...                                           for i, s in enumerate(specs)])
>>> instruction = "go to the grey box, then go to the purple ball"
>>> plan_problem(instruction, plan(LandmarkSpec(label="box", color="purple")))
"subtask 0 (purple box): its words 'purple', 'box' never occur together in one clause; \
the clauses are: 'go to the grey box'; 'go to the purple ball'"
>>> plan_problem(instruction, plan(LandmarkSpec(label="box", color="grey"),
...                                LandmarkSpec(label="ball", color="purple"))) is None
True
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from functools import cache
from typing import Any

from pydantic import BaseModel

from maconav.agents.llm.prompts import load_prompt
from maconav.agents.planner import split_instruction
from maconav.llm.schema import example_strings
from maconav.types import Landmark, LandmarkSpec, Plan, Subtask
from maconav.vocabulary import COLOUR_SYNONYMS, COLOURS, NOUNS

#: BabyAI's object types: words of its instruction grammar, as the vocabulary's nouns are.
_BABYAI_TYPES = ("ball", "box", "key", "door")
_PLURALS = {"box": "boxes"}


def _object_words() -> frozenset[str]:
    words = set(_BABYAI_TYPES) | {_PLURALS.get(t, t + "s") for t in _BABYAI_TYPES}
    for noun in NOUNS.values():
        words.update(noun.words.lower().split())
        words.update(noun.plural.lower().split())
    return frozenset(words)


#: Words that name a kind of thing or a colour: what a summary may only say of detections.
OBJECT_WORDS = _object_words()
COLOUR_WORDS = frozenset(COLOURS) | frozenset(COLOUR_SYNONYMS)


def words_of(text: str) -> list[str]:
    """Lower-case words, ``gray`` read as ``grey``.

    >>> words_of("A Gray box!")
    ['a', 'grey', 'box']
    """
    return [COLOUR_SYNONYMS.get(w, w) for w in re.findall(r"[a-z]+", text.lower())]


# -- the planner ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Clause:
    """One navigable clause of the instruction, as the rule parse reads it."""

    text: str
    words: frozenset[str]
    spec: LandmarkSpec


def clauses(instruction: str) -> list[Clause]:
    """The instruction's navigable clauses, in the rule parse's order."""
    # a pronoun clause ("pass through it") holds its antecedent's words through its spec
    return [Clause(text, frozenset(words_of(text)) | frozenset(spec_words(spec)), spec)
            for group in split_instruction(instruction) for text, _, spec in group]


def spec_words(spec: LandmarkSpec) -> list[str]:
    """The instruction words a landmark was read from: colour, label, location, the
    descriptive words, room and anchors (a label of several words counts each)."""
    out = [spec.color or "", *(spec.label or "").split(), spec.location or ""]
    out += [w for phrase in spec.words for w in words_of(phrase)]
    out += words_of(spec.room or "")
    for anchor in spec.anchors:
        out += [*(anchor.label or "").split(), anchor.color or ""]
    return [COLOUR_SYNONYMS.get(w, w) for w in dict.fromkeys(out) if w and w != "object"]


def plan_problem(instruction: str, plan: Plan) -> str | None:
    """Each subtask's words from one clause, each clause covered, no subtask twice."""
    found = clauses(instruction)
    if not found:  # the rules see nothing navigable: nothing to hold the plan against
        return None
    used: dict[int, int] = {}
    for subtask in plan.subtasks:
        words = spec_words(subtask.landmark)
        fits = [i for i, c in enumerate(found) if words and set(words) <= c.words]
        if not fits:
            listed = "; ".join(f"'{c.text}'" for c in found)
            said = ", ".join(f"'{w}'" for w in words) or "nothing"
            return (f"subtask {subtask.index} ({subtask.landmark.phrase()}): its words {said} "
                    f"never occur together in one clause; the clauses are: {listed}")
        free = [i for i in fits if i not in used]
        if not free:
            return (f"subtask {subtask.index} ({subtask.landmark.phrase()}) repeats the clause "
                    f"'{found[fits[0]].text}', which subtask {used[fits[0]]} already covers")
        used[free[0]] = subtask.index
    missing = [c.text for i, c in enumerate(found) if i not in used]
    if missing:
        return (f"the plan has no subtask for the clause{'s' if len(missing) > 1 else ''} "
                + "; ".join(f"'{m}'" for m in missing) + ": one subtask per clause")
    return None


def plan_differences(instruction: str, plan: Plan) -> list[str]:
    """Where a grounded plan differs from the rule parse (order, grouping, landmarks)."""
    found = clauses(instruction)
    rules = [c.spec.phrase() for c in found]
    mine = [s.landmark.phrase() for s in plan.subtasks]
    out = []
    if len(mine) != len(rules):
        out.append(f"{len(mine)} subtasks, the rules {len(rules)}")
    for i, (a, b) in enumerate(zip(mine, rules, strict=False)):
        if a != b:
            out.append(f"subtask {i}: {a!r}, the rules {b!r}")
    return out


# -- the observer -----------------------------------------------------------------------------


def _fits(spec: LandmarkSpec, landmark: Landmark) -> bool:
    return spec.accepts(landmark.label, landmark.color, landmark.x, landmark.y, landmark.state)


def target_problem(target: int, detections: Sequence[Landmark],
                   subtask: Subtask | None) -> str | None:
    """The chosen detection is one of the sought landmark; -1 only when none is."""
    if subtask is None:
        return None
    spec = subtask.landmark
    if spec.place is not None:  # a room or a doorway: the detections do not decide it
        return None
    matching = [i for i, lm in enumerate(detections) if _fits(spec, lm)]
    wanted = spec.phrase()
    if target >= 0 and target not in matching:
        which = (f"detection{'s' if len(matching) > 1 else ''} "
                 + ", ".join(f"[{i}]" for i in matching) if matching else "-1 (none fits)")
        return (f"detection [{target}] is a {detections[target].phrase()}, not the {wanted} "
                f"the subtask looks for: choose {which}")
    if target < 0 and matching:
        return (f"detection [{matching[0]}] is a {detections[matching[0]].phrase()}, which fits "
                f"the {wanted} the subtask looks for: choose it, not -1")
    return None


def summary_problem(summary: str, detections: Iterable[Landmark]) -> str | None:
    """The summary names no kind of thing and no colour that was not detected."""
    seen: set[str] = set()
    for landmark in detections:
        seen.update(words_of(landmark.phrase()))
        seen.update(words_of(landmark.state or ""))
    seen |= {_PLURALS.get(w, w + "s") for w in seen}
    said = words_of(summary)
    extra = [w for w in dict.fromkeys(said) if w in OBJECT_WORDS | COLOUR_WORDS and w not in seen]
    if extra:
        listed = ", ".join(f"'{w}'" for w in extra)
        return (f"the summary mentions {listed}, which no detection shows: describe only the "
                "listed detections")
    return None


# -- copies of the prompt's example --------------------------------------------------------


@cache
def example_answer(prompt: str) -> dict[str, str]:
    """The free-text fields of the example reply in prompt ``prompt``'s system part."""
    return example_strings(load_prompt(prompt).system)


def copied(value: str, example: str) -> bool:
    """Does ``value`` repeat ``example`` (word for word, or its placeholder text)?

    >>> copied("<why this vertex>", "<why this vertex, in a few words>")
    True
    """
    said = " ".join(words_of(value))
    return bool(said) and (said == " ".join(words_of(example))
                           or ("<" in value and said in " ".join(words_of(example))))


def copies(example: Mapping[str, str], data: Any) -> list[str]:
    """The free-text fields of ``data`` (a reply's JSON, nested fields too) that copy
    ``example`` (a prompt's example reply, field by field)."""
    out: list[str] = []

    def visit(name: str, value: Any) -> None:
        if isinstance(value, dict):
            for key, item in value.items():
                visit(key, item)
        elif isinstance(value, list):
            for item in value:
                visit(name, item)
        elif isinstance(value, str) and name in example and copied(value, example[name]):
            out.append(name)

    visit("", data)
    return list(dict.fromkeys(out))


def copied_fields(prompt: str, answer: BaseModel) -> list[str]:
    """The free-text fields of ``answer`` that copy prompt ``prompt``'s example."""
    return copies(example_answer(prompt), answer.model_dump())


def copy_problem(prompt: str, answer: BaseModel) -> str | None:
    copied = copied_fields(prompt, answer)
    if copied:
        return (f"{', '.join(copied)} repeats the prompt's example word for word: say what "
                "this situation shows")
    return None


#: What stands for a free-text field that copied the prompt's example (see :func:`own_text`).
COPIED = "(the model copied the prompt's example)"


def own_text(prompt: str, answer: BaseModel, field: str) -> str | None:
    """``answer``'s free-text ``field``, or None when it copies prompt ``prompt``'s example.

    For answers whose decision is grounded by other checks (the executor's vertex, the
    verifier's verdict) and whose text only explains it: the decision is used, a copied
    explanation is not passed on as the model's.
    """
    return None if field in copied_fields(prompt, answer) else str(getattr(answer, field))
