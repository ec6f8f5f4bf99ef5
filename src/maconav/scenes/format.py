"""The scene format, version 1: a floor plan on a grid plus rooms, regions, objects, tasks.

A scene is a TOML or JSON document (same fields) validated by the pydantic models
below; ``docs/scenes.md`` is the reference with a complete example. Coordinates are
grid cells ``(x, y)``: ``x`` grows east (right), ``y`` grows south (down), ``(0, 0)``
is the top-left plan character; one cell is ``cell_size`` metres.

The ``plan`` is a list of equally long strings, one per row, in this legend:

====  ==========================================================
``#``  wall
``.``  floor (every floor cell belongs to exactly one room)
``+``  open doorway (in a wall, between two rooms)
``D``  door (closed; the robot opens it by moving into it)
``G``  glass door (a door you can see through)
``W``  window (in a wall: blocks motion, lets sight through)
``' '``  outside the building (solid)
====  ==========================================================

Loading checks the schema only; :mod:`maconav.scenes.validate` checks that the
scene makes sense (no overlaps, everything reachable …) and names the first problem.

>>> scene = Scene(name="box", plan=["#####", "#...#", "#####"],
...               rooms=[Room(name="closet", type="storage room", rects=[(1, 1, 3, 1)])],
...               objects=[SceneObject(category="bin", at=(3, 1), color="grey")])
>>> scene.objects[0].id, scene.objects[0].cells()
('bin-1', [(3, 1)])
>>> Scene.model_validate_json(scene.model_dump_json()) == scene
True
"""

from __future__ import annotations

import difflib
import json
import re
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Final, Literal

from pydantic import Field, ValidationError, ValidationInfo, field_validator, model_validator

from maconav.scenes.objects import CATEGORIES, ROOM_TYPES
from maconav.types import Model
from maconav.vocabulary import COLOURS, MATERIALS

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

FORMAT_NAME: Final = "maconav-scene"
FORMAT_VERSION = 1
PLAN_LEGEND: dict[str, str] = {
    "#": "wall", ".": "floor", "+": "doorway", "D": "door", "G": "glass door", "W": "window",
    " ": "void",
}
#: Plan characters the robot can stand on.
WALKABLE = frozenset(".+DG")
#: Plan characters that are a way between two rooms.
DOORWAYS = frozenset("+DG")
HEADINGS: tuple[str, ...] = ("east", "south", "west", "north")  # MiniGrid's 0..3

Cell = tuple[int, int]
Rect = tuple[int, int, int, int]
Heading = Literal["east", "south", "west", "north"]
_NAME = re.compile(r"^[a-z][a-z0-9' -]*[a-z0-9]$|^[a-z]$")


class SceneError(ValueError):
    """A scene file that cannot be used; ``str()`` is one line naming the first problem."""


def rect_cells(rect: Rect) -> list[Cell]:
    x, y, w, h = rect
    return [(x + i, y + j) for j in range(h) for i in range(w)]


def _unknown(what: str, value: str, known: Sequence[str]) -> ValueError:
    """``unknown colour 'gren'; did you mean 'green'?`` (one line, no long lists)."""
    close = difflib.get_close_matches(value, list(known), n=2, cutoff=0.6)
    hint = f"; did you mean {' or '.join(repr(c) for c in close)}?" if close else \
        f" (known: {', '.join(known)})" if len(known) <= 12 else \
        f" ({len(known)} known, see docs/scenes.md)"
    return ValueError(f"unknown {what} {value!r}{hint}")


def _check_rect(rect: Rect) -> Rect:
    if rect[2] < 1 or rect[3] < 1:
        raise ValueError(f"rect {list(rect)} must have width and height >= 1")
    return rect


def _check_name(name: str, what: str) -> str:
    if not _NAME.match(name):
        raise ValueError(f"{what} name {name!r} must be lower-case words (letters, digits, "
                         "spaces, hyphens)")
    return name


class Room(Model):
    """A named room: the floor cells of one or more rectangles (walls not included)."""

    name: str = Field(description="unique, as instructions say it: 'kitchen', 'main office'")
    type: str = Field(description="one of ROOM_TYPES")
    rects: list[Rect] = Field(min_length=1, description="[x, y, w, h] floor rectangles")

    @field_validator("name")
    @classmethod
    def _name(cls, v: str) -> str:
        return _check_name(v, "room")

    @field_validator("type")
    @classmethod
    def _type(cls, v: str) -> str:
        if v not in ROOM_TYPES:
            raise _unknown("room type", v, ROOM_TYPES)
        return v

    @field_validator("rects")
    @classmethod
    def _rects(cls, v: list[Rect]) -> list[Rect]:
        return [_check_rect(r) for r in v]

    def cells(self) -> list[Cell]:
        return [c for r in self.rects for c in rect_cells(r)]


