"""Does a scene make sense? :func:`problems` lists what is wrong, in a fixed order, each
as one line; :func:`check_file` returns the first problem of a file (parse and schema
errors included), or None when the scene is fine.

Checks, in order: the plan (rectangular, known characters, a solid border); rooms
(names unique, rectangles in bounds and on floor, no overlaps, every floor cell in a
room); doorways (each joins two rooms); door overrides; objects (ids unique, in bounds,
on floor, not in a doorway, no overlaps, inside one room); regions (names unique, on
free floor of one room); the start (on free floor); reachability (every room, region
and object reachable from the start, or from the first free cell, since any object may
be a target); tasks (every target exists, every phrase names its target and nothing
else).

Run ``python -m maconav.scenes.validate FILE...`` to check files from a shell.

>>> from maconav.scenes.format import Room, Scene, SceneObject
>>> scene = Scene(name="t", plan=["#####", "#...#", "#####"],
...               rooms=[Room(name="closet", type="storage room", rects=[(1, 1, 3, 1)])],
...               objects=[SceneObject(category="bin", at=(2, 1)),
...                        SceneObject(category="bin", at=(2, 1))])
>>> first_problem(scene)
"objects 'bin-1' and 'bin-2' overlap at (2, 1)"
"""

from __future__ import annotations

import sys
from collections.abc import Iterator, Sequence
from pathlib import Path

from maconav.scenes.format import (
    DOORWAYS,
    PLAN_LEGEND,
    WALKABLE,
    Cell,
    Scene,
    SceneError,
    read_scene,
)
from maconav.scenes.layout import NEIGHBOURS4, SceneMap


def _what(ch: str) -> str:
    return PLAN_LEGEND.get(ch, repr(ch))


def _plan(scene: Scene) -> Iterator[str]:
    width = len(scene.plan[0])
    for y, row in enumerate(scene.plan):
        if len(row) != width:
            yield f"plan: row {y} has {len(row)} characters, row 0 has {width}"
            return
        for x, ch in enumerate(row):
            if ch not in PLAN_LEGEND:
                yield (f"plan: unknown character {ch!r} at ({x}, {y}) "
                       f"(legend: {' '.join(repr(c) for c in PLAN_LEGEND)})")
                return
    for y, row in enumerate(scene.plan):
        for x, ch in enumerate(row):
            border = x in (0, width - 1) or y in (0, len(scene.plan) - 1)
            if border and ch not in "#W ":
                yield (f"plan: border cell ({x}, {y}) is {_what(ch)}; the border must be wall, "
                       "window or outside")
                return


def _in_bounds(scene: Scene, cell: Cell) -> bool:
    return 0 <= cell[0] < scene.width and 0 <= cell[1] < scene.height


def _rooms(scene: Scene) -> Iterator[str]:
    owner: dict[Cell, str] = {}
    names: set[str] = set()
    for i, room in enumerate(scene.rooms):
        if room.name in names:
            yield f"rooms[{i}]: room name {room.name!r} is used twice"
            return
        names.add(room.name)
        for rect in room.rects:
            for cell in _cells_of(rect):
                if not _in_bounds(scene, cell):
                    yield (f"rooms[{i}] {room.name!r}: rect {list(rect)} is out of bounds "
                           f"(the plan is {scene.width}x{scene.height})")
                    return
                if scene.char(cell) != ".":
                    yield (f"rooms[{i}] {room.name!r}: cell {cell} is "
                           f"{_what(scene.char(cell))}, not floor")
                    return
                if cell in owner and owner[cell] != room.name:
                    yield f"rooms {owner[cell]!r} and {room.name!r} overlap at {cell}"
                    return
                owner[cell] = room.name
    for y, row in enumerate(scene.plan):
        for x, ch in enumerate(row):
            if ch == "." and (x, y) not in owner:
                yield f"plan: floor cell {(x, y)} is in no room"
                return


def _cells_of(rect: tuple[int, int, int, int]) -> list[Cell]:
    x, y, w, h = rect
    return [(x + i, y + j) for j in range(h) for i in range(w)]


def _doorways(m: SceneMap) -> Iterator[str]:
    for d in m.doorways:
        rooms = {m.room_at[n] for c in d.cells for n in ((c[0] + dx, c[1] + dy)
                                                         for dx, dy in NEIGHBOURS4)
                 if n in m.room_at}
        if len(rooms) != 2:
            joined = ", ".join(repr(r) for r in sorted(rooms)) or "none"
            yield (f"the {d.word} at {d.cells[0]} must join two rooms, it touches "
                   f"{len(rooms)} ({joined})")
            return


def _doors(scene: Scene) -> Iterator[str]:
    for i, door in enumerate(scene.doors):
        if not _in_bounds(scene, door.at) or scene.char(door.at) not in "DG":
            yield f"doors[{i}]: {door.at} is not a door or glass door in the plan"
            return


def _objects(scene: Scene, m: SceneMap) -> Iterator[str]:
    owner: dict[Cell, str] = {}
    ids: set[str] = set()
    for i, obj in enumerate(scene.objects):
        name = f"objects[{i}] {obj.id!r}"
        if obj.id in ids:
            yield f"{name}: object id {obj.id!r} is used twice"
            return
        ids.add(obj.id or "")
        rooms = set()
        for cell in obj.cells():
            if not _in_bounds(scene, cell):
                yield (f"{name} is out of bounds: cell {cell} is outside the "
                       f"{scene.width}x{scene.height} plan")
                return
            ch = scene.char(cell)
            if ch in DOORWAYS:
                yield f"{name} blocks the {_what(ch)} at {cell}"
                return
            if ch != ".":
                yield f"{name} stands on {_what(ch)} at {cell}"
                return
            if cell in owner:
                yield f"objects {owner[cell]!r} and {obj.id!r} overlap at {cell}"
                return
            owner[cell] = obj.id or ""
            rooms.add(m.room_at[cell])
        if len(rooms) > 1:
            yield f"{name} spans two rooms ({', '.join(repr(r) for r in sorted(rooms))})"
            return


