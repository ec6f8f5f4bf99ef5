"""Referring expressions: the phrases instructions use for objects and regions, what they
mean in a scene, and a parser that reads them back.

An object phrase is ``the [state] [colour] [material] <category> [relation] [in the
<room>]``; the relation is one of

- ``by the window`` / ``near the window``: a footprint cell touches a window (8-neighbours)
- ``against the wall``: a footprint cell is 4-adjacent to a wall
- ``in the corner``: a footprint cell has a wall or window on two orthogonal sides
- ``by the door`` / ``by the doorway``: touches a door (or glass door) / an open doorway
- ``next to <anchor>`` / ``beside <anchor>``: touches an object the anchor describes
- ``between the two <plural>`` / ``between <anchor> and <anchor>``: one footprint cell has
  the two anchors' objects on opposite sides (left/right or front/back)

and an anchor is ``the [colour] <category>``. A region phrase names a room ("the
kitchen"), a declared region ("the aisle between the desks") or a doorway ("the glass
door of the meeting room", "the doorway into the kitchen", "the door between the hall
and the bedroom"; ``door`` means a door, ``glass door`` a glass door, ``doorway`` an
open doorway).

:func:`resolve_phrase` is the reference meaning: it parses the text and returns every
object or region it fits. A phrase is *uniquely identifying* when that is exactly one.

>>> ObjectRef("swivel chair", color="black", relation="by_window").phrase()
'the black swivel chair by the window'
>>> parse_object_phrase("the switched-on TV against the wall in the living room",
...                     ["living room"])
ObjectRef(category='tv', color=None, material=None, state='on', relation='against_wall', \
anchors=(), room='living room')
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field, replace

from maconav.scenes.format import SceneError
from maconav.scenes.layout import DOOR_WORDS, SceneMap
from maconav.scenes.objects import (
    CATEGORIES,
    COLOURS,
    MATERIALS,
    STATE_WORDS,
)

SIMPLE_RELATIONS = ("by_window", "against_wall", "in_corner", "by_door", "by_doorway")
#: Surface forms of each anchor-free relation; the first is the canonical one.
RELATION_WORDS: dict[str, tuple[str, ...]] = {
    "by_window": ("by the window", "near the window"),
    "against_wall": ("against the wall",),
    "in_corner": ("in the corner",),
    "by_door": ("by the door", "near the door"),
    "by_doorway": ("by the doorway", "near the doorway"),
}
_NEXT_TO = ("next to", "beside")
_STATE_FROM_WORD = {w: s for s, w in STATE_WORDS.items()}
_WORD_OF = {name: c.words.lower() for name, c in CATEGORIES.items()}
_NAME_OF_WORDS = {w: n for n, w in _WORD_OF.items()}
_PLURAL_OF_WORDS = {c.plural.lower(): n for n, c in CATEGORIES.items()}


class PhraseError(SceneError):
    """A phrase outside the referring-expression grammar."""


def _words(name: str) -> str:
    return CATEGORIES[name].words


@dataclass(frozen=True)
class Anchor:
    """``the [colour] <category>``: the object a relation is anchored on."""

    category: str
    color: str | None = None

    def phrase(self) -> str:
        return " ".join(w for w in ("the", self.color, _words(self.category)) if w)

    def fits(self, m: SceneMap, object_id: str) -> bool:
        obj = m.objects[object_id]
        return obj.category == self.category and (self.color is None or obj.color == self.color)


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
            text += f" {_NEXT_TO[variant % 2]} {self.anchors[0].phrase()}"
        elif self.relation == "between":
            a, b = self.anchors
            if a == b and a.color is None:
                text += f" between the two {CATEGORIES[a.category].plural}"
            else:
                text += f" between {a.phrase()} and {b.phrase()}"
        if self.room is not None:
            text += f" in the {self.room}"
        return text

    def fits(self, m: SceneMap, object_id: str) -> bool:
        obj = m.objects[object_id]
        if obj.category != self.category:
            return False
        for want, have in ((self.color, obj.color), (self.material, obj.material),
                           (self.state, obj.state)):
            if want is not None and want != have:
                return False
        if self.room is not None and m.room_of(object_id) != self.room:
            return False
        if self.relation in SIMPLE_RELATIONS:
            return self.relation in m.relations(object_id)
        if self.relation == "next_to":
            return any(self.anchors[0].fits(m, o) for o in m.touching(object_id))
        if self.relation == "between":
            a, b = self.anchors
            return any((a.fits(m, p) and b.fits(m, q)) or (a.fits(m, q) and b.fits(m, p))
                       for p, q in m.between(object_id))
        return self.relation is None


def resolve_object(m: SceneMap, ref: ObjectRef) -> list[str]:
    """Ids of every object the description fits, in scene order."""
    return [o.id for o in m.scene.objects if o.id is not None and ref.fits(m, o.id)]


# --------------------------------------------------------------------------- regions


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


def resolve_region(m: SceneMap, ref: RegionRef) -> list[str]:
    """The refs (``room:…``, ``region:…``, ``doorway:x,y``) the region phrase fits."""
    if ref.kind == "room":
        return [f"room:{r.name}" for r in m.scene.rooms if r.name == ref.name]
    if ref.kind == "region":
        return [f"region:{r.name}" for r in m.scene.regions if r.name == ref.name]
    rooms = {ref.name} if ref.other is None else {ref.name, ref.other}
    return [d.ref for d in m.doorways
            if d.word == ref.kind and (rooms <= set(d.rooms) if ref.other is not None
                                       else ref.name in d.rooms)]


# --------------------------------------------------------------------------- parsing

_ARTICLE = re.compile(r"^(?:the|a|an)\s+")


def _head(text: str) -> tuple[str, dict[str, str]]:
    """Split ``[state] [colour] [material] <category>`` into category and attributes."""
    for words in sorted(_NAME_OF_WORDS, key=len, reverse=True):
        if text == words or text.endswith(" " + words):
            attrs: dict[str, str] = {}
            for word in text[: len(text) - len(words)].split():
                if word in COLOURS and "color" not in attrs:
                    attrs["color"] = word
                elif word in MATERIALS and "material" not in attrs:
                    attrs["material"] = word
                elif word in _STATE_FROM_WORD and "state" not in attrs:
                    attrs["state"] = _STATE_FROM_WORD[word]
                else:
                    raise PhraseError(f"unknown word {word!r} in {text!r}")
            return _NAME_OF_WORDS[words], attrs
    raise PhraseError(f"no object category in {text!r}")


def parse_anchor(text: str) -> Anchor:
    text = _ARTICLE.sub("", text.strip())
    category, attrs = _head(text)
    if set(attrs) - {"color"}:
        raise PhraseError(f"an anchor takes a colour only: {text!r}")
    return Anchor(category, attrs.get("color"))


def parse_object_phrase(text: str, rooms: list[str]) -> ObjectRef:
    """Read an object phrase back into an :class:`ObjectRef` (see the module grammar)."""
    text = re.sub(r"\s+", " ", text.strip().lower())
    text = _ARTICLE.sub("", text)
    room = None
    relation: str | None = None
    anchors: tuple[Anchor, ...] = ()
    for name in sorted(rooms, key=len, reverse=True):
        for form, rel in ((f" in the corner of the {name}", "in_corner"),
                          (f" in the {name}", None)):
            if text.endswith(form):
                room, relation, text = name, rel, text[: -len(form)]
                break
        if room is not None:
            break
    if relation is None:
        for rel, forms in RELATION_WORDS.items():
            for form in forms:
                if text.endswith(" " + form):
                    relation, text = rel, text[: -len(form) - 1]
                    break
            if relation is not None:
                break
    if relation is None:
        between = re.search(r" between (.+)$", text)
        beside = re.search(rf" (?:{'|'.join(_NEXT_TO)}) (.+)$", text)
        if between is not None:
            relation, target = "between", between.group(1)
            text = text[: between.start()]
            two = re.fullmatch(r"the two (.+)", target)
            if two is not None:
                if two.group(1) not in _PLURAL_OF_WORDS:
                    raise PhraseError(f"unknown plural {two.group(1)!r}")
                anchor = Anchor(_PLURAL_OF_WORDS[two.group(1)])
                anchors = (anchor, anchor)
            else:
                parts = target.split(" and ")
                if len(parts) != 2:
                    raise PhraseError(f"'between' needs two anchors: {target!r}")
                anchors = (parse_anchor(parts[0]), parse_anchor(parts[1]))
        elif beside is not None:
            relation, anchors = "next_to", (parse_anchor(beside.group(1)),)
            text = text[: beside.start()]
    category, attrs = _head(text)
    return ObjectRef(category, attrs.get("color"), attrs.get("material"), attrs.get("state"),
                     relation, anchors, room)


def parse_region_phrase(text: str, m: SceneMap) -> RegionRef | None:
    """A region phrase read back, or None when the text is no region phrase."""
    text = re.sub(r"\s+", " ", text.strip().lower())
    body = _ARTICLE.sub("", text)
    rooms = sorted((r.name for r in m.scene.rooms), key=len, reverse=True)
    if body in rooms:
        return RegionRef("room", body)
    if body in {r.name for r in m.scene.regions}:
        return RegionRef("region", body)
    kinds = "|".join(sorted(DOOR_WORDS.values(), key=len, reverse=True))
    names = "|".join(re.escape(r) for r in rooms)
    two = re.fullmatch(rf"({kinds}) between the ({names}) and the ({names})", body)
    if two is not None:
        return RegionRef(two.group(1), two.group(2), other=two.group(3))
    one = re.fullmatch(rf"({kinds}) (into|to|of|leading to|leading into) the ({names})", body)
    if one is not None:
        return RegionRef(one.group(1), one.group(3), preposition=one.group(2))
    return None


def resolve_phrase(m: SceneMap, text: str) -> list[str]:
    """Every scene thing the phrase fits: object ids, or room/region/doorway refs."""
    region = parse_region_phrase(text, m)
    if region is not None:
        return resolve_region(m, region)
    return resolve_object(m, parse_object_phrase(text, [r.name for r in m.scene.rooms]))


# --------------------------------------------------------------------------- describing


def anchor_for(m: SceneMap, object_id: str) -> Anchor | None:
    """The shortest anchor that names this object alone in the scene, if any."""
    obj = m.objects[object_id]
    options = [Anchor(obj.category)]
    if obj.color is not None:
        options.append(Anchor(obj.category, obj.color))
    for anchor in options:
        if [o for o in m.objects if anchor.fits(m, o)] == [object_id]:
            return anchor
    return None


def candidate_refs(m: SceneMap, object_id: str) -> list[ObjectRef]:
    """Descriptions that fit this object, each with a spatial relation or its room
    (the paper's style); not all of them identify it uniquely."""
    obj = m.objects[object_id]
    attrs: list[dict[str, str | None]] = [{}, {"color": obj.color}]
    if obj.material is not None:
        attrs.append({"color": obj.color, "material": obj.material})
    if obj.state is not None:
        attrs += [{"state": obj.state}, {"state": obj.state, "color": obj.color}]
    relations: list[tuple[str | None, tuple[Anchor, ...]]] = [
        (r, ()) for r in sorted(m.relations(object_id))]
    for other in sorted(m.touching(object_id)):
        anchor = anchor_for(m, other)
        if anchor is not None:
            relations.append(("next_to", (anchor,)))
    for p, q in sorted(m.between(object_id)):
        cp, cq = m.objects[p].category, m.objects[q].category
        if cp == cq:
            relations.append(("between", (Anchor(cp), Anchor(cp))))
        else:
            ap, aq = anchor_for(m, p), anchor_for(m, q)
            if ap is not None and aq is not None:
                relations.append(("between", (ap, aq)))
    room = m.room_of(object_id)
    out = []
    for attr in attrs:
        if any(v is None for v in attr.values()):
            continue
        for relation, anchors in relations:
            for in_room in (None, room):
                out.append(ObjectRef(obj.category, relation=relation, anchors=anchors,
                                     room=in_room, **attr))  # type: ignore[arg-type]
        out.append(ObjectRef(obj.category, room=room, **attr))  # type: ignore[arg-type]
    return list(dict.fromkeys(out))


def unique_refs(m: SceneMap, object_id: str) -> list[ObjectRef]:
    """The candidate descriptions that fit this object and no other.

    Material is never what makes a description unique (the detector reports category,
    colour and state, not material): a description with a material is kept only when
    it names the object alone without the material too.
    """
    out = []
    for ref in candidate_refs(m, object_id):
        if resolve_object(m, ref) != [object_id]:
            continue
        if ref.material is not None and \
                resolve_object(m, replace(ref, material=None)) != [object_id]:
            continue
        out.append(ref)
    return out
