"""Referring expressions: the phrases instructions use for objects and places, written
and read back.

An object phrase is ``the [state] [colour] [material] <category> [relation] [in the
<room>]``; the relation is ``by the window``, ``against the wall``, ``in the corner``,
``by the door``, ``by the doorway``, ``next to <anchor>`` / ``beside <anchor>``,
``between the two <plural>`` or ``between <anchor> and <anchor>``, and an anchor is
``the [colour] <category>``. A place phrase names a room or a declared region ("the
kitchen", "the aisle between the desks") or a doorway ("the glass door of the meeting
room", "the doorway into the kitchen", "the door between the hall and the bedroom").

This module knows words only (:mod:`maconav.vocabulary`); what a phrase *means* in a
scene is ``maconav.scenes.refer``. Both the instruction generator and the rule-based
planner use it, so what one writes the other reads.

>>> ObjectRef("swivel chair", color="black", relation="by_window").phrase()
'the black swivel chair by the window'
>>> parse_object_phrase("the switched-on TV against the wall in the living room")
ObjectRef(category='tv', color=None, material=None, state='on', relation='against_wall', \
anchors=(), room='living room')
>>> parse_region_phrase("the doorway between the hallway and the kitchen")
RegionRef(kind='doorway', name='hallway', other='kitchen', preposition='into')
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, field

from maconav.vocabulary import (
    COLOUR_SYNONYMS,
    COLOURS,
    DOOR_KINDS,
    MATERIALS,
    NEXT_TO_WORDS,
    NOUNS,
    RELATION_WORDS,
    STATE_OF_WORD,
    STATE_WORDS,
    category_of,
    category_words,
)

SIMPLE_RELATIONS = tuple(RELATION_WORDS)


class PhraseError(ValueError):
    """A phrase outside the referring-expression grammar."""


def _words(name: str) -> str:
    return NOUNS[name].words


@dataclass(frozen=True)
class Anchor:
    """``the [colour] <category>``: the object a relation is anchored on."""

    category: str
    color: str | None = None

    def phrase(self) -> str:
        return " ".join(w for w in ("the", self.color, _words(self.category)) if w)


@dataclass(frozen=True)
class ObjectRef:
    """A description of an object; it may fit one object of a scene, several or none."""

    category: str
    color: str | None = None
    material: str | None = None
    state: str | None = None
    relation: str | None = None
    anchors: tuple[Anchor, ...] = field(default=())
    room: str | None = None

    def phrase(self, variant: int = 0) -> str:
        """The English phrase; ``variant`` picks among synonyms ("next to" / "beside")."""
        head = [STATE_WORDS[self.state] if self.state else None, self.color, self.material,
                _words(self.category)]
        text = " ".join(["the", *(w for w in head if w)])
        if self.relation in RELATION_WORDS:
            forms = RELATION_WORDS[self.relation]
            rel = forms[variant % len(forms)]
            if self.relation == "in_corner" and self.room is not None:
                return f"{text} in the corner of the {self.room}"
            text += " " + rel
        elif self.relation == "next_to":
            text += f" {NEXT_TO_WORDS[variant % 2]} {self.anchors[0].phrase()}"
        elif self.relation == "between":
            a, b = self.anchors
            if a == b and a.color is None:
                text += f" between the two {NOUNS[a.category].plural}"
            else:
                text += f" between {a.phrase()} and {b.phrase()}"
        if self.room is not None:
            text += f" in the {self.room}"
        return text


@dataclass(frozen=True)
class RegionRef:
    """A room, a declared region or a doorway, as an instruction names it.

    ``kind``: "room", "region" or a doorway word ("doorway", "door", "glass door").
    Doorways are named by one room (``preposition`` "into", "to" or "of") or by two
    (``other`` set: "the doorway between the hall and the kitchen").
    """

    kind: str
    name: str
    other: str | None = None
    preposition: str = "into"

    def phrase(self) -> str:
        if self.kind in ("room", "region"):
            return f"the {self.name}"
        if self.other is not None:
            return f"the {self.kind} between the {self.name} and the {self.other}"
        return f"the {self.kind} {self.preposition} the {self.name}"


# --------------------------------------------------------------------------- reading

_ARTICLE = re.compile(r"^(?:the|a|an)\s+")


def _normal(text: str) -> str:
    return _ARTICLE.sub("", re.sub(r"\s+", " ", text.strip().lower()))


def split_head(text: str, strict: bool = True) -> tuple[str, dict[str, str], list[str]]:
    """``[state] [colour] [material] <category>`` → category, attributes, other words.

    Strict reading (the generator's grammar) rejects unknown modifiers; lenient reading
    (free English) keeps them as other words.
    """
    words = category_words(text)
    if words is None:
        raise PhraseError(f"no object category in {text!r}")
    attrs: dict[str, str] = {}
    other: list[str] = []
    for word in text[: len(text) - len(words)].split():
        word = COLOUR_SYNONYMS.get(word, word)
        if word in COLOURS and "color" not in attrs:
            attrs["color"] = word
        elif word in MATERIALS and "material" not in attrs:
            attrs["material"] = word
        elif word in STATE_OF_WORD and "state" not in attrs:
            attrs["state"] = STATE_OF_WORD[word]
        elif strict:
            raise PhraseError(f"unknown word {word!r} in {text!r}")
        else:
            other.append(word)
    category = category_of(words)
    assert category is not None
    return category, attrs, other


def parse_anchor(text: str, strict: bool = True) -> Anchor:
    text = _normal(text)
    category, attrs, _ = split_head(text, strict)
    if strict and set(attrs) - {"color"}:
        raise PhraseError(f"an anchor takes a colour only: {text!r}")
    return Anchor(category, attrs.get("color"))


def _room_suffix(text: str, rooms: Sequence[str] | None
                 ) -> tuple[str, str | None, str | None]:
    """Split ``… in the <room>`` / ``… in the corner of the <room>`` off the end.

    With ``rooms`` given only those names count; otherwise any name does (the reader
    does not know the building's rooms in advance).
    """
    names = "|".join(re.escape(r) for r in sorted(rooms, key=len, reverse=True)) \
        if rooms is not None else r"[a-z][a-z ]*?"
    if rooms is not None and not rooms:
        return text, None, None
    corner = re.search(rf" in the corner of the ({names})$", text)
    if corner is not None:
        return text[: corner.start()], corner.group(1), "in_corner"
    room = re.search(rf" in the ({names})$", text)
    if room is not None and room.group(1) != "corner":
        return text[: room.start()], room.group(1), None
    return text, None, None


def parse_object_phrase(text: str, rooms: Sequence[str] | None = None,
                        strict: bool = True) -> ObjectRef:
    """Read an object phrase back into an :class:`ObjectRef` (see the module grammar).

    ``rooms``: the room names that may follow "in the"; None accepts any name.
    ``strict=False`` reads free English: unknown modifiers are skipped, not errors.
    """
    text = _normal(text)
    text, room, relation = _room_suffix(text, rooms)
    anchors: tuple[Anchor, ...] = ()
    if relation is None:
        for rel, forms in RELATION_WORDS.items():
            form = next((f for f in forms if text.endswith(" " + f)), None)
            if form is not None:
                relation, text = rel, text[: -len(form) - 1]
                break
    if relation is None:
        between = re.search(r" between (.+)$", text)
        beside = re.search(rf" (?:{'|'.join(NEXT_TO_WORDS)}) (.+)$", text)
        if between is not None:
            relation, target = "between", between.group(1)
            text = text[: between.start()]
            two = re.fullmatch(r"the two (.+)", target)
            if two is not None:
                name = category_of(two.group(1))
                if name is None or category_words(two.group(1)) != two.group(1):
                    raise PhraseError(f"unknown plural {two.group(1)!r}")
                anchors = (Anchor(name), Anchor(name))
            else:
                parts = target.split(" and ")
                if len(parts) != 2:
                    raise PhraseError(f"'between' needs two anchors: {target!r}")
                anchors = (parse_anchor(parts[0], strict), parse_anchor(parts[1], strict))
        elif beside is not None:
            relation, anchors = "next_to", (parse_anchor(beside.group(1), strict),)
            text = text[: beside.start()]
    if not strict and category_words(text) is None:
        # free English may stack relations ("near the window in the corner"): the first
        # one read is kept, the rest of the phrase after the head is dropped
        text = re.split(r" (?:by|near|against|next to|beside|between|in|on|at) ", text)[0]
    category, attrs, _ = split_head(text, strict)
    return ObjectRef(category, attrs.get("color"), attrs.get("material"), attrs.get("state"),
                     relation, anchors, room)


def parse_region_phrase(text: str, rooms: Sequence[str] | None = None,
                       regions: Sequence[str] = ()) -> RegionRef | None:
    """A region phrase read back, or None when the text is no region phrase.

    With ``rooms`` None (a reader who does not know the building), a phrase whose head
    is no object category is taken for a room's or region's name.
    """
    body = _normal(text)
    kinds = "|".join(sorted(DOOR_KINDS, key=len, reverse=True))
    names = "|".join(re.escape(r) for r in sorted(rooms, key=len, reverse=True)) \
        if rooms is not None else r"[a-z][a-z ]*?"
    two = re.fullmatch(rf"({kinds}) between the ({names}) and the ({names})", body)
    if two is not None:
        return RegionRef(two.group(1), two.group(2), other=two.group(3))
    one = re.fullmatch(
        rf"({kinds}) (into|to|of|leading to|leading into) the ({names})", body)
    if one is not None:
        return RegionRef(one.group(1), one.group(3), preposition=one.group(2))
    if rooms is not None:
        if body in rooms:
            return RegionRef("room", body)
        if body in regions:
            return RegionRef("region", body)
        return None
    if body in DOOR_KINDS:
        return RegionRef(body, "")
    try:
        parse_object_phrase(body, None)
    except PhraseError:
        return RegionRef("region" if re.search(r" (?:between|by|along|of|behind) ", body)
                         else "room", body)
    return None
