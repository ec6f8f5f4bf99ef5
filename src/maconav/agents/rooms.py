"""Rooms from the robot's own map: segmented at the doors and doorways it has seen, named
from what it has seen in them.

**Segmentation.** The cells the robot has seen (:class:`~maconav.agents.relations.
Surroundings`) are cut at doors (landmarks labelled ``door``) and at open doorways: a
run of at most :data:`MAX_DOORWAY` free cells through a one-cell-thick wall, i.e. with a
wall at both ends of the run, seen floor on both sides of it, and seen floor on both
sides of each end wall (a two-cell-wide corridor, walled all along, is no doorway). The
rest is flood-filled into segments; a door or doorway joins the segments beside it.

**Naming.** Each segment's objects (one per footprint) are scored against the room-kind
table :data:`ROOM_KINDS`, a multinomial naive Bayes over the expected number of objects
of each category in a room of that kind, times a shape factor (corridors, hallways and
receptions are long and thin) and a building prior: the building type (office floor,
laboratory, home, gym) inferred from every object the robot has seen, so that a long thin
room of a home is a hallway and of an office floor a corridor. A segment whose best kind
has posterior below :data:`CONFIDENT` is ``"unknown"``; so is one with no object.

The table is written for rooms in general, not for one generator: the categories are the
detector's (:data:`maconav.vocabulary.NOUNS`), the kinds the scene format's room types
plus two common sub-kinds (a studio is an exercise room with mirrors and bikes; a prep
room is a storage room). See ``docs/rooms.md``.

>>> kind_of("the prep room").name, kind_of("main office").name, kind_of("lab").name
('storage room', 'office', 'laboratory')
>>> kind_of("the garage") is None
True
"""

from __future__ import annotations

import math
from collections import Counter, deque
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

from maconav.agents.relations import Cell, Surroundings
from maconav.map import GeoTopoMap
from maconav.vocabulary import DOOR_LABELS, NOUNS, is_door

MAX_DOORWAY = 3
CONFIDENT = 0.6
#: What exploring a room that will not hold the target is worth (:meth:`RoomMap.search_worth`).
UNLIKELY = 0.25
UNKNOWN = "unknown"
_SIDES = ((1, 0), (-1, 0), (0, 1), (0, -1))
#: Things that are no room content: the room's own boundary and its openings.
_FIXTURES = frozenset({"wall", "window", *DOOR_LABELS})
_SMOOTHING = 0.08
BUILDINGS = ("office", "lab", "home", "gym")


@dataclass(frozen=True)
class RoomKind:
    """One kind of room: the label the agents give it, the names instructions call it by,
    and how many objects of each category such a room typically holds."""

    name: str
    aliases: tuple[str, ...]
    typical: Mapping[str, float]
    buildings: tuple[str, ...]
    circulation: bool = False
    """a corridor, hallway or reception: long and thin, doors off it"""

    def likelihood(self, category: str) -> float:
        total = sum(self.typical.values()) + _SMOOTHING * len(NOUNS)
        return (self.typical.get(category, 0.0) + _SMOOTHING) / total


def _kind(name: str, aliases: str, buildings: str, typical: str,
          circulation: bool = False) -> RoomKind:
    counts = {}
    for item in typical.split(","):
        category, _, count = item.strip().rpartition(" ")
        assert category in NOUNS, category
        counts[category] = float(count)
    return RoomKind(name, tuple(a.strip() for a in aliases.split(",") if a.strip()),
                    counts, tuple(buildings.split()), circulation)