class Region(Model):
    """A named walkable area inside one room that instructions pass through (an aisle)."""

    name: str = Field(description="unique phrase without article: 'aisle between the desks'")
    kind: Literal["aisle", "passage", "area"] = "aisle"
    rects: list[Rect] = Field(min_length=1)

    @field_validator("name")
    @classmethod
    def _name(cls, v: str) -> str:
        return _check_name(v, "region")

    @field_validator("rects")
    @classmethod
    def _rects(cls, v: list[Rect]) -> list[Rect]:
        return [_check_rect(r) for r in v]

    def cells(self) -> list[Cell]:
        return [c for r in self.rects for c in rect_cells(r)]


class SceneObject(Model):
    """One piece of furniture or equipment: a category, attributes and a footprint."""

    id: str | None = Field(default=None, description="unique; default '<category>-<n>'")
    category: str
    at: Cell = Field(description="top-left footprint cell")
    size: tuple[int, int] | None = Field(default=None,
                                         description="(w, h) cells; default the category's")
    color: str | None = None
    material: str | None = None
    state: str | None = None

    @field_validator("category", "color", "material")
    @classmethod
    def _known(cls, v: str | None, info: ValidationInfo) -> str | None:
        what, allowed = {"category": ("category", sorted(CATEGORIES)),
                         "color": ("colour", COLOURS),
                         "material": ("material", MATERIALS)}[str(info.field_name)]
        if v is not None and v not in allowed:
            raise _unknown(what, v, allowed)
        return v

    @field_validator("size")
    @classmethod
    def _size(cls, v: tuple[int, int] | None) -> tuple[int, int] | None:
        if v is not None and (v[0] < 1 or v[1] < 1):
            raise ValueError(f"size {list(v)} must be at least [1, 1]")
        return v

    @model_validator(mode="after")
    def _state(self) -> SceneObject:
        states = CATEGORIES[self.category].states
        if self.state is not None and self.state not in states:
            allowed = ", ".join(states) if states else "none"
            raise ValueError(f"state {self.state!r} is not a state of a {self.category} "
                             f"(allowed: {allowed})")
        return self

    @property
    def footprint(self) -> tuple[int, int]:
        return self.size or CATEGORIES[self.category].size

    def cells(self) -> list[Cell]:
        w, h = self.footprint
        return rect_cells((self.at[0], self.at[1], w, h))


class DoorSpec(Model):
    """Optional overrides for the door or glass door at ``at`` (a D or G in the plan)."""

    at: Cell
    color: str | None = None
    open: bool = False

    @field_validator("color")
    @classmethod
    def _color(cls, v: str | None) -> str | None:
        if v is not None and v not in COLOURS:
            raise _unknown("colour", v, COLOURS)
        return v


class Start(Model):
    """The robot's start cell and heading."""

    at: Cell
    facing: Heading = "east"

    @property
    def direction(self) -> int:
        """MiniGrid's heading index (0=E, 1=S, 2=W, 3=N)."""
        return HEADINGS.index(self.facing)


class TaskTarget(Model):
    """One key point of a hand-written task.

    ``ref``: an object id, ``room:<name>``, ``region:<name>`` or ``doorway:<x>,<y>``.
    ``phrase``: how the instruction refers to it (derived when omitted).
    """

    ref: str
    phrase: str | None = None


class Task(Model):
    """A hand-written instruction with its ordered key points."""

    instruction: str = Field(min_length=1)
    targets: list[TaskTarget] = Field(min_length=1)
    start: Start | None = Field(default=None, description="default: the scene's start")

    @field_validator("targets", mode="before")
    @classmethod
    def _targets(cls, v: Any) -> Any:
        if isinstance(v, list):
            return [{"ref": t} if isinstance(t, str) else t for t in v]
        return v


class Scene(Model):
    """A whole scene (format ``maconav-scene``, version 1)."""

    format: Literal["maconav-scene"] = FORMAT_NAME
    version: int = FORMAT_VERSION
    name: str = Field(min_length=1)
    scenario: str = Field(default="custom", description="office, lab, home, gym or custom")
    cell_size: float = Field(default=0.5, gt=0, description="metres per cell")
    plan: list[str] = Field(min_length=3)
    rooms: list[Room] = Field(min_length=1)
    regions: list[Region] = Field(default_factory=list)
    doors: list[DoorSpec] = Field(default_factory=list)
    objects: list[SceneObject] = Field(default_factory=list)
    start: Start | None = None
    tasks: list[Task] = Field(default_factory=list)

    @field_validator("version")
    @classmethod
    def _version(cls, v: int) -> int:
        if v != FORMAT_VERSION:
            raise ValueError(f"scene format version {v} is not supported (this maconav reads "
                             f"version {FORMAT_VERSION})")
        return v

    @model_validator(mode="after")
    def _ids(self) -> Scene:
        """Give every object without an id '<category>-<n>' (n counts per category)."""
        taken = {o.id for o in self.objects if o.id is not None}
        counts: dict[str, int] = {}
        for obj in self.objects:
            if obj.id is not None:
                continue
            stem = obj.category.replace(" ", "-")
            n = counts.get(stem, 0)
            while True:
                n += 1
                if f"{stem}-{n}" not in taken:
                    break
            counts[stem] = n
            obj.id = f"{stem}-{n}"
            taken.add(obj.id)
        return self

    @property
    def width(self) -> int:
        return max((len(r) for r in self.plan), default=0)

    @property
    def height(self) -> int:
        return len(self.plan)

    def char(self, cell: Cell) -> str:
        x, y = cell
        return self.plan[y][x]

    def object(self, object_id: str) -> SceneObject:
        for obj in self.objects:
            if obj.id == object_id:
                return obj
        raise KeyError(f"no object {object_id!r}")

    def room(self, name: str) -> Room:
        for room in self.rooms:
            if room.name == name:
                return room
        raise KeyError(f"no room {name!r}")


