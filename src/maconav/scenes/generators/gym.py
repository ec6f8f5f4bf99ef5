"""Gyms: a workout floor behind a glass door (treadmills in a row along the windows, the
aisle behind them, bench presses and exercise bikes in the middle, dumbbell racks and
mirrors against the walls, a water dispenser), a locker room, sometimes a studio with
mirrors, and the reception they open onto.

>>> scene = generate(0)
>>> {"gym", "locker room", "reception"} <= {r.name for r in scene.rooms}
True
"""

from __future__ import annotations

from maconav.scenes.format import Scene
from maconav.scenes.generators.common import Box, Builder, Rng, exterior_sides, split_band


def _workout_floor(b: Builder, box: Box) -> None:
    rng = b.rng
    count = min(rng.int(4, 6), (box.w - 2) // 2)
    x0 = box.x + 1 + rng.int(0, max(0, box.w - 2 - 2 * count))
    for k in range(count):
        b.place("treadmill", x0 + 2 * k, box.y, room=box.name,
                state=rng.choice(("running", "idle")))
    b.region("aisle behind the treadmills", [(x, box.y + 2) for x in range(box.x, box.x1 + 1)])
    row = box.y + 4
    for k in range(rng.int(2, 4)):
        b.place("bench press", box.x + 2 + 3 * k + rng.int(0, 1), row, room=box.name)
    bikes = rng.int(2, 4)
    bx = box.x1 - 1 - 2 * bikes
    for k in range(bikes):
        b.place("exercise bike", bx + 2 * k, row + rng.int(0, 1), room=box.name)
    wall = rng.choice(("west", "east"))
    for _ in range(rng.int(1, 2)):
        rack = b.against(box, "dumbbell rack", side=wall)
        if rack is None:
            rack = b.against(box, "dumbbell rack")
    for _ in range(rng.int(2, 3)):
        b.against(box, "mirror")
    b.against(box, "water dispenser")
    for _ in range(rng.int(1, 2)):
        b.anywhere(box, "bin")
    b.corner(box, "potted plant")


def _locker_room(b: Builder, box: Box) -> None:
    rng = b.rng
    side = rng.choice(("west", "east", "north"))
    colour = rng.choice(("grey", "blue", "red", "green"))
    for _ in range(rng.int(3, 5)):
        b.against(box, "locker", side=side, color=colour if rng.chance(0.7) else None)
    b.against(box, "sink")
    b.anywhere(box, "bin")
    if rng.chance(0.5):
        b.against(box, "mirror")


def _studio(b: Builder, box: Box) -> None:
    rng = b.rng
    for _ in range(rng.int(1, 2)):
        b.against(box, "mirror")
    for _ in range(rng.int(1, 3)):
        b.anywhere(box, "exercise bike", margin=1)
    b.corner(box, "potted plant")


def _reception(b: Builder, box: Box) -> None:
    rng = b.rng
    desk = b.against(box, "desk", side="south")
    if desk is not None:
        b.next_to(desk, "computer")
        b.next_to(desk, "swivel chair")
    b.against(box, "water dispenser", side="south")
    for _ in range(rng.int(1, 2)):
        b.against(box, "potted plant", side="south")
    if rng.chance(0.6):
        b.against(box, "sofa", side="south")
    b.anywhere(box, "bin")


def generate(seed: int) -> Scene:
    """A seeded gym (cell size 0.5 m)."""
    rng = Rng("gym", seed)
    width, height = rng.int(28, 32), rng.int(18, 20)
    b = Builder(rng, f"gym-{seed}", "gym", width, height)
    band_h = height - 6
    specs = [("gym", "gym", 15), ("locker room", "locker room", rng.int(6, 7))]
    if width - 2 - 15 - 7 - 2 >= 6 and rng.chance(0.6):
        specs.append(("studio", "gym", 6))
    rooms = {r.name: r for r in split_band(rng, b, 1, width - 2, 1, band_h, specs)}
    reception = b.room("reception", "reception", 1, height - 4, width - 2, 3)
    for room in rooms.values():
        for side in exterior_sides(b, room):
            if side != "south":
                b.windows(room, side)
    b.door(rooms["gym"], reception, "G")
    if rng.chance(0.4):
        b.door(rooms["gym"], reception, "+")
    b.door(rooms["locker room"], reception, "D")
    if "studio" in rooms:
        b.door(rooms["studio"], reception, "D")
    if b.shared_wall(rooms["gym"], rooms["locker room"]) and rng.chance(0.5):
        b.door(rooms["gym"], rooms["locker room"], "+")
    _workout_floor(b, rooms["gym"])
    _locker_room(b, rooms["locker room"])
    if "studio" in rooms:
        _studio(b, rooms["studio"])
    _reception(b, reception)
    return b.build()