#: The room-kind table: label, the names instructions use, the buildings it is found in,
#: and the expected number of objects per category ("desk 6": about six desks).
ROOM_KINDS: tuple[RoomKind, ...] = (
    _kind("office", "office, lab office, study, home office, workroom", "office lab home",
          "desk 5, swivel chair 4, computer 2.5, whiteboard 0.8, printer 0.5, cabinet 1, "
          "shelf 0.8, potted plant 1, bin 1, water dispenser 0.3"),
    _kind("meeting room", "meeting room, conference room, boardroom", "office",
          "table 1, swivel chair 3, chair 3, whiteboard 1, tv 0.6, potted plant 1, bin 0.5"),
    _kind("print room", "print room, copy room, printer room", "office",
          "printer 2, shelf 1.5, cabinet 1.5, computer 0.4, bin 0.5, potted plant 0.5"),
    _kind("laboratory", "laboratory, lab, wet lab", "lab",
          "lab bench 6, microscope 2, chair 2, fume hood 2, sink 1.5, shelf 1.5, bin 1, "
          "potted plant 0.5"),
    _kind("storage room", "storage room, prep room, storeroom, store room, supply room",
          "lab home",
          "shelf 2.5, cabinet 1.5, fridge 0.6, sink 0.5, bin 1"),
    _kind("living room", "living room, lounge, sitting room", "home",
          "sofa 1, armchair 1.5, tv 1, coffee table 1, shelf 0.6, potted plant 1.5, bin 0.5"),
    _kind("kitchen", "kitchen, kitchenette", "home office",
          "fridge 1, sink 1, microwave 1, coffee machine 1, table 1, chair 3, bin 1, "
          "potted plant 0.5"),
    _kind("dining room", "dining room", "home", "table 1, chair 4, shelf 0.5, potted plant 0.5"),
    _kind("bedroom", "bedroom, guest room", "home",
          "bed 1, wardrobe 1, desk 0.4, chair 0.4, tv 0.3, potted plant 1"),
    _kind("bathroom", "bathroom, restroom, toilet, washroom", "home office gym",
          "sink 1, bin 1, cabinet 0.5, potted plant 0.3, mirror 0.3"),
    _kind("gym", "gym, workout floor, fitness room", "gym",
          "treadmill 5, bench press 3, exercise bike 3, dumbbell rack 1.5, mirror 2.5, "
          "water dispenser 1, bin 1.5, potted plant 1"),
    _kind("studio", "studio, exercise studio, yoga studio", "gym",
          "mirror 1.5, exercise bike 2, potted plant 1"),
    _kind("locker room", "locker room, changing room", "gym",
          "locker 4, sink 1, bin 1, mirror 0.5"),
    _kind("reception", "reception, lobby, front desk", "gym",
          "desk 1, computer 1, swivel chair 1, water dispenser 1, potted plant 1.5, sofa 0.6, "
          "bin 1", circulation=True),
    _kind("corridor", "corridor, passage, passageway", "office lab",
          "potted plant 2, bin 1.5, water dispenser 0.5", circulation=True),
    _kind("hallway", "hallway, hall, landing", "home",
          "potted plant 1.5, shelf 0.5", circulation=True),
)
_BY_NAME = {k.name: k for k in ROOM_KINDS}


def kind_of(name: str) -> RoomKind | None:
    """The room kind an instruction's room name means: an alias, else the alias whose
    last word is the name's last word ("main office" → office); None if unknown."""
    text = " ".join(name.lower().replace("the ", " ").split())
    for kind in ROOM_KINDS:
        if text in kind.aliases:
            return kind
    head = text.rpartition(" ")[2]
    for kind in ROOM_KINDS:
        if any(alias.rpartition(" ")[2] == head for alias in kind.aliases):
            return kind
    return None


@dataclass
class Segment:
    """One room the robot has seen (part of)."""

    index: int
    cells: set[Cell]
    objects: Counter[str] = field(default_factory=Counter)
    posterior: dict[str, float] = field(default_factory=dict)

    @property
    def label(self) -> str:
        if not self.posterior:
            return UNKNOWN
        best = max(self.posterior, key=self.posterior.__getitem__)
        return best if self.posterior[best] >= CONFIDENT else UNKNOWN

    def probability(self, kind: str) -> float:
        return self.posterior.get(kind, 0.0)