# --------------------------------------------------------------------------- reading


def _format_error(error: ValidationError, data: Any) -> str:
    """The first pydantic error as ``rooms[1].type: message``."""
    first = error.errors()[0]
    parts: list[str] = []
    for item in first["loc"]:
        if isinstance(item, int):
            parts[-1:] = [f"{parts[-1] if parts else ''}[{item}]"]
        else:
            parts.append(str(item))
    where = ".".join(parts)
    message = first["msg"].removeprefix("Value error, ")
    if first["type"] == "missing":
        message = "required field is missing"
    elif first["type"] == "extra_forbidden":
        message = "unknown field"
    return f"{where}: {message}" if where else message


def scene_from_data(data: Any, source: str = "scene") -> Scene:
    """Validate a parsed document; ``SceneError`` names the first schema problem."""
    if not isinstance(data, dict):
        raise SceneError(f"{source}: a scene must be a table/object at the top level")
    if data.get("format", FORMAT_NAME) != FORMAT_NAME:
        raise SceneError(f"{source}: format: expected {FORMAT_NAME!r}, got {data['format']!r}")
    try:
        return Scene.model_validate(data)
    except ValidationError as exc:
        raise SceneError(f"{source}: {_format_error(exc, data)}") from None


def parse_scene(text: str, kind: Literal["toml", "json"], source: str = "scene") -> Scene:
    """Parse TOML or JSON text into a ``Scene`` (schema checks only)."""
    try:
        data = tomllib.loads(text) if kind == "toml" else json.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(f"{source}: invalid TOML: {exc}") from None
    except json.JSONDecodeError as exc:
        raise SceneError(f"{source}: invalid JSON: {exc.msg} (line {exc.lineno})") from None
    return scene_from_data(data, source)


def read_scene(path: str | Path) -> Scene:
    """Read a ``.toml`` or ``.json`` scene file (schema checks only; see ``load_scene``)."""
    path = Path(path)
    kind: Literal["toml", "json"] = "json" if path.suffix.lower() == ".json" else "toml"
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise SceneError(f"{path}: cannot read: {exc.strerror}") from None
    except UnicodeDecodeError as exc:
        raise SceneError(f"{path}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    return parse_scene(text, kind, source=str(path))


# --------------------------------------------------------------------------- writing


def scene_data(scene: Scene) -> dict[str, Any]:
    """The scene as plain data, defaults left out (what a hand-written file would hold)."""
    return scene.model_dump(mode="json", exclude_none=True, exclude_defaults=True) | {
        "format": scene.format, "version": scene.version, "name": scene.name,
        "cell_size": scene.cell_size, "plan": scene.plan,
    }


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{_toml_key(k)} = {_toml_value(v)}"
                                for k, v in value.items()) + " }"
    raise TypeError(f"cannot write {type(value).__name__} to TOML")


def _toml_key(key: str) -> str:
    return key if re.fullmatch(r"[A-Za-z0-9_-]+", key) else json.dumps(key)


_ORDER = ("format", "version", "name", "scenario", "cell_size", "start", "plan")


def dumps_toml(scene: Scene) -> str:
    """The scene as TOML: scalars first, the plan one row per line, then arrays of tables."""
    data = scene_data(scene)
    lines: list[str] = []
    for key in _ORDER:
        if key not in data:
            continue
        value = data[key]
        if key == "plan":
            lines.append("plan = [")
            lines.extend(f"  {_toml_value(row)}," for row in value)
            lines.append("]")
        else:
            lines.append(f"{key} = {_toml_value(value)}")
    for key in ("rooms", "regions", "doors", "objects", "tasks"):
        for table in data.get(key, []):
            lines.append("")
            lines.append(f"[[{key}]]")
            lines.extend(f"{_toml_key(k)} = {_toml_value(v)}" for k, v in table.items())
    return "\n".join(lines) + "\n"


def dumps_json(scene: Scene) -> str:
    return json.dumps(scene_data(scene), indent=2, ensure_ascii=False) + "\n"


def save_scene(scene: Scene, path: str | Path) -> Path:
    """Write ``.json`` or ``.toml`` (by suffix)."""
    path = Path(path)
    text = dumps_json(scene) if path.suffix.lower() == ".json" else dumps_toml(scene)
    path.write_text(text, encoding="utf-8")
    return path
