"""Reading free English into clauses: (verb, landmark, how it joins the clause before).

The reader does not need to know the verbs. It finds the *landmark mentions* of an
instruction from the object lexicon (:mod:`maconav.vocabulary`): a determiner
followed by words that end in an object category ("the black swivel chair"), a door
("the kitchen door"), a room or area ("the print room", "the aisle"), a wall, window
or corner, or a pronoun ("it", "there"). Whatever stands between two mentions decides
how they relate:

- a linking preposition alone ("next to", "opposite", "between", "in", "of", "into"
  after a door …) makes the second mention a *modifier* of the first: a relation and its
  anchors, the room it is in, the room a door leads to, the rest of a region's name;
- anything else opens a new clause, and those words are its verb phrase, whatever the
  verb is ("swing by", "make a stop at", "come back to", or none at all in an elliptical
  "…, then to the sink"). The verb phrase is only read for what kind of move it is:
  into a place ("into", "enter", "inside") is ``enter``; through, past, along, down or
  across it is ``pass through``; "find", "locate", "look", "search", "seek" is
  ``find`` (the last of these three kinds wins); anything else is ``go to``. A clause
  with no verb phrase repeats the previous clause's verb.

A pronoun stands for the previous clause's landmark ("them" after "between": the last
two), unless it sits in a subordinate phrase ("once you are there", "when you have
found it", "from there") or is a subject ("it is by the wall"); a negated mention
("don't go to the sofa") is no target either. How clauses join
follows BabyAI's grammar: a plain "and" joins clauses that may be done in any order,
"A after you B" / "A before you B" reorder, and any other separator (a comma, a full
stop, "then", "finally", …) orders them.

Words before a mention that are not a determiner ("the big comfy sofa") are kept as
other words. An unknown noun is part of the verb phrase when a known landmark follows
in its clause ("make a stop at the fridge", "end your tour at the bin"), no landmark
without a verb before it ("at the end, …"), the room of a landmark after "in" ("the
couch in the den"), the place a verb of entering or passing names ("go into the
pantry"), and otherwise, after a word of moving or finding, an object named by its last
word, as BabyAI reads it ("go to the green plant"; not "dance a little").

No parser is needed, and none is used: a clause needs its landmark, which the lexicon
finds, not its verb. (spaCy 3.8's ``en_core_web_sm`` was tried: it tags imperative verbs
it has not seen as nouns, "Pop into the bathroom", "… and finish at the microwave",
which are the verbs this reader must not depend on, and it costs a model load per
worker.)

>>> [(c.verb, c.spec.phrase()) for c in read_clauses(
...     "swing by the grey sofa, then to the TV opposite it, and wait in the kitchen")]
[('go to', 'grey sofa'), ('go to', 'tv opposite the grey sofa'), ('enter', 'kitchen')]
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Literal

from maconav.phrases import PhraseError, split_head
from maconav.types import AnchorSpec, LandmarkSpec
from maconav.vocabulary import (
    COLOUR_SYNONYMS,
    COLOURS,
    MATERIALS,
    ORDINALS,
    STATE_OF_WORD,
    STATE_WORDS,
    category_words,
)

Kind = Literal["object", "door", "place", "fixture", "position", "pronoun", "location",
               "one", "unknown"]
Join = Literal["first", "and", "then", "after", "before"]

_TOKEN = re.compile(r"[a-z0-9]+(?:['’-][a-z0-9]+)*|[,;:.?!]")
_PUNCTUATION = frozenset(",;:.?!")
_DETERMINERS = frozenset("the a an your that this these those two both".split())
_PRONOUNS = frozenset({"it", "them", "there"})
#: BabyAI's object nouns (the indoor ones are :data:`maconav.vocabulary.NOUNS`).
BABYAI_NOUNS = frozenset({"ball", "box", "key", "object"})
#: Words that end the name of a room or an area ("the print room", "the aisle").
PLACE_HEADS = frozenset(
    "room office kitchen bedroom bathroom hallway corridor lobby reception gym laboratory "
    "lab studio study hall aisle passage area lounge".split())
#: Walls, windows and corners: what anchor-free relations are anchored on.
_FIXTURES = {"window": "by_window", "windows": "by_window", "wall": "against_wall",
             "walls": "against_wall", "corner": "in_corner"}
#: Parts of a room or a thing: no landmark, no room ("the middle of the room").
_POSITIONS = frozenset("middle centre center back front end side left right top bottom edge "
                       "far entrance".split())
#: BabyAI's locations, relative to the start pose.
_LOCATIONS = {("on", "your", "left"): "left", ("on", "your", "right"): "right",
              ("in", "front", "of", "you"): "front", ("behind", "you"): "behind"}
_NEAR = frozenset({"next to", "beside", "near", "by", "close to", "alongside", "right next to",
                   "right by", "near to", "at", "along", "against", "on", "in", "nearest",
                   "nearest to", "closest to", "under", "below", "beneath"})
_OPPOSITE = frozenset({"opposite", "across from", "facing", "opposite to"})
_NEXT_TO = frozenset({"next to", "beside", "near", "by", "close to", "alongside",
                      "right next to", "right by", "near to", "nearest", "nearest to",
                      "closest to"})
#: Prepositions that tie a mention to the landmark before it without a relation the
#: rules check ("the microscope on the bench", "the desk behind it").
_OTHER_LINKS = frozenset({"on", "under", "behind", "in front of", "on top of", "beneath",
                          "below", "above", "with", "at", "of", "near"})
_INTO = frozenset({"into", "to", "of", "leading to", "leading into", "for"})
_ROOM_LINKS = frozenset({"in", "inside", "of", "in the middle of"})
#: Words that make a pronoun after them no target: "once you are there", "from there".
_SUBORDINATE = frozenset("once when whenever after before until till from if while as "
                         "having since".split())
_LEADING = frozenset("and then first second third fourth fifth sixth firstly secondly "
                     "thirdly fourthly finally lastly next afterwards now please also".split())
_NEGATIONS = frozenset({"don't", "dont", "not", "never", "avoid", "without"})
_ORDINALS = frozenset(ORDINALS)
_SEQUENCE = frozenset("then after afterwards finally lastly next before followed last "
                      "later subsequently".split())
#: Words that never belong to a noun phrase: they end one.
_STOPS = frozenset(
    "to into in on at by near beside next between behind opposite across against of from "
    "through past along down up towards toward under over around with for inside outside "
    "via and or but then first second third fourth fifth sixth firstly secondly thirdly "
    "fourthly finally lastly afterwards next there here now again please it them you "
    "yourself is are was be that which who where so until till once when while before after "
    "facing alongside beneath below above straight nearest closest located placed "
    "positioned situated standing sitting lying".split())
#: A relative clause on a landmark: "the bike that faces the mirror", "which is by …".
_RELATIVE = frozenset({"that", "which", "where"})
_RELATIVE_VERBS = frozenset("is are stands sits lies stand sit lie located placed standing "
                            "sitting positioned situated lying set found".split())
_ENTER = frozenset({"enter", "entering", "into", "inside", "in"})
_PASS = frozenset({"through", "past", "along", "down", "across", "cross", "crossing", "pass",
                   "passing", "via", "traverse"})
_FIND = frozenset({"find", "finding", "locate", "locating", "look", "looking", "search",
                   "searching", "seek", "spot"})
_GO = frozenset({"to", "towards", "toward", "at", "by", "reach", "approach", "visit", "up", "stop",
                 "over", "back", "out", "for", "beside", "near"})


@dataclass
class Mention:
    """A run of words that names something (or a pronoun, or a BabyAI location)."""

    kind: Kind
    start: int
    end: int
    words: list[str]
    """the words after the determiner"""
    determiner: str | None = None


@dataclass
class Clause:
    """One navigable clause: its verb, landmark and how it joins the clause before."""

    verb: str
    spec: LandmarkSpec
    join: Join
    text: str


@dataclass
class _Draft:
    head: Mention
    verb: str
    join: Join
    verb_words: list[str]
    links: list[tuple[str, Mention]] = field(default_factory=list)


def tokens(text: str) -> list[str]:
    """Lower-case words (hyphens and apostrophes kept inside words) and punctuation."""
    return _TOKEN.findall(text.lower().replace("’", "'"))


def _classify(words: list[str]) -> Kind:
    text = " ".join(words)
    if not words:
        return "unknown"
    if category_words(text) is not None or words[-1] in BABYAI_NOUNS:
        return "object"
    if words[-1] == "one":  # "the one that is running", "the red one"
        return "one"
    if words[-1] in ("door", "doorway", "doors"):
        return "door"
    if words[-1] in _FIXTURES:
        return "fixture"
    if words[-1] in PLACE_HEADS:
        return "place"
    if words[-1] in _POSITIONS:
        return "position"
    return "unknown"


def _in_phrase(word: str) -> bool:
    return word not in _PUNCTUATION and word not in _STOPS and word not in _DETERMINERS


def _relative_state(words: list[str]) -> tuple[str, int] | None:
    """(state, words read) of "that is switched on", "which is open" …, or None."""
    if words[:1] not in (["that"], ["which"]) or words[1:2] not in (["is"], ["are"]):
        return None
    rest = words[2:]
    if rest[:1] in (["switched"], ["turned"]) and rest[1:2] in (["on"], ["off"]):
        return rest[1], 4
    if rest[:1] and rest[0] in STATE_WORDS and rest[0] not in ("on", "off"):
        return rest[0], 3
    if rest[:1] and rest[0] in STATE_OF_WORD:
        return STATE_OF_WORD[rest[0]], 3
    return None


def mentions(words: list[str]) -> list[Mention]:
    """Every mention in ``words`` (see the module docstring), in order."""
    found: list[Mention] = []
    i = 0
    while i < len(words):
        location = next((loc for form, loc in _LOCATIONS.items()
                         if tuple(words[i:i + len(form)]) == form), None)
        if location is not None:
            size = next(len(f) for f, loc in _LOCATIONS.items() if loc == location)
            found.append(Mention("location", i, i + size, [location]))
            i += size
            continue
        word = words[i]
        if word in _PRONOUNS:
            # no target: a subject ("it is by the wall"), or the first object of an idiom
            # ("call it a day at the bookshelf")
            if words[i + 1:i + 2] not in (["is"], ["are"], ["was"]) and \
                    not (words[i + 1:i + 2] and words[i + 1] in _DETERMINERS):
                found.append(Mention("pronoun", i, i + 1, [word]))
            i += 1
            continue
        if word in _DETERMINERS:
            k = i  # the last of the determiners ("the two desks")
            while k + 1 < len(words) and words[k + 1] in _DETERMINERS:
                k += 1
            j = k + 1
            if words[j:j + 1] and words[j] in _ORDINALS and j + 1 < len(words) \
                    and _in_phrase(words[j + 1]):
                j += 1  # "the second chair"
            while j < len(words) and _in_phrase(words[j]):
                j += 1
            run = words[k + 1:j]
            state = _relative_state(words[j:])
            if state is not None and run:  # "the microwave that is switched on"
                run, j = [STATE_WORDS[state[0]], *run], j + state[1]
            if run:
                found.append(Mention(_classify(run), i, j, run, words[k]))
                i = j
                continue
        i += 1
    return found


def verb_class(words: list[str]) -> str | None:
    """The kind of move a verb phrase names, or None: the last word of entering, passing
    or finding, else "go to" if a word says so ("look around for" is ``find``)."""
    verb = None
    for word in words:
        if word in _ENTER and (word != "in" or word == words[-1]):
            verb = "enter"
        elif word in _PASS:
            verb = "pass through"
        elif word in _FIND:
            verb = "find"
        elif word in _GO and verb is None:
            verb = "go to"
    return verb


def _join(gap: list[str]) -> Join:
    if any(a == "after" and b == "you" for a, b in zip(gap, gap[1:], strict=False)):
        return "after"
    if any(a == "before" and b == "you" for a, b in zip(gap, gap[1:], strict=False)):
        return "before"
    if any(w in _PUNCTUATION or w in _SEQUENCE for w in gap):
        return "then"
    return "and" if "and" in gap else "then"


def link_words(gap: list[str]) -> str:
    """The preposition a gap links with; a relative clause is read for its preposition
    ("that is next to" → "next to", "which faces" → "opposite")."""
    if gap[:1] == [","] and gap[1:2] and gap[1] in _RELATIVE:  # ", which is by the door"
        gap = gap[1:]
    if gap and (gap[0] in _RELATIVE or gap[0] in _RELATIVE_VERBS):  # "located against"
        rest = [w for w in gap if w not in _RELATIVE and w not in _RELATIVE_VERBS]
        if rest in (["faces"], ["face"], ["facing"]):
            return "opposite"
        return " ".join(rest)
    return " ".join(gap)


def _link(draft: _Draft, gap: list[str], m: Mention) -> bool:
    """Is ``m``, after ``gap``, a modifier of the landmark ``draft`` is about?"""
    words = link_words(gap)
    if any(w in _PUNCTUATION for w in words.split()):
        return False
    head = draft.head.kind
    if m.kind == "location":
        return not gap and head in ("object", "door", "pronoun")
    if m.kind == "pronoun" and m.words == ["there"]:
        return not gap and head == "object"  # "the sofa there": in that room
    if draft.links and draft.links[-1][0] == "between" and words == "and" \
            and draft.links[-1][1].determiner not in ("two", "both") \
            and sum(rel == "between" for rel, _ in draft.links) == 1:
        return True
    if head == "door":
        return m.kind in ("place", "unknown") and (words in _INTO or words == "between")
    if head == "place" or (head == "unknown" and draft.verb in ("enter", "pass through")):
        if m.kind == "door":
            return words in ("through", "via")
        return bool(gap) and m.kind != "pronoun" and words in (
            {"between", "by", "along", "of", "behind", "near", "next to", "beside"})
    if m.kind == "fixture":
        return words in _NEAR or (words == "of" and m.words[-1] == "corner")
    if m.kind == "position":
        return words in _NEAR or words in _OTHER_LINKS or words in ("to", "towards")
    if m.kind in ("place", "unknown"):
        return words in _ROOM_LINKS or (words == "of" and bool(draft.links)
                                        and draft.links[-1][1].kind in ("fixture", "position"))
    if m.kind == "door":
        return words in _NEAR
    return words in _NEXT_TO or words in _OPPOSITE or words == "between" \
        or words in _OTHER_LINKS


def read_clauses(instruction: str) -> list[Clause]:
    """The navigable clauses of ``instruction``, in the order written."""
    words = tokens(instruction)
    drafts: list[_Draft] = []
    cursor = 0
    carried: list[str] = []  # separators of a skipped mention's phrase
    skipped: _Draft | None = None  # a mention that is no target, and its modifiers
    found = mentions(words)
    for n, m in enumerate(found):
        gap = words[cursor:m.start]
        draft = skipped or (drafts[-1] if drafts else None)
        if draft is not None and _link(draft, gap, m):
            draft.links.append((link_words(gap), m))
            cursor = m.end
            continue
        draft = drafts[-1] if drafts else None
        gap = carried + gap
        verb = verb_class(gap)
        pronoun_aside = m.kind == "pronoun" and (draft is None or not gap
                                                 or bool(_SUBORDINATE & set(gap)))
        if pronoun_aside or _NEGATIONS & set(gap) or _verb_phrase(gap) == ["from"]:
            carried = [w for w in gap if w in _PUNCTUATION or w in _SEQUENCE]
            cursor = m.end  # "once you are there", "don't go to …", "from the hall, …"
            skipped = _Draft(m, verb or "go to", "then", gap)
            continue
        if m.kind == "unknown":
            if not set(gap) - _STOPS - _PUNCTUATION:
                continue  # no verb before it: "at the end", "in that order"
            if verb not in ("enter", "pass through"):
                if verb is None or _landmark_follows(words, found[n + 1:], m.end):
                    continue  # "dance a little"; "make a stop at the fridge"
                m = Mention("object", m.start, m.end, m.words, m.determiner)  # "the plant"
        if m.kind == "one":
            another = _one(m, drafts)
            if another is None:
                continue
            m = another
        if m.kind == "fixture" and m.words[-1] == "window" and verb is not None \
                and not {"is", "are", "was"} & set(_verb_phrase(gap)):
            m = Mention("object", m.start, m.end, m.words, m.determiner)  # "stop by the window"
        if m.kind in ("fixture", "location", "position"):
            continue
        previous = draft.verb if draft is not None else "go to"
        if previous == "enter" and m.kind == "object":
            previous = "go to"  # "go into the kitchen, [see] the sink": one enters rooms
        drafts.append(_Draft(m, verb or previous, "first" if draft is None else _join(gap),
                             gap))
        carried, skipped = [], None
        cursor = m.end
    clauses: list[Clause] = []
    for draft in drafts:
        spec = _landmark(draft, [c.spec for c in clauses])
        if spec is None:
            continue
        end = draft.links[-1][1].end if draft.links else draft.head.end
        text = " ".join([*_verb_phrase(draft.verb_words), *words[draft.head.start:end]])
        clauses.append(Clause(draft.verb, spec, draft.join, text))
    return clauses


def _one(m: Mention, drafts: list[_Draft]) -> Mention | None:
    """"the one that is running" after "the idle treadmill": another of the last object's
    category, with its own modifiers (None when no object came before)."""
    last = next((d.head for d in reversed(drafts) if d.head.kind == "object"), None)
    if last is None:
        return None
    noun = category_words(" ".join(last.words)) or last.words[-1]
    return Mention("object", m.start, m.end, [*m.words[:-1], *noun.split()], m.determiner)


def _landmark_follows(words: list[str], later: list[Mention], end: int) -> bool:
    """Is a known landmark named after ``end`` before the clause ends?"""
    for m in later:
        if any(w in _PUNCTUATION or w in _SEQUENCE or w == "and" for w in words[end:m.start]):
            return False
        if m.kind in ("object", "door", "place", "pronoun"):
            return True
        end = m.end
    return False


def _verb_phrase(gap: list[str]) -> list[str]:
    """The words of a gap that say what to do: after its last punctuation mark, without
    the sequence words before them ("and then", "after that", "firstly")."""
    start = max((i + 1 for i, w in enumerate(gap) if w in _PUNCTUATION), default=0)
    words = gap[start:]
    while words and (words[0] in _LEADING or words[:2] == ["after", "that"]):
        words = words[2:] if words[:2] == ["after", "that"] else words[1:]
    return words


def read_landmark(phrase: str, verb: str = "go to") -> LandmarkSpec | None:
    """One landmark phrase ("the bin next to the white sink") read with ``verb``."""
    words = tokens(phrase)
    if words and words[0] not in _DETERMINERS and words[0] not in _PRONOUNS:
        words = ["the", *words]
    found = mentions(words)
    if not found:
        return None
    draft = _Draft(found[0], verb, "first", [])
    cursor = found[0].end
    for m in found[1:]:
        if not _link(draft, words[cursor:m.start], m):
            break
        draft.links.append((link_words(words[cursor:m.start]), m))
        cursor = m.end
    return _landmark(draft, [])


# --------------------------------------------------------------------------- landmarks


def _anchors(m: Mention, earlier: list[LandmarkSpec]) -> list[AnchorSpec]:
    """What a modifier mention anchors on: an object, or the earlier clauses' objects a
    pronoun stands for ("it": the last one, "them": the last two)."""
    if m.kind == "pronoun":
        objects = [AnchorSpec(label=e.label, color=e.color) for e in earlier
                   if e.label is not None and e.place is None]
        return objects[-2:] if m.words == ["them"] and len(objects) >= 2 else objects[-1:]
    if m.kind in ("fixture", "door") and m.words[-1] in ("window", "door"):
        return [AnchorSpec(label=m.words[-1])]  # "between the desk and the window"
    if m.kind != "object":
        return []
    try:
        category, attrs, _ = split_head(" ".join(m.words), strict=False)
    except PhraseError:
        return [AnchorSpec(label=m.words[-1])]
    anchor = AnchorSpec(label=category, color=attrs.get("color"))
    return [anchor, anchor] if m.determiner in ("two", "both") else [anchor]


def _object(draft: _Draft, earlier: list[LandmarkSpec]) -> LandmarkSpec:
    head = draft.head
    text = " ".join(head.words)
    try:
        label: str | None
        label, attrs, other = split_head(text, strict=False)
    except PhraseError:  # a BabyAI noun
        colours = [COLOUR_SYNONYMS.get(w, w) for w in head.words[:-1]
                   if COLOUR_SYNONYMS.get(w, w) in COLOURS]
        attrs = {"color": colours[0]} if colours else {}
        label = None if head.words[-1] == "object" else head.words[-1]
        other = [w for w in head.words[:-1] if COLOUR_SYNONYMS.get(w, w) not in COLOURS]
    spec = LandmarkSpec(label=label, color=attrs.get("color"), state=attrs.get("state"),
                        definite=head.determiner not in ("a", "an"),
                        words=[attrs["material"]] if "material" in attrs else [])
    if label in BABYAI_NOUNS or label == "door":
        spec.words = other
    if "corner" in other:  # "the corner armchair"
        spec.relation = "in_corner"
    _modify(spec, draft.links, earlier)
    return spec


def _modify(spec: LandmarkSpec, links: list[tuple[str, Mention]],
            earlier: list[LandmarkSpec]) -> None:
    """Relations, anchors, room and location of an object from its modifiers; a later
    relation replaces an earlier one ("near the window in the corner": in the corner)."""
    between: list[AnchorSpec] = []
    for link, m in links:
        if m.kind == "location":
            spec.location = m.words[0]
        elif m.kind == "pronoun" and m.words == ["there"]:
            spec.room = next((e.room for e in reversed(earlier) if e.room), None)
        elif link == "between" or (link == "and" and between):
            between += _anchors(m, earlier)
            if len(between) == 2:
                spec.relation, spec.anchors = "between", between
                between = []
        elif m.kind == "fixture":
            spec.relation = _FIXTURES[m.words[-1]]
            spec.anchors = []
            owner = [w.removesuffix("'s") for w in m.words[:-1] if w.endswith("'s")]
            if owner:  # "in the kitchen's corner"
                spec.room = " ".join(owner)
        elif m.kind == "door":
            spec.relation = "by_doorway" if m.words[-1] == "doorway" else "by_door"
            spec.anchors = []
        elif m.kind in ("place", "unknown") and m.words != ["room"]:  # not "the room"
            spec.room = " ".join(w.removesuffix("'s") for w in m.words)
        elif link in _NEXT_TO or link in _OPPOSITE:
            anchors = _anchors(m, earlier)[:1]
            if anchors:
                spec.relation = "opposite" if link in _OPPOSITE else "next_to"
                spec.anchors = anchors


def _door(draft: _Draft) -> LandmarkSpec:
    head = draft.head
    kind = "glass door" if head.words[-2:] == ["glass", "door"] else \
        "doorway" if head.words[-1] == "doorway" else "door"
    attrs = {COLOUR_SYNONYMS.get(w, w) for w in head.words} & set(COLOURS)
    named = [w.removesuffix("'s") for w in head.words[:-1]
             if COLOUR_SYNONYMS.get(w, w) not in COLOURS and w not in MATERIALS
             and w not in STATE_OF_WORD and not (kind == "glass door" and w == "glass")]
    places = [m for _, m in draft.links if m.kind in ("place", "unknown")]
    room = " ".join(places[-1].words) if places else " ".join(named) or None
    if room is None and draft.verb not in ("enter", "pass through"):  # BabyAI's door
        spec = LandmarkSpec(label="door", color=next(iter(sorted(attrs)), None),
                            definite=head.determiner not in ("a", "an"),
                            words=[w for w in head.words[:-1] if w not in COLOURS])
        _modify(spec, draft.links, [])
        return spec
    phrase = " ".join(["the", *head.words, *(w for link, m in draft.links
                                               for w in (link, m.determiner or "", *m.words)
                                               if w)])
    return LandmarkSpec(label=None if kind == "doorway" else "door", place=kind, room=room,
                        words=[phrase])


def _place(draft: _Draft) -> LandmarkSpec:
    through = [m for link, m in draft.links if m.kind == "door"]
    name = " ".join(draft.head.words)
    if through:  # "enter the lab through the glass door"
        door = _door(_Draft(through[0], "enter", "first", []))
        if door.room is not None and door.room != name:  # "… via the bedroom door"
            return door.model_copy(update={"room": name, "words": [
                f"the {door.place} between the {door.room} and the {name}"]})
        return door.model_copy(update={"room": name, "words": []})
    if not draft.links:
        return LandmarkSpec(place="room", room=name)
    extra = " ".join(w for link, m in draft.links
                     for w in (link, m.determiner or "", *m.words) if w)
    return LandmarkSpec(place="region", room=f"{name} {extra}")


def _landmark(draft: _Draft, earlier: list[LandmarkSpec]) -> LandmarkSpec | None:
    """The landmark of a clause; ``earlier``: the landmarks of the clauses before it."""
    kind = draft.head.kind
    if kind == "pronoun":
        return earlier[-1].model_copy(deep=True) if earlier else None
    if kind == "door":
        return _door(draft)
    if kind in ("place", "unknown"):
        return _place(draft)
    return _object(draft, earlier)