@dataclass
class RoomMap:
    """The segments, which one each cell belongs to, and the openings between them."""

    segments: list[Segment]
    room_of: dict[Cell, int]
    openings: dict[Cell, set[int]]
    """door and doorway cells → the segments beside them"""

    def segment_at(self, cell: Cell) -> Segment | None:
        i = self.room_of.get(cell)
        return None if i is None else self.segments[i]

    def label_at(self, cell: Cell) -> str:
        segment = self.segment_at(cell)
        return UNKNOWN if segment is None else segment.label

    def in_room(self, cell: Cell, room: str) -> bool | None:
        """Is ``cell`` in a room the instruction calls ``room``? True when its segment is
        confidently of that kind, False when it is confidently of another kind, or the
        kind is all but ruled out (posterior below 5 %, two objects or more seen), None
        otherwise (and for names the table does not know)."""
        kind = kind_of(room)
        segment = self.segment_at(cell)
        if kind is None or segment is None or not segment.posterior:
            return None
        label = segment.label
        if label == kind.name:
            return True
        if label != UNKNOWN or (segment.probability(kind.name) < 0.05
                                and sum(segment.objects.values()) >= 2):
            return False
        return None

    def search_worth(self, cell: Cell, category: str | None, room: str | None) -> float:
        """What exploring on from ``cell`` is worth when looking for ``category`` (in
        ``room``), from the room it is in: 1 where that room is unseen or may well hold
        it; :data:`UNLIKELY` where the room is confidently not the one named; down to
        that where the kinds the room may be rarely hold the category (the table's
        expected counts, capped at one)."""
        segment = self.segment_at(cell)
        if segment is None or not segment.posterior:
            return 1.0
        if room is not None and self.in_room(cell, room) is False:
            return UNLIKELY
        if category is None:
            return 1.0
        expected = sum(p * min(1.0, _BY_NAME[k].typical.get(category, 0.0))
                       for k, p in segment.posterior.items())
        return UNLIKELY + (1.0 - UNLIKELY) * expected

    def cells_of(self, room: str) -> list[Cell]:
        """Cells of the segments confidently of the kind ``room`` names."""
        kind = kind_of(room)
        if kind is None:
            return []
        return sorted(c for s in self.segments if s.label == kind.name for c in s.cells)


def _floor_cells(s: Surroundings) -> set[Cell]:
    """Seen cells that are neither wall, window nor door (objects stand on floor)."""
    return {c for c in (*s.known, *s.things)
            if not s.solid(c) and not is_door(s.things.get(c, ("",))[0])}


def doorway_cells(s: Surroundings, floor: set[Cell] | None = None) -> set[Cell]:
    """Open doorways: runs of free cells through a one-cell-thick wall (module doc). A
    door may end a run as the wall does: a doorway beside a door."""
    floor = _floor_cells(s) if floor is None else floor
    out: set[Cell] = set()
    for c in floor:
        if c in s.things or c in out:
            continue
        for (ax, ay), (px, py) in (((1, 0), (0, 1)), ((0, 1), (1, 0))):
            if not _bounds(s, (c[0] - ax, c[1] - ay)):
                continue  # runs are tried from their first cell only
            run = _run(s, floor, c, (ax, ay))
            if run is None:
                continue
            (x0, y0), (x1, y1) = run[0], run[-1]
            ends = ((x0 - ax, y0 - ay), (x1 + ax, y1 + ay))
            sides_open = all((x + px, y + py) in floor and (x - px, y - py) in floor
                             for x, y in run)
            thin_wall = all((ex + px, ey + py) in floor and (ex - px, ey - py) in floor
                            for ex, ey in ends)
            if sides_open and thin_wall:
                out.update(run)
    return out


def _bounds(s: Surroundings, c: Cell) -> bool:
    """Can ``c`` end a doorway: wall, window or door."""
    return s.solid(c) or is_door(s.things.get(c, ("",))[0])


def _run(s: Surroundings, floor: set[Cell], c: Cell, axis: Cell) -> list[Cell] | None:
    """The free cells from ``c`` along ``axis`` up to a wall or door, if at most
    :data:`MAX_DOORWAY` long (``c`` follows a solid cell)."""
    ax, ay = axis
    run = [c]
    while True:
        n = (run[-1][0] + ax, run[-1][1] + ay)
        if _bounds(s, n):
            return run
        if n not in floor or n in s.things or len(run) == MAX_DOORWAY:
            return None
        run.append(n)


