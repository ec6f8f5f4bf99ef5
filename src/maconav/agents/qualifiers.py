"""Checking a phrase's qualifiers against what the robot has seen, for the executor and
the verifier alike.

An object phrase's category, colour and state are read off a detection
(``LandmarkSpec.accepts``); its relation (:mod:`maconav.agents.relations`) and its room
(:mod:`maconav.agents.rooms`) need the surroundings. :class:`Evidence` answers each
True, False or None (not decidable yet) for one candidate. A place — a room, a declared
region, a door or a doorway — is a set of cells to stand on: :meth:`Evidence.place_cells`
returns the cells known to be it and the cells that may be it.

Declared regions are checked by geometry from their name: "the aisle between the desks"
is a free cell with desks on both sides along one line (within :data:`REACH` cells,
nothing solid in between), "the aisle behind the treadmills" / "by" / "along" / "next to"
a free cell touching one. A name of another form cannot be checked by rules.

:class:`SeenCells` accumulates a :class:`~maconav.agents.relations.Surroundings` from a
history of scene descriptions, so the verifier judges with everything seen, as the
executor does with its map.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, field

from maconav.agents.relations import Cell, Surroundings, relation_holds
from maconav.agents.rooms import RoomMap, segment
from maconav.phrases import parse_region_phrase
from maconav.types import LandmarkSpec, SceneDescription, StepRecord
from maconav.vocabulary import DOOR_KINDS, category_of, is_door

REACH = 4
_SIDES = ((1, 0), (-1, 0), (0, 1), (0, -1))
_AROUND8 = (*_SIDES, (1, 1), (1, -1), (-1, 1), (-1, -1))
_REGION = re.compile(r"^(?:aisle|passage|area|space|gap|path|walkway|row)\b.*?\b"
                     r"(between|behind|by|along|next to|beside|near|in front of) the (.+)$")


def _all_true(verdicts: Sequence[bool | None]) -> bool | None:
    if False in verdicts:
        return False
    return True if all(v is True for v in verdicts) else None


@dataclass
class Evidence:
    """Surroundings plus the rooms segmented from them (computed when first needed)."""

    around: Surroundings
    _rooms: RoomMap | None = field(default=None, repr=False)

    @property
    def rooms(self) -> RoomMap:
        if self._rooms is None:
            self._rooms = segment(self.around)
        return self._rooms

    def qualifiers(self, spec: LandmarkSpec, cell: Cell, state: str | None = None) -> bool | None:
        """Do the state, the relation and the room hold for the object at ``cell``, seen in
        ``state``? A state the detector did not report is undecided, unless it has
        reported states of other objects: then the object has none (no match)."""
        verdicts: list[bool | None] = []
        if spec.state is not None:
            unreported = False if self.around.reports_states else None
            verdicts.append(unreported if state is None else state == spec.state)
        if spec.relation == "by_doorway":
            footprint = self.around.footprint(cell)
            ring = {(x + dx, y + dy) for x, y in footprint for dx, dy in _AROUND8} - footprint
            doorways = set(self.rooms.openings) - {c for c, t in self.around.things.items()
                                                   if is_door(t[0])}
            verdicts.append(True if ring & doorways else
                            False if all(self.around.seen(c) for c in ring) else None)
        elif spec.relation is not None:
            verdicts.append(relation_holds(spec, self.around, cell))
        if spec.room is not None:
            verdicts.append(self.rooms.in_room(cell, spec.room))
        return _all_true(verdicts)

    def place_cells(self, spec: LandmarkSpec) -> tuple[set[Cell], set[Cell]] | None:
        """(cells known to be the place, cells that may be it), or None when rules cannot
        tell the place (a room or region name they do not know)."""
        if spec.place in ("room",):
            if spec.room is None:
                return None
            from maconav.agents.rooms import kind_of

            if kind_of(spec.room) is None:
                return None
            return set(self.rooms.cells_of(spec.room)), set()
        if spec.place == "region":
            return self._region(spec.room or "")
        return self._opening(spec)

    def _opening(self, spec: LandmarkSpec) -> tuple[set[Cell], set[Cell]]:
        """Openings of the phrase's kind joining the named room(s): doors, glass doors (a
        detector tells the two apart) or open doorways. "the door" takes a glass door only
        while no plain door may be it."""
        kind = spec.place if spec.place in DOOR_KINDS else \
            "door" if spec.label == "door" else "doorway"
        names = _opening_rooms(spec)
        found = self._openings(names, kind)
        if kind == "door" and not any(found):
            return self._openings(names, "glass door")
        return found

    def _openings(self, names: list[str], kind: str) -> tuple[set[Cell], set[Cell]]:
        labels = self.around.things
        known, maybe = set(), set()
        for cell, beside in self.rooms.openings.items():
            label = labels.get(cell, ("doorway",))[0]
            if (label if is_door(label) else "doorway") != kind:
                continue
            verdict = _all_true([_touches(self.rooms, beside, name) for name in names])
            if verdict is True:
                known.add(cell)
            elif verdict is None:
                maybe.add(cell)
        return known, maybe

    def _region(self, name: str) -> tuple[set[Cell], set[Cell]] | None:
        match = _REGION.match(name)
        category = category_of(match.group(2)) if match is not None else None
        if match is None or category is None:
            return None
        s = self.around
        things = {c for c, t in s.things.items() if t[0] == category}
        cells: set[Cell] = set()
        for c in s.known:
            if c in s.things or s.solid(c):
                continue
            if match.group(1) == "between":
                if any(_hits(s, c, d, things) and _hits(s, c, (-d[0], -d[1]), things)
                       for d in ((1, 0), (0, 1))):
                    cells.add(c)
            elif any((c[0] + dx, c[1] + dy) in things for dx, dy in _AROUND8):
                cells.add(c)
        return cells, set()


def _hits(s: Surroundings, c: Cell, d: Cell, targets: set[Cell]) -> bool:
    """Walking from ``c`` along ``d``, a target is met within REACH cells before
    anything solid."""
    x, y = c
    for _ in range(REACH):
        x, y = x + d[0], y + d[1]
        if (x, y) in targets:
            return True
        if s.solid((x, y)) or not s.seen((x, y)):
            return False
    return False


def _opening_rooms(spec: LandmarkSpec) -> list[str]:
    """The rooms a door phrase names: "the door between the bathroom and the hallway" two,
    "the door into the office" one."""
    for words in spec.words:
        ref = parse_region_phrase(words)
        if ref is not None and ref.kind not in ("room", "region"):
            return [n for n in (ref.name, ref.other) if n]
    return [spec.room] if spec.room else []


def _touches(rooms: RoomMap, beside: set[int], name: str) -> bool | None:
    verdicts = []
    for i in beside:
        seg = rooms.segments[i]
        cell = next(iter(seg.cells))
        verdicts.append(rooms.in_room(cell, name))
    if True in verdicts:
        return True
    if len(beside) >= 2 and all(v is False for v in verdicts):
        return False
    return None


class SeenCells:
    """Everything a history of descriptions showed, as one Surroundings (incremental)."""

    def __init__(self, step: float) -> None:
        self.step = step
        self.around = Surroundings(step)
        self._used = 0
        self._first: object = None

    def update(self, descriptions: Sequence[SceneDescription]) -> Surroundings:
        """Take in the descriptions not seen yet (a shorter or new history starts over)."""
        first = descriptions[0] if descriptions else None
        if len(descriptions) < self._used or first is not self._first:
            self.around, self._used, self._first = Surroundings(self.step), 0, first
        for d in descriptions[self._used:]:
            self._add(d)
        self._used = len(descriptions)
        return self.around

    def from_history(self, history: Sequence[StepRecord],
                     latest: SceneDescription) -> Surroundings:
        """The history's observations and the latest capture (taking one in twice changes
        nothing)."""
        self.update([s.observation for s in history])
        self._add(latest)
        return self.around

    def _add(self, d: SceneDescription) -> None:
        s = self.around
        spotted = {s.cell(lm.x, lm.y): (lm.label, lm.color) for lm in d.landmarks}
        for lm in d.landmarks:
            s.note_state(lm.label, lm.state)
        for x, y in (*d.free_space, *d.passable):
            c = s.cell(x, y)
            s.known.add(c)
            s.walls.discard(c)
            if c not in spotted:
                s.things.pop(c, None)
        for x, y in d.obstacles:
            c = s.cell(x, y)
            if c not in spotted:
                s.walls.add(c)
        for c, thing in spotted.items():
            s.things[c] = thing
            s.walls.discard(c)
