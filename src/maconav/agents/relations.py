"""Spatial relations the rule-based agents can check from what they have seen.

An instruction names an object "by the window", "against the wall", "in the corner",
"by the door", "next to the fridge", "opposite the TV" (across open floor, the first
thing straight out from one side) or "between the two desks". Those relations are
about the object's surroundings, which the robot sees as walls (obstacles that are no
landmark), windows, doors and other landmarks. :class:`Surroundings` is that picture on
the lattice of cells, built from one scene description (the verifier) or from the whole
GeoTopoMap (the executor); :func:`relation_holds` answers True, False, or None when the
cells that decide it have not been seen yet.

What is not checked here: the room an object is in and relations to open doorways
(:mod:`maconav.agents.qualifiers` checks both on the rooms segmented from the map), and
materials, which the detector does not report.

>>> s = Surroundings(step=1.0)
>>> s.things[(2, 0)] = ("desk", "brown"); s.things[(2, 1)] = ("window", None)
>>> s.known |= {(1, 0), (3, 0), (2, -1), (1, 1), (3, 1), (1, -1), (3, -1)}
>>> relation_holds(LandmarkSpec(label="desk", relation="by_window"), s, (2, 0))
True
>>> relation_holds(LandmarkSpec(label="desk", relation="against_wall"), s, (2, 0))
False
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

from maconav.map import CellStatus, GeoTopoMap, snap
from maconav.types import AnchorSpec, LandmarkSpec, SceneDescription
from maconav.vocabulary import is_door

Cell = tuple[int, int]
_SIDES4 = ((1, 0), (-1, 0), (0, 1), (0, -1))
_AROUND8 = (*_SIDES4, (1, 1), (1, -1), (-1, 1), (-1, -1))
#: Things that make up a room's boundary: "against the wall" and corners are made of them.
_SOLID = ("wall", "window")
#: How far across the floor "opposite" looks, in cells.
ACROSS = 8
#: Typical footprints (long side, short side) in metres of furniture often placed side by
#: side: what tells two adjacent desks of one colour apart. Common sizes, not a scene's.
TYPICAL_SIZE: dict[str, tuple[float, float]] = {
    "desk": (1.0, 0.5), "lab bench": (1.5, 0.5), "shelf": (1.0, 0.5),
    "dumbbell rack": (1.0, 0.5), "mirror": (1.0, 0.5), "whiteboard": (1.0, 0.5),
    "wardrobe": (1.0, 0.5), "fume hood": (1.0, 0.5), "treadmill": (1.0, 0.5),
    "bench press": (1.0, 0.5), "sofa": (1.5, 0.5), "coffee table": (1.0, 0.5),
    "tv": (1.0, 0.5),
    # small things, half a metre or less across: a row of them is so many of them
    "chair": (0.5, 0.5), "swivel chair": (0.5, 0.5), "computer": (0.5, 0.5),
    "printer": (0.5, 0.5), "microscope": (0.5, 0.5), "bin": (0.5, 0.5),
    "potted plant": (0.5, 0.5), "water dispenser": (0.5, 0.5), "microwave": (0.5, 0.5),
    "coffee machine": (0.5, 0.5), "locker": (0.5, 0.5),
}


@dataclass
class Surroundings:
    """What is known about each lattice cell: a labelled thing, a wall, or seen empty."""

    step: float
    things: dict[Cell, tuple[str, str | None]] = field(default_factory=dict)
    walls: set[Cell] = field(default_factory=set)
    known: set[Cell] = field(default_factory=set)
    """cells seen (free or not); cells in ``things`` and ``walls`` count as seen too"""
    reports_states: bool = False
    """the detector has reported an object's state ("on", "open", …): one it saw without
    a state has none to report"""

    def note_state(self, label: str, state: str | None) -> None:
        if state is not None and not is_door(label):
            self.reports_states = True

    def cell(self, x: float, y: float) -> Cell:
        return snap(x, y, self.step)

    @classmethod
    def from_description(cls, description: SceneDescription, step: float) -> Surroundings:
        s = cls(step)
        for lm in description.landmarks:
            s.things[s.cell(lm.x, lm.y)] = (lm.label, lm.color)
            s.note_state(lm.label, lm.state)
        for x, y in description.obstacles:
            if s.cell(x, y) not in s.things:
                s.walls.add(s.cell(x, y))
        s.known |= {s.cell(x, y) for x, y in (*description.free_space, *description.passable)}
        return s

    @classmethod
    def from_map(cls, m: GeoTopoMap) -> Surroundings:
        s = cls(m.step)
        for sighting in m.landmarks():
            s.things[m.lattice(sighting.vertex)] = (sighting.label, sighting.color)
            s.note_state(sighting.label, sighting.state)
        for ij, status in m.cells():
            if status is CellStatus.UNKNOWN:
                continue
            s.known.add(ij)
            if status is CellStatus.OCCUPIED and ij not in s.things:
                s.walls.add(ij)
        return s

    def seen(self, c: Cell) -> bool:
        return c in self.known or c in self.things or c in self.walls

    def solid(self, c: Cell) -> bool:
        return c in self.walls or self.things.get(c, ("",))[0] in _SOLID

    def footprint(self, c: Cell) -> set[Cell]:
        """The cells of the object at ``c``: the 4-connected cells with its label and
        colour, cut into instances of the category's typical size (:data:`TYPICAL_SIZE`)
        when they fill a rectangle several instances tile (two desks side by side)."""
        what = self.things.get(c)
        if what is None:
            return {c}
        out, todo = {c}, [c]
        while todo:
            x, y = todo.pop()
            for dx, dy in _SIDES4:
                n = (x + dx, y + dy)
                if n not in out and self.things.get(n) == what:
                    out.add(n)
                    todo.append(n)
        return self._instance(c, out, what[0])

    def _instance(self, c: Cell, cells: set[Cell], label: str) -> set[Cell]:
        size = TYPICAL_SIZE.get(label)
        if size is None:
            return cells
        long_, short = (max(1, round(m / self.step)) for m in size)
        xs, ys = [x for x, _ in cells], [y for _, y in cells]
        x0, y0 = min(xs), min(ys)
        w, h = max(xs) - x0 + 1, max(ys) - y0 + 1
        if len(cells) <= long_ * short or len(cells) != w * h:
            return cells
        for tw, th in ((long_, short), (short, long_)):
            if w % tw == 0 and h % th == 0:
                ox = x0 + (c[0] - x0) // tw * tw
                oy = y0 + (c[1] - y0) // th * th
                return {(ox + i, oy + j) for i in range(tw) for j in range(th)}
        return cells


def _around(cells: Iterable[Cell], offsets: tuple[Cell, ...]) -> set[Cell]:
    cells = set(cells)
    return {(x + dx, y + dy) for x, y in cells for dx, dy in offsets} - cells


def _is(anchor: AnchorSpec, thing: tuple[str, str | None] | None) -> bool:
    return thing is not None and thing[0] == anchor.label and \
        (anchor.color is None or thing[1] == anchor.color)


def _decide(found: bool, cells: Iterable[Cell], s: Surroundings) -> bool | None:
    """True if found; False if every deciding cell has been seen; None otherwise."""
    if found:
        return True
    return False if all(s.seen(c) for c in cells) else None


def _opposite(anchor: AnchorSpec, s: Surroundings, cells: set[Cell]) -> bool | None:
    """Facing the anchor across open floor: straight out from a side of the object, over
    at least one free cell and up to :data:`ACROSS` cells, the first thing met is the
    anchor. None while a line ends in cells not seen yet."""
    unseen = False
    for x, y in cells:
        for dx, dy in _SIDES4:
            if (x + dx, y + dy) in cells:
                continue
            for k in range(1, ACROSS + 1):
                c = (x + k * dx, y + k * dy)
                if not s.seen(c):
                    unseen = True
                    break
                if c in s.things or s.solid(c):
                    if k > 1 and _is(anchor, s.things.get(c)):
                        return True
                    break
    return None if unseen else False


def relation_holds(spec: LandmarkSpec, s: Surroundings, at: Cell) -> bool | None:
    """Does the spec's relation hold for the object at lattice cell ``at``?

    None: the relation is not one rules observe, or the cells that decide it are unseen.
    """
    relation = spec.relation
    if relation is None:
        return True
    # an object among others of its kind ("the chair between the two chairs") cannot be
    # told from them by a footprint that merges them: it is its own cell, or for
    # furniture of a typical size ("the desk beside the brown desk") its own instance,
    # so that it is never its own anchor
    alike = any(a.label == spec.label for a in spec.anchors)
    cells = {at} if alike and spec.label not in TYPICAL_SIZE else s.footprint(at)
    ring8, ring4 = _around(cells, _AROUND8), _around(cells, _SIDES4)
    if relation == "by_window":
        return _decide(any(s.things.get(c, ("",))[0] == "window" for c in ring8), ring8, s)
    if relation == "against_wall":
        return _decide(any(c in s.walls for c in ring4), ring4, s)
    if relation == "by_door":
        return _decide(any(is_door(s.things.get(c, ("",))[0]) for c in ring8), ring8, s)
    if relation == "in_corner":
        corner = any((s.solid((x - 1, y)) or s.solid((x + 1, y))) and
                     (s.solid((x, y - 1)) or s.solid((x, y + 1))) for x, y in cells)
        return _decide(corner, ring4, s)
    if relation == "next_to" and spec.anchors:
        return _decide(any(_is(spec.anchors[0], s.things.get(c)) for c in ring8), ring8, s)
    if relation == "opposite" and spec.anchors:
        return _opposite(spec.anchors[0], s, cells)
    if relation == "between" and len(spec.anchors) == 2:
        a, b = spec.anchors
        deciding = set()
        for x, y in cells:
            for dx, dy in ((1, 0), (0, 1)):
                p, q = (x - dx, y - dy), (x + dx, y + dy)
                if p in cells or q in cells:
                    continue
                deciding |= {p, q}
                tp, tq = s.things.get(p), s.things.get(q)
                if (_is(a, tp) and _is(b, tq)) or (_is(a, tq) and _is(b, tp)):
                    return True
        return _decide(False, deciding, s)
    return None
