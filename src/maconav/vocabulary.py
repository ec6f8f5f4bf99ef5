"""The words of indoor navigation: object nouns, colours, materials, states, relations,
doorway words, and the gerunds and ordinals the instruction generator writes.

This is the detector's label set and the instruction language's lexicon, shared by
whoever writes instructions (``maconav.scenes``) and whoever reads them (the rule-based
planner, which needs no verb list: :mod:`maconav.agents.reading`). It holds words only;
no scene, no ground truth. Extending the language means
adding words here: a new object category needs its noun in :data:`NOUNS` and its
glyph in ``maconav.scenes.objects``.

>>> NOUNS["tv"].words, NOUNS["lab bench"].plural
('TV', 'lab benches')
>>> category_of("black swivel chair")
'swivel chair'
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Noun:
    """How one object category is written."""

    name: str
    plural: str
    display: str | None = None
    """how instructions write it, when not the name ("TV")"""

    @property
    def words(self) -> str:
        return self.display or self.name


_NOUN_ROWS = (
    ("desk", "desks"), ("swivel chair", "swivel chairs"), ("printer", "printers"),
    ("computer", "computers"), ("whiteboard", "whiteboards"), ("cabinet", "cabinets"),
    ("table", "tables"), ("chair", "chairs"), ("lab bench", "lab benches"),
    ("fume hood", "fume hoods"), ("microscope", "microscopes"), ("shelf", "shelves"),
    ("sink", "sinks"), ("sofa", "sofas"), ("armchair", "armchairs"), ("tv", "TVs", "TV"),
    ("bed", "beds"), ("fridge", "fridges"), ("microwave", "microwaves"),
    ("coffee machine", "coffee machines"), ("coffee table", "coffee tables"),
    ("wardrobe", "wardrobes"), ("treadmill", "treadmills"),
    ("exercise bike", "exercise bikes"), ("dumbbell rack", "dumbbell racks"),
    ("bench press", "bench presses"), ("mirror", "mirrors"),
    ("water dispenser", "water dispensers"), ("locker", "lockers"),
    ("potted plant", "potted plants"), ("bin", "bins"),
)
#: Every indoor object category, by name.
NOUNS: dict[str, Noun] = {row[0]: Noun(*row) for row in _NOUN_ROWS}
#: Written form (lower case, singular or plural) → category name, longest first, so
#: "coffee table" is tried before "table".
_BY_WORDS: dict[str, str] = dict(sorted(
    {**{n.words.lower(): n.name for n in NOUNS.values()},
     **{n.plural.lower(): n.name for n in NOUNS.values()}}.items(),
    key=lambda item: -len(item[0])))
#: Synonyms a reader understands but no generator writes. A bare word another detector
#: may report as its own label ("plant" on the Limo demo) is no synonym.
_SYNONYMS = {
    "television": "tv", "televisions": "tv", "tv set": "tv",
    "trash can": "bin", "trash cans": "bin", "rubbish bin": "bin", "waste bin": "bin",
    "wastebasket": "bin", "garbage can": "bin", "dustbin": "bin",
    "refrigerator": "fridge", "fridge freezer": "fridge",
    "office chair": "swivel chair", "office chairs": "swivel chair", "desk chair": "swivel chair",
    "couch": "sofa", "couches": "sofa", "settee": "sofa",
    "bookshelf": "shelf", "bookshelves": "shelf", "bookcase": "shelf", "bookcases": "shelf",
    "shelving unit": "shelf", "cupboard": "cabinet", "cupboards": "cabinet",
    "filing cabinet": "cabinet", "closet": "wardrobe", "houseplant": "potted plant",
    "pot plant": "potted plant", "washbasin": "sink", "wash basin": "sink",
    "water cooler": "water dispenser", "running machine": "treadmill",
    "stationary bike": "exercise bike", "exercise bicycle": "exercise bike",
    "weight bench": "bench press", "coffee maker": "coffee machine",
    "photocopier": "printer", "copier": "printer", "white board": "whiteboard",
    "workbench": "lab bench", "lab table": "lab bench", "easy chair": "armchair",
    "microwave oven": "microwave", "desktop computer": "computer", "pc": "computer",
}
#: Every written form, category names and synonyms alike, longest first.
_FORMS: dict[str, str] = dict(sorted({**_BY_WORDS, **_SYNONYMS}.items(),
                                     key=lambda item: -len(item[0])))

COLOURS: tuple[str, ...] = (
    "red", "green", "blue", "purple", "yellow", "grey", "black", "white", "brown", "orange",
    "pink",
)
COLOUR_SYNONYMS = {"gray": "grey"}
MATERIALS: tuple[str, ...] = (
    "wooden", "metal", "plastic", "fabric", "leather", "glass", "ceramic", "marble",
)
#: How a state reads as an adjective in an instruction ("the switched-on TV").
STATE_WORDS: dict[str, str] = {
    "on": "switched-on", "off": "switched-off", "open": "open", "closed": "closed",
    "running": "running", "idle": "idle", "full": "full", "empty": "empty",
}
STATE_OF_WORD: dict[str, str] = {w: s for s, w in STATE_WORDS.items()}

#: Anchor-free spatial relations and their surface forms, canonical form first.
RELATION_WORDS: dict[str, tuple[str, ...]] = {
    "by_window": ("by the window", "near the window"),
    "against_wall": ("against the wall",),
    "in_corner": ("in the corner",),
    "by_door": ("by the door", "near the door"),
    "by_doorway": ("by the doorway", "near the doorway"),
}
NEXT_TO_WORDS: tuple[str, ...] = ("next to", "beside")
#: The three ways into a room: an open gap, a door, a glass door.
DOOR_KINDS: tuple[str, ...] = ("doorway", "door", "glass door")
#: What a detector calls a door it sees: a plain one, or one it sees through.
DOOR_LABELS: frozenset[str] = frozenset({"door", "glass door"})


def is_door(label: str | None) -> bool:
    """A detected door of either kind (an open doorway is no detection, it is a gap)."""
    return label in DOOR_LABELS

#: Gerunds of verbs' first words, for the generator's "start by heading to …".
GERUNDS: dict[str, str] = {
    "go": "going", "walk": "walking", "head": "heading", "move": "moving",
    "approach": "approaching", "find": "finding", "make": "making", "navigate": "navigating",
    "proceed": "proceeding", "locate": "locating", "enter": "entering", "pass": "passing",
    "step": "stepping", "cross": "crossing", "stop": "stopping", "finish": "finishing",
    "end": "ending", "come": "coming", "get": "getting", "reach": "reaching",
    "visit": "visiting", "look": "looking", "search": "searching", "wait": "waiting",
}
ORDINALS: tuple[str, ...] = (
    "first", "second", "third", "fourth", "fifth", "sixth", "seventh", "eighth",
)


def category_of(text: str) -> str | None:
    """The category a noun phrase ends with (singular, plural or synonym, the longest
    form first: "desk chair" is a swivel chair, not a chair), or None."""
    words = category_words(text)
    return None if words is None else _FORMS[words]


def category_words(text: str) -> str | None:
    """The written form of the category ``text`` ends with (to split off modifiers)."""
    text = " ".join(text.lower().split())
    for words in _FORMS:
        if text == words or text.endswith(" " + words):
            return words
    return None