def _regions(scene: Scene, m: SceneMap) -> Iterator[str]:
    names = {r.name for r in scene.rooms}
    for i, region in enumerate(scene.regions):
        name = f"regions[{i}] {region.name!r}"
        if region.name in names:
            yield f"{name}: the name is already used by a room or region"
            return
        names.add(region.name)
        rooms = set()
        for cell in region.cells():
            if not _in_bounds(scene, cell):
                yield f"{name} is out of bounds: cell {cell} is outside the plan"
                return
            if scene.char(cell) != ".":
                yield f"{name}: cell {cell} is {_what(scene.char(cell))}, not floor"
                return
            if cell in m.object_at:
                yield f"{name}: cell {cell} is taken by object {m.object_at[cell]!r}"
                return
            rooms.add(m.room_at[cell])
        if len(rooms) > 1:
            yield f"{name} spans two rooms ({', '.join(repr(r) for r in sorted(rooms))})"
            return


def _start(scene: Scene, m: SceneMap, where: str, cell: Cell) -> Iterator[str]:
    if not _in_bounds(scene, cell):
        yield f"{where} {cell} is outside the plan"
    elif cell in m.object_at:
        yield f"{where} {cell} is on object {m.object_at[cell]!r}"
    elif scene.char(cell) not in WALKABLE:
        yield f"{where} {cell} is {_what(scene.char(cell))}, not floor"


def _reachability(scene: Scene, m: SceneMap) -> Iterator[str]:
    if scene.start is not None:
        origin, where = scene.start.at, f"the start {scene.start.at}"
    else:
        free = sorted(m.walkable, key=lambda c: (c[1], c[0]))
        if not free:
            yield "the scene has no free floor cell"
            return
        origin, where = free[0], f"the first free cell {free[0]}"
    reach = m.reachable(origin)
    for room in scene.rooms:
        if not reach & set(m.room_free_cells(room.name)):
            yield f"unreachable room: {room.name!r} cannot be reached from {where}"
            return
    for region in scene.regions:
        if not reach & set(region.cells()):
            yield f"unreachable region: {region.name!r} cannot be reached from {where}"
            return
    for obj in scene.objects:
        if not reach & set(m.approach_cells(obj.id or "")):
            yield (f"unreachable target: object {obj.id!r} has no free cell beside it that "
                   f"can be reached from {where}")
            return


def _tasks(scene: Scene, m: SceneMap) -> Iterator[str]:
    from maconav.scenes.refer import PhraseError, resolve_phrase

    for i, task in enumerate(scene.tasks):
        if task.start is not None:
            yield from _start(scene, m, f"tasks[{i}].start", task.start.at)
        elif scene.start is None:
            yield f"tasks[{i}]: the task has no start and neither has the scene"
            return
        for j, target in enumerate(task.targets):
            where = f"tasks[{i}].targets[{j}]"
            try:
                if target.ref not in m.objects:
                    m.region_cells(target.ref)  # raises KeyError for an unknown region
            except KeyError:
                yield (f"{where}: {target.ref!r} is no object id, room:<name>, region:<name> or "
                       "doorway:<x>,<y> of the scene")
                return
            if target.phrase is None:
                continue
            try:
                found = resolve_phrase(m, target.phrase)
            except PhraseError as exc:
                yield f"{where}: cannot read the phrase {target.phrase!r}: {exc}"
                return
            wanted = target.ref if target.ref in m.objects else _canonical(m, target.ref)
            if found != [wanted]:
                fits = ", ".join(repr(f) for f in found) or "nothing"
                yield (f"{where}: the phrase {target.phrase!r} must name {target.ref!r} alone, "
                       f"it fits {fits}")
                return


def _canonical(m: SceneMap, ref: str) -> str:
    return m.doorway(ref).ref if ref.startswith("doorway:") else ref


def problems(scene: Scene) -> Iterator[str]:
    """Every problem found, first the ones that make later checks meaningless."""
    for check in (_plan, _rooms):
        found = list(check(scene))
        if found:
            yield from found
            return
    m = SceneMap(scene)
    for stage in (_doorways(m), _doors(scene), _objects(scene, m)):
        found = list(stage)
        if found:
            yield from found
            return
    m = SceneMap(scene)
    yield from _regions(scene, m)
    if scene.start is not None:
        yield from _start(scene, m, "start", scene.start.at)
    yield from _reachability(scene, m)
    yield from _tasks(scene, m)


def first_problem(scene: Scene) -> str | None:
    return next(problems(scene), None)


def validate(scene: Scene, source: str = "scene") -> Scene:
    """The scene itself when it makes sense; ``SceneError`` with the first problem else."""
    problem = first_problem(scene)
    if problem is not None:
        raise SceneError(f"{source}: {problem}")
    return scene


def check_file(path: str | Path) -> str | None:
    """The first problem of a scene file as one line (``path: problem``), or None."""
    try:
        validate(read_scene(path), str(path))
    except SceneError as exc:
        return str(exc)
    return None


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m maconav.scenes.validate FILE...``: one line per file; exit 1 on a problem."""
    paths = list(sys.argv[1:] if argv is None else argv)
    if not paths:
        print("usage: python -m maconav.scenes.validate SCENE.toml|SCENE.json ...")
        return 2
    bad = 0
    for path in paths:
        problem = check_file(path)
        print(problem if problem is not None else f"{path}: ok")
        bad += problem is not None
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
