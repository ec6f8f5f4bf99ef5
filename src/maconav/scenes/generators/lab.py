"""Laboratories: a main lab behind a glass door with islands of lab benches, fume hoods,
microscopes, sinks and shelves; a prep room with storage; a small lab office; the
corridor.

>>> scene = generate(0)
>>> sorted(r.name for r in scene.rooms)
['corridor', 'lab office', 'laboratory', 'prep room']
"""

from __future__ import annotations

from maconav.scenes.format import Scene
from maconav.scenes.generators.common import Box, Builder, Rng, exterior_sides, split_band


def _islands(b: Builder, box: Box) -> None:
    """Islands of back-to-back benches, stools around, microscopes at bench ends."""
    rng = b.rng
    per_row = max(1, (box.w - 3) // 4)
    x0 = box.x + 1 + (box.w - 2 - per_row * 4 + 1) // 2
    tops = [box.y + 1] if box.h < 11 else [box.y + 1, box.y + 6]
    for top in tops:
        for k in range(per_row):
            bx = x0 + 4 * k
            colour = rng.choice(("white", "grey", "black"))
            for dy in (1, 2):
                b.place("lab bench", bx, top + dy, color=colour, room=box.name)
            if k < per_row - 1:
                for dy in (1, 2):  # the gap column between two benches of a row
                    if rng.chance(0.45):
                        b.place("microscope", bx + 3, top + dy, room=box.name)
            for dy in (0, 3):
                if rng.chance(0.5):
                    b.place("chair", bx + rng.int(0, 2), top + dy, color=rng.choice(
                        ("black", "grey", "white")), room=box.name)
    if len(tops) == 2:
        aisle_y = tops[0] + 4
        b.region("aisle between the lab benches",
                 [(x, aisle_y) for x in range(box.x, box.x1 + 1)])


def _laboratory(b: Builder, box: Box) -> None:
    rng = b.rng
    _islands(b, box)
    for _ in range(rng.int(1, 3)):
        b.against(box, "fume hood", side=rng.choice(("west", "east", "south")))
    for _ in range(rng.int(1, 2)):
        b.against(box, "sink")
    for _ in range(rng.int(1, 2)):
        b.against(box, "shelf")
    for _ in range(rng.int(0, 2)):
        b.against(box, "microscope")
    b.anywhere(box, "bin")
    if rng.chance(0.5):
        b.corner(box, "potted plant")


def _prep_room(b: Builder, box: Box) -> None:
    rng = b.rng
    for _ in range(rng.int(2, 3)):
        b.against(box, "shelf")
    for _ in range(rng.int(1, 2)):
        b.against(box, "cabinet")
    if rng.chance(0.6):
        b.against(box, "fridge")
    if rng.chance(0.5):
        b.against(box, "sink")
    b.anywhere(box, "bin")


def _lab_office(b: Builder, box: Box) -> None:
    rng = b.rng
    for _ in range(rng.int(1, 2)):
        desk = b.against(box, "desk")
        if desk is None:
            continue
        b.next_to(desk, "computer")
        b.next_to(desk, "swivel chair", color=rng.choice(("black", "grey", "blue")))
    if rng.chance(0.5):
        b.against(box, "printer")
    b.against(box, "shelf")
    b.corner(box, "potted plant")
    if rng.chance(0.5):
        b.anywhere(box, "bin")


def generate(seed: int) -> Scene:
    """A seeded laboratory floor (cell size 0.5 m)."""
    rng = Rng("lab", seed)
    width, height = rng.int(28, 32), rng.int(17, 19)
    b = Builder(rng, f"lab-{seed}", "lab", width, height)
    band_h = height - 5
    rooms = split_band(rng, b, 1, width - 2, 1, band_h, [
        ("laboratory", "laboratory", 13), ("prep room", "storage room", 5),
        ("lab office", "office", 6)])
    corridor = b.room("corridor", "corridor", 1, height - 3, width - 2, 2)
    by_name = {r.name: r for r in rooms}
    lab, prep, office = by_name["laboratory"], by_name["prep room"], by_name["lab office"]
    for room in rooms:
        for side in exterior_sides(b, room):
            if side != "south":
                b.windows(room, side)
    b.door(lab, corridor, "G")
    if rng.chance(0.4):
        b.door(lab, corridor, "D")
    b.door(prep, corridor, "D")
    b.door(office, corridor, "+")
    for a, c, kind, p in ((lab, prep, "D", 0.6), (lab, office, "+", 0.3)):
        if b.shared_wall(a, c) and rng.chance(p):
            b.door(a, c, kind)
    _laboratory(b, lab)
    _prep_room(b, prep)
    _lab_office(b, office)
    for _ in range(rng.int(1, 2)):
        b.against(corridor, "potted plant", side="south")
    b.against(corridor, "bin", side="south")
    return b.build()
