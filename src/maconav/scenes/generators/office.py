"""Office floors: an open-plan office with desk clusters, a meeting room behind a glass
door, a print room, and the corridor they open onto.

The office has two clusters of desks (back to back, swivel chairs on the outside,
computers in some gaps between desks) with the aisle between the desks between them,
windows along the outer wall, whiteboards, printers and cabinets against the walls,
potted plants in corners and bins anywhere.

>>> scene = generate(0)
>>> scene.scenario, sorted(r.name for r in scene.rooms)
('office', ['corridor', 'meeting room', 'office', 'print room'])
"""

from __future__ import annotations

from maconav.scenes.format import Scene
from maconav.scenes.generators.common import Box, Builder, Rng, exterior_sides, split_band

CHAIR_COLOURS = ("black", "black", "grey", "blue", "red")


def _desk_clusters(b: Builder, box: Box) -> None:
    rng = b.rng
    blocks = (box.w - 1) // 5
    x0 = box.x + 1 + (box.w - 1 - blocks * 5) // 2
    clusters = [box.y] if box.h < 10 else [box.y, box.y + 5]
    for top in clusters:
        chair_rows = (top, top + 3)
        desk_rows = (top + 1, top + 2)
        desks = []
        for k in range(blocks):
            bx = x0 + 5 * k
            for dy in desk_rows:
                colour = rng.choice(("brown", "white", "grey"))
                for dx in (0, 2):
                    desk = b.place("desk", bx + dx, dy, color=colour, room=box.name)
                    if desk is not None:
                        desks.append(desk)
            for dy in desk_rows:  # the gap after the block: a computer between two desks
                if k < blocks - 1 and rng.chance(0.4):
                    b.place("computer", bx + 4, dy, room=box.name)
        for desk in desks:
            if rng.chance(0.15):
                continue
            row = chair_rows[0] if desk.at[1] == desk_rows[0] else chair_rows[1]
            b.place("swivel chair", desk.at[0] + rng.int(0, 1), row,
                    color=rng.choice(CHAIR_COLOURS), room=box.name)
    if len(clusters) == 2:
        aisle_y = box.y + 4
        b.region("aisle between the desks", [(x, aisle_y) for x in range(box.x, box.x1 + 1)])


def _office(b: Builder, box: Box) -> None:
    rng = b.rng
    _desk_clusters(b, box)
    b.against(box, "whiteboard", side=rng.choice(("west", "east", "south")))
    if rng.chance(0.7):
        b.against(box, "printer", side="south")
    for _ in range(rng.int(1, 2)):
        b.against(box, "cabinet")
    for _ in range(rng.int(1, 3)):
        b.corner(box, "potted plant")
    for _ in range(rng.int(1, 2)):
        b.anywhere(box, "bin")
    if rng.chance(0.4):
        b.against(box, "water dispenser")


def _meeting(b: Builder, box: Box) -> None:
    rng = b.rng
    tw, th = (2, 3) if box.w < 8 else (3, 2)
    tx = box.x + (box.w - tw) // 2
    ty = box.y + (box.h - th) // 2 + rng.int(-1, 1)
    table = b.place("table", tx, ty, size=(tw, th), room=box.name)
    chair = rng.choice(("swivel chair", "chair"))
    colour = rng.choice(CHAIR_COLOURS)
    if table is not None:
        if th >= tw:
            seats = [(tx - 1, ty + j) for j in range(th)] + [(tx + tw, ty + j) for j in range(th)]
        else:
            seats = [(tx + i, ty - 1) for i in range(tw)] + [(tx + i, ty + th) for i in range(tw)]
        for x, y in seats:
            if rng.chance(0.75):
                b.place(chair, x, y, color=colour if rng.chance(0.8) else None, room=box.name)
    b.against(box, "whiteboard")
    if rng.chance(0.6):
        b.against(box, "tv")
    b.corner(box, "potted plant")
    if rng.chance(0.5):
        b.anywhere(box, "bin")


def _print_room(b: Builder, box: Box) -> None:
    rng = b.rng
    for _ in range(rng.int(1, 2)):
        printer = b.against(box, "printer")
        if printer is not None and rng.chance(0.3):
            b.next_to(printer, "bin")
    b.against(box, "shelf")
    for _ in range(rng.int(1, 2)):
        b.against(box, "cabinet")
    if rng.chance(0.5):
        b.corner(box, "potted plant")
    if rng.chance(0.4):
        b.against(box, "computer")


def _corridor(b: Builder, box: Box) -> None:
    rng = b.rng
    for _ in range(rng.int(1, 3)):
        b.against(box, "potted plant", side="south")
    for _ in range(rng.int(1, 2)):
        b.against(box, "bin", side="south")
    if rng.chance(0.5):
        b.against(box, "water dispenser", side="south")


def generate(seed: int) -> Scene:
    """A seeded office floor (cell size 0.5 m)."""
    rng = Rng("office", seed)
    width, height = rng.int(28, 32), rng.int(17, 19)
    b = Builder(rng, f"office-{seed}", "office", width, height)
    band_h = height - 5
    rooms = split_band(rng, b, 1, width - 2, 1, band_h, [
        ("office", "office", 12), ("meeting room", "meeting room", rng.int(6, 7)),
        ("print room", "print room", 5)])
    corridor = b.room("corridor", "corridor", 1, height - 3, width - 2, 2)
    by_name = {r.name: r for r in rooms}
    office, meeting, printing = by_name["office"], by_name["meeting room"], by_name["print room"]
    for room in rooms:
        for side in exterior_sides(b, room):
            if side != "south":
                b.windows(room, side)
    b.door(office, corridor, "+", width=rng.choice((1, 1, 2)))
    if rng.chance(0.35):
        b.door(office, corridor, "+")
    b.door(meeting, corridor, "G")
    b.door(printing, corridor, "D")
    for a, c, kind, p in ((office, meeting, "D", 0.5), (office, printing, "+", 0.3)):
        if b.shared_wall(a, c) and rng.chance(p):
            b.door(a, c, kind)
    _office(b, office)
    _meeting(b, meeting)
    _print_room(b, printing)
    _corridor(b, corridor)
    return b.build()
