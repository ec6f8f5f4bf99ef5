"""Homes: a living room (sofa facing the TV, a coffee table between them), a kitchen
(fridge, sink, microwave and coffee machine side by side along a counter wall, a dining
table with chairs), a bedroom, a bathroom and sometimes a study, all off a hallway.

>>> scene = generate(0)
>>> {"living room", "kitchen", "bedroom", "bathroom", "hallway"} <= {r.name for r in scene.rooms}
True
"""

from __future__ import annotations

from maconav.scenes.format import Scene, SceneObject
from maconav.scenes.generators.common import (
    SIDES,
    Box,
    Builder,
    Rng,
    exterior_sides,
    split_band,
)
from maconav.scenes.objects import CATEGORIES

_INWARD = {"north": (0, 1), "south": (0, -1), "west": (1, 0), "east": (-1, 0)}


def _facing(b: Builder, box: Box, anchor: SceneObject, side: str, category: str,
            distance: int, length: int) -> SceneObject | None:
    """An object parallel to ``anchor`` (which stands against ``side``), ``distance``
    cells into the room, centred on it."""
    dx, dy = _INWARD[side]
    (ax, ay), (aw, ah) = anchor.at, anchor.footprint
    if side in ("north", "south"):
        size = (length, 1)
        x = ax + (aw - length) // 2
        y = ay + dy * distance
    else:
        size = (1, length)
        x = ax + dx * distance
        y = ay + (ah - length) // 2
    for shift in (0, -1, 1):
        sx, sy = (x + shift, y) if side in ("north", "south") else (x, y + shift)
        got = b.place(category, sx, sy, size=size, room=box.name)
        if got is not None:
            return got
    return None


def _living_room(b: Builder, box: Box) -> None:
    rng = b.rng
    for side in rng.shuffled(SIDES):
        tv = b.against(box, "tv", side=side)
        if tv is None:
            continue
        sofa = _facing(b, box, tv, side, "sofa", 4, 3)
        if sofa is not None:
            _facing(b, box, tv, side, "coffee table", 2, 2)
            b.next_to(sofa, "armchair")
        break
    if rng.chance(0.6):
        b.anywhere(box, "armchair")
    for _ in range(rng.int(1, 2)):
        b.corner(box, "potted plant")
    if rng.chance(0.6):
        b.against(box, "shelf")
    if rng.chance(0.5):
        b.anywhere(box, "bin")


def _counter(b: Builder, box: Box, appliances: list[str]) -> list[SceneObject]:
    """Appliances side by side along one wall (tall ones in front of solid wall)."""
    rng = b.rng
    n = len(appliances)
    for side in rng.shuffled(SIDES):
        edge, wall = box.edge(side), box.wall(side)
        for i in rng.shuffled(range(len(edge) - n + 1))[:6]:
            if any(CATEGORIES[a].tall and b.ch(wall[i + k]) != "#"
                   for k, a in enumerate(appliances)):
                continue
            placed: list[SceneObject] = []
            for k, name in enumerate(appliances):
                got = b.place(name, *edge[i + k], room=box.name)
                if got is None:
                    break
                placed.append(got)
            if len(placed) == n:
                return placed
            for obj in reversed(placed):
                _remove_last(b, obj)
    return []


def _remove_last(b: Builder, obj: SceneObject) -> None:
    assert b.objects[-1] is obj, "only the latest object can be taken back"
    for c in b.cells_of.pop():
        del b.taken[c]
    b.objects.pop()
    b.counts[obj.category.replace(" ", "-")] -= 1


def _kitchen(b: Builder, box: Box) -> None:
    rng = b.rng
    _counter(b, box, rng.shuffled(["fridge", "sink", "microwave", "coffee machine"]))
    table = b.anywhere(box, "table", margin=1)
    if table is not None:
        colour = rng.choice(("brown", "white", "black"))
        for _ in range(rng.int(2, 4)):
            b.next_to(table, "chair", color=colour)
    b.anywhere(box, "bin")
    if rng.chance(0.5):
        b.corner(box, "potted plant")


def _bedroom(b: Builder, box: Box) -> None:
    rng = b.rng
    b.against(box, "bed", solid=True)
    b.against(box, "wardrobe")
    if rng.chance(0.4):
        desk = b.against(box, "desk")
        if desk is not None:
            b.next_to(desk, "chair")
    if rng.chance(0.3):
        b.against(box, "tv")
    b.corner(box, "potted plant")
    if rng.chance(0.4):
        b.anywhere(box, "bin")


def _bathroom(b: Builder, box: Box) -> None:
    rng = b.rng
    b.against(box, "sink")
    b.anywhere(box, "bin")
    if rng.chance(0.5):
        b.against(box, "cabinet")
    if rng.chance(0.3):
        b.corner(box, "potted plant")


def _study(b: Builder, box: Box) -> None:
    rng = b.rng
    desk = b.against(box, "desk")
    if desk is not None:
        b.next_to(desk, "computer")
        b.next_to(desk, "swivel chair")
    b.against(box, "shelf")
    b.corner(box, "potted plant")
    if rng.chance(0.5):
        b.anywhere(box, "bin")


def generate(seed: int) -> Scene:
    """A seeded home (cell size 0.5 m)."""
    rng = Rng("home", seed)
    width, height = rng.int(24, 28), rng.int(19, 22)
    b = Builder(rng, f"home-{seed}", "home", width, height)
    top_h = rng.int(7, 9)
    hall_y = top_h + 2
    bottom_y = hall_y + 3
    bottom_h = height - 1 - bottom_y
    top = split_band(rng, b, 1, width - 2, 1, top_h, [
        ("living room", "living room", 12), ("kitchen", "kitchen", 8)])
    bottom_specs = [("bedroom", "bedroom", 9), ("bathroom", "bathroom", 5)]
    if width - 2 - 14 - 2 >= 7 and rng.chance(0.6):
        bottom_specs.append(("study", "office", 6))
    bottom = split_band(rng, b, 1, width - 2, bottom_y, bottom_h, bottom_specs)
    hall = b.room("hallway", "hallway", 1, hall_y, width - 2, 2)
    rooms = {r.name: r for r in top + bottom}
    for room in top + bottom:
        for side in exterior_sides(b, room):
            b.windows(room, side)
    b.door(rooms["living room"], hall, "+", width=rng.choice((1, 2)))
    b.door(rooms["kitchen"], hall, rng.choice(("+", "D", "G")))
    for name in ("bedroom", "bathroom", "study"):
        if name in rooms:
            b.door(rooms[name], hall, "D")
    if rng.chance(0.6):
        b.door(rooms["living room"], rooms["kitchen"], rng.choice(("G", "G", "+")))
    _living_room(b, rooms["living room"])
    _kitchen(b, rooms["kitchen"])
    _bedroom(b, rooms["bedroom"])
    _bathroom(b, rooms["bathroom"])
    if "study" in rooms:
        _study(b, rooms["study"])
    for _ in range(rng.int(1, 2)):
        b.against(hall, "potted plant")
    if rng.chance(0.5):
        b.against(hall, "shelf")
    return b.build()