def segment(s: Surroundings) -> RoomMap:
    """Cut the seen cells into rooms and name them (module doc)."""
    doors = {c for c, (label, _) in s.things.items() if is_door(label)}
    floor = _floor_cells(s)
    cuts = doors | doorway_cells(s, floor)
    floor -= cuts
    room_of: dict[Cell, int] = {}
    segments: list[Segment] = []
    for seed in sorted(floor):
        if seed in room_of:
            continue
        cells = _flood(seed, floor, room_of, len(segments))
        segments.append(Segment(len(segments), cells))
    counted: set[Cell] = set()
    for c, (label, _) in sorted(s.things.items()):
        if label in _FIXTURES or c in counted or c not in room_of:
            continue
        footprint = s.footprint(c)
        counted |= footprint
        segments[room_of[c]].objects[label] += 1
    openings: dict[Cell, set[int]] = {}
    for c in cuts:
        beside = {room_of[n] for n in _neighbours(c) if n in room_of}
        openings[c] = beside
    _name(segments, s)
    return RoomMap(segments, room_of, openings)


def _neighbours(c: Cell) -> Iterable[Cell]:
    return ((c[0] + dx, c[1] + dy) for dx, dy in _SIDES)


def _flood(seed: Cell, floor: set[Cell], room_of: dict[Cell, int], index: int) -> set[Cell]:
    cells = {seed}
    room_of[seed] = index
    queue = deque([seed])
    while queue:
        c = queue.popleft()
        for n in _neighbours(c):
            if n in floor and n not in room_of:
                room_of[n] = index
                cells.add(n)
                queue.append(n)
    return cells


def building_posterior(objects: Counter[str]) -> dict[str, float]:
    """P(building type | every object seen): each building's categories are the mean of its
    rooms' (circulation spaces left out)."""
    logs = {}
    for building in BUILDINGS:
        kinds = [k for k in ROOM_KINDS if building in k.buildings and not k.circulation]
        logs[building] = sum(n * math.log(sum(k.likelihood(c) for k in kinds) / len(kinds))
                             for c, n in objects.items())
    return _normalise(logs)


def _shape(cells: set[Cell]) -> tuple[int, int]:
    xs = [x for x, _ in cells]
    ys = [y for _, y in cells]
    w, h = max(xs) - min(xs) + 1, max(ys) - min(ys) + 1
    return min(w, h), max(w, h)


def _name(segments: list[Segment], s: Surroundings) -> None:
    everything: Counter[str] = Counter()
    for seg in segments:
        everything.update(seg.objects)
    buildings = building_posterior(everything)
    for seg in segments:
        if not seg.objects:
            continue
        short, long_ = _shape(seg.cells)
        thin = short <= 3 and long_ >= 10
        logs = {}
        for kind in ROOM_KINDS:
            prior = sum(buildings[b] for b in kind.buildings if b in buildings) + 0.02
            shape = (6.0 if thin else 0.1 if short >= 5 else 1.0) if kind.circulation else \
                (0.3 if thin else 1.0)
            logs[kind.name] = math.log(prior * shape) + sum(
                n * math.log(kind.likelihood(c)) for c, n in seg.objects.items())
        seg.posterior = _normalise(logs)


def _normalise(logs: Mapping[str, float]) -> dict[str, float]:
    top = max(logs.values())
    weights = {k: math.exp(v - top) for k, v in logs.items()}
    total = sum(weights.values())
    return {k: w / total for k, w in weights.items()}


def kind_names() -> list[str]:
    """Every label the agents may give a room (besides ``unknown``)."""
    return list(_BY_NAME)


def visited_labels(m: GeoTopoMap) -> list[tuple[float, float, str]]:
    """(x, y, room label) of every cell the robot stood on, labelled with the whole map
    (what the agents believe at the end of the episode), in order of first visit."""
    rooms = segment(Surroundings.from_map(m))
    out, seen = [], set()
    for pose in m.poses:
        cell = m.snap(pose.x, pose.y)
        if cell not in seen:
            seen.add(cell)
            x, y = m.position(m.vertex_at(pose.x, pose.y))
            out.append((x, y, rooms.label_at(cell)))
    return out
