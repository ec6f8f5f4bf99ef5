"""The object vocabulary of indoor scenes and the MiniGrid world objects that carry it.

Every scene object has a **category** (``"swivel chair"``, ``"fridge"`` …), a colour,
a material and an optional state. On the grid each footprint cell holds a
:class:`SceneThing`; its MiniGrid ``type`` *is* the category and its ``color`` the
colour name, so the MiniGrid robot's detector reports ``label = category`` and
``color = colour``; the scene environment's ``perceive_cell`` adds the state. Each
category is drawn with its own pictogram, filled with the object's colour, so the RGB
views tell categories apart. Tall categories (shelves, fridges, wardrobes …) block
sight; low ones (desks, beds, sofas …) do not.

>>> CATEGORIES["swivel chair"].plural
'swivel chairs'
>>> thing = SceneThing("fridge", "white", state="closed")
>>> thing.type, thing.color, thing.see_behind()
('fridge', 'white', False)
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from minigrid.core.world_object import Door, Wall, WorldObj
from minigrid.utils.rendering import (
    fill_coords,
    point_in_circle,
    point_in_line,
    point_in_rect,
    point_in_triangle,
)

from maconav.vocabulary import COLOURS, NOUNS

RGB = tuple[int, int, int]

#: How each colour of :data:`maconav.vocabulary.COLOURS` is drawn.
PALETTE: dict[str, RGB] = {
    "red": (200, 45, 45),
    "green": (50, 155, 70),
    "blue": (50, 95, 205),
    "purple": (135, 65, 175),
    "yellow": (230, 200, 50),
    "grey": (135, 135, 135),
    "black": (45, 45, 48),
    "white": (236, 236, 232),
    "brown": (135, 88, 50),
    "orange": (235, 135, 35),
    "pink": (235, 135, 185),
}
if tuple(PALETTE) != COLOURS:  # the vocabulary and the renderer must agree
    raise AssertionError("PALETTE must colour exactly maconav.vocabulary.COLOURS")
#: Room types the format knows (a room's ``type``; its ``name`` is free).
ROOM_TYPES: tuple[str, ...] = (
    "office", "meeting room", "print room", "laboratory", "storage room", "living room",
    "kitchen", "bedroom", "bathroom", "dining room", "gym", "locker room", "reception",
    "corridor", "hallway", "lobby", "other",
)

Glyph = Callable[[np.ndarray, np.ndarray, "str | None"], None]


@dataclass(frozen=True)
class Category:
    """What every object of one category shares."""

    name: str
    size: tuple[int, int]
    """default footprint (w, h) in cells; objects may be rotated (h, w)"""
    colours: tuple[str, ...]
    """plausible colours, most common first (generators draw from these)"""
    materials: tuple[str, ...]
    states: tuple[str, ...] = ()
    tall: bool = False
    """blocks sight (a shelf, a fridge); low furniture does not"""
    wall: bool = False
    """belongs against a wall (generators place it there)"""
    glyph: Glyph = field(default=lambda img, c, s: None, repr=False, compare=False)

    @property
    def plural(self) -> str:
        return NOUNS[self.name].plural

    @property
    def words(self) -> str:
        """How instructions write it ("TV" for ``tv``)."""
        return NOUNS[self.name].words


# --------------------------------------------------------------------------- pictograms


def _dark(c: np.ndarray, f: float = 0.55) -> np.ndarray:
    return (c * f).astype(np.uint8)


def _light(c: np.ndarray, f: float = 0.5) -> np.ndarray:
    return (c + (255 - c) * f).astype(np.uint8)


_SCREEN = np.array([35, 50, 90])
_SCREEN_ON = np.array([110, 175, 235])
_STEEL = np.array([185, 200, 212])
_GLASS = np.array([175, 215, 238])
_WHITE = np.array([246, 246, 242])
_LEAF = np.array([45, 150, 60])


def _desk(img: np.ndarray, c: np.ndarray, s: str | None) -> None:
    fill_coords(img, point_in_rect(0.04, 0.96, 0.18, 0.62), c)
    fill_coords(img, point_in_rect(0.08, 0.16, 0.62, 0.9), _dark(c))
    fill_coords(img, point_in_rect(0.84, 0.92, 0.62, 0.9), _dark(c))


def _swivel_chair(img: np.ndarray, c: np.ndarray, s: str | None) -> None:
    for angle in (0.0, 1.26, 2.51, 3.77, 5.03):
        x, y = 0.5 + 0.36 * np.cos(angle), 0.56 + 0.36 * np.sin(angle)
        fill_coords(img, point_in_line(0.5, 0.56, x, y, 0.035), _dark(c, 0.4))
    fill_coords(img, point_in_circle(0.5, 0.56, 0.25), c)
    fill_coords(img, point_in_rect(0.22, 0.78, 0.1, 0.24), _dark(c))


def _chair(img: np.ndarray, c: np.ndarray, s: str | None) -> None:
    fill_coords(img, point_in_rect(0.25, 0.75, 0.42, 0.72), c)
    fill_coords(img, point_in_rect(0.25, 0.75, 0.14, 0.3), _dark(c))
    fill_coords(img, point_in_rect(0.25, 0.32, 0.14, 0.9), _dark(c))
    fill_coords(img, point_in_rect(0.68, 0.75, 0.14, 0.9), _dark(c))


def _printer(img: np.ndarray, c: np.ndarray, s: str | None) -> None:
    fill_coords(img, point_in_rect(0.28, 0.72, 0.12, 0.42), _WHITE)
    fill_coords(img, point_in_rect(0.08, 0.92, 0.36, 0.86), c)
    fill_coords(img, point_in_rect(0.2, 0.8, 0.56, 0.62), _dark(c, 0.3))
    fill_coords(img, point_in_circle(0.8, 0.44, 0.04), (80, 200, 90) if s == "on" else (90, 0, 0))


def _computer(img: np.ndarray, c: np.ndarray, s: str | None) -> None:
    fill_coords(img, point_in_rect(0.1, 0.9, 0.1, 0.64), c)
    fill_coords(img, point_in_rect(0.17, 0.83, 0.17, 0.57), _SCREEN_ON if s == "on" else _SCREEN)
    fill_coords(img, point_in_rect(0.45, 0.55, 0.64, 0.8), _dark(c))
    fill_coords(img, point_in_rect(0.28, 0.72, 0.8, 0.88), _dark(c))


def _whiteboard(img: np.ndarray, c: np.ndarray, s: str | None) -> None:
    fill_coords(img, point_in_rect(0.02, 0.98, 0.2, 0.8), c)
    fill_coords(img, point_in_rect(0.08, 0.92, 0.26, 0.74), _WHITE)
    fill_coords(img, point_in_line(0.2, 0.45, 0.7, 0.4, 0.025), (200, 40, 40))
    fill_coords(img, point_in_line(0.2, 0.6, 0.55, 0.6, 0.025), (40, 60, 200))


def _shelf(img: np.ndarray, c: np.ndarray, s: str | None) -> None:
    fill_coords(img, point_in_rect(0.06, 0.94, 0.04, 0.96), c)
    for y in (0.08, 0.38, 0.68):
        fill_coords(img, point_in_rect(0.12, 0.88, y, y + 0.24), _dark(c, 0.35))
        for x, tint in ((0.16, (190, 60, 60)), (0.32, (60, 120, 190)), (0.5, (220, 190, 80))):
            fill_coords(img, point_in_rect(x, x + 0.1, y + 0.04, y + 0.24), tint)


def _cabinet(img: np.ndarray, c: np.ndarray, s: str | None) -> None:
    fill_coords(img, point_in_rect(0.12, 0.88, 0.04, 0.96), c)
    for y in (0.34, 0.65):
        fill_coords(img, point_in_rect(0.12, 0.88, y - 0.02, y + 0.02), _dark(c))
    for y in (0.19, 0.5, 0.8):
        fill_coords(img, point_in_rect(0.42, 0.58, y - 0.03, y + 0.03), _light(c, 0.7))


def _lab_bench(img: np.ndarray, c: np.ndarray, s: str | None) -> None:
    fill_coords(img, point_in_rect(0.0, 1.0, 0.16, 0.74), c)
    fill_coords(img, point_in_rect(0.0, 1.0, 0.66, 0.76), _dark(c))
    fill_coords(img, point_in_rect(0.0, 1.0, 0.16, 0.22), _light(c, 0.4))


def _fume_hood(img: np.ndarray, c: np.ndarray, s: str | None) -> None:
    fill_coords(img, point_in_rect(0.04, 0.96, 0.04, 0.96), c)
    low = 0.42 if s == "open" else 0.72
    fill_coords(img, point_in_rect(0.14, 0.86, 0.16, low), _GLASS)
    fill_coords(img, point_in_rect(0.14, 0.86, 0.78, 0.88), _dark(c))


def _microscope(img: np.ndarray, c: np.ndarray, s: str | None) -> None:
    fill_coords(img, point_in_rect(0.22, 0.78, 0.8, 0.92), c)
    fill_coords(img, point_in_line(0.68, 0.82, 0.62, 0.3, 0.06), _dark(c))
    fill_coords(img, point_in_line(0.3, 0.12, 0.46, 0.52, 0.07), c)
    fill_coords(img, point_in_rect(0.3, 0.64, 0.58, 0.64), _dark(c, 0.35))


def _sink(img: np.ndarray, c: np.ndarray, s: str | None) -> None:
    fill_coords(img, point_in_rect(0.04, 0.96, 0.08, 0.92), c)
    fill_coords(img, point_in_circle(0.5, 0.56, 0.28), _STEEL)
    fill_coords(img, point_in_circle(0.5, 0.56, 0.06), _dark(_STEEL))
    fill_coords(img, point_in_rect(0.45, 0.55, 0.1, 0.3), _dark(_STEEL, 0.7))


def _sofa(img: np.ndarray, c: np.ndarray, s: str | None) -> None:
    fill_coords(img, point_in_rect(0.0, 1.0, 0.34, 0.86), c)
    fill_coords(img, point_in_rect(0.0, 1.0, 0.12, 0.34), _dark(c))
    fill_coords(img, point_in_rect(0.45, 0.55, 0.4, 0.86), _dark(c, 0.8))


def _armchair(img: np.ndarray, c: np.ndarray, s: str | None) -> None:
    fill_coords(img, point_in_rect(0.1, 0.9, 0.3, 0.88), c)
    fill_coords(img, point_in_rect(0.1, 0.9, 0.1, 0.32), _dark(c))
    fill_coords(img, point_in_rect(0.1, 0.24, 0.1, 0.88), _dark(c))
    fill_coords(img, point_in_rect(0.76, 0.9, 0.1, 0.88), _dark(c))


def _tv(img: np.ndarray, c: np.ndarray, s: str | None) -> None:
    fill_coords(img, point_in_rect(0.02, 0.98, 0.14, 0.7), c)
    fill_coords(img, point_in_rect(0.07, 0.93, 0.19, 0.65), _SCREEN_ON if s == "on" else _SCREEN)
    fill_coords(img, point_in_rect(0.4, 0.6, 0.7, 0.84), _dark(c))


def _bed(img: np.ndarray, c: np.ndarray, s: str | None) -> None:
    fill_coords(img, point_in_rect(0.03, 0.97, 0.0, 1.0), _dark(c))
    fill_coords(img, point_in_rect(0.1, 0.9, 0.0, 1.0), c)
    fill_coords(img, point_in_rect(0.1, 0.9, 0.42, 0.52), _light(c, 0.6))


def _fridge(img: np.ndarray, c: np.ndarray, s: str | None) -> None:
    fill_coords(img, point_in_rect(0.14, 0.86, 0.02, 0.98), c)
    fill_coords(img, point_in_rect(0.14, 0.86, 0.34, 0.38), _dark(c))
    fill_coords(img, point_in_rect(0.72, 0.78, 0.12, 0.28), _dark(c, 0.4))
    fill_coords(img, point_in_rect(0.72, 0.78, 0.46, 0.7), _dark(c, 0.4))
    if s == "open":
        fill_coords(img, point_in_rect(0.2, 0.8, 0.44, 0.92), (240, 240, 200))


def _microwave(img: np.ndarray, c: np.ndarray, s: str | None) -> None:
    fill_coords(img, point_in_rect(0.06, 0.94, 0.24, 0.76), c)
    fill_coords(img, point_in_rect(0.13, 0.64, 0.32, 0.68), (235, 160, 60) if s == "on"
                else _SCREEN)
    fill_coords(img, point_in_circle(0.8, 0.42, 0.05), _dark(c, 0.3))
    fill_coords(img, point_in_circle(0.8, 0.6, 0.05), _dark(c, 0.3))


def _coffee_machine(img: np.ndarray, c: np.ndarray, s: str | None) -> None:
    fill_coords(img, point_in_rect(0.2, 0.8, 0.08, 0.3), c)
    fill_coords(img, point_in_rect(0.2, 0.36, 0.08, 0.9), c)
    fill_coords(img, point_in_rect(0.2, 0.8, 0.84, 0.92), _dark(c))
    fill_coords(img, point_in_rect(0.52, 0.6, 0.3, 0.46), _dark(c, 0.35))
    fill_coords(img, point_in_rect(0.46, 0.7, 0.6, 0.84), _WHITE)


def _table(img: np.ndarray, c: np.ndarray, s: str | None) -> None:
    fill_coords(img, point_in_rect(0.0, 1.0, 0.0, 1.0), _dark(c))
    fill_coords(img, point_in_rect(0.06, 0.94, 0.06, 0.94), c)


def _coffee_table(img: np.ndarray, c: np.ndarray, s: str | None) -> None:
    fill_coords(img, point_in_rect(0.08, 0.92, 0.28, 0.72), _dark(c))
    fill_coords(img, point_in_rect(0.13, 0.87, 0.33, 0.67), c)


def _wardrobe(img: np.ndarray, c: np.ndarray, s: str | None) -> None:
    fill_coords(img, point_in_rect(0.04, 0.96, 0.02, 0.98), c)
    fill_coords(img, point_in_rect(0.48, 0.52, 0.02, 0.98), _dark(c))
    fill_coords(img, point_in_circle(0.4, 0.5, 0.04), _light(c, 0.7))
    fill_coords(img, point_in_circle(0.6, 0.5, 0.04), _light(c, 0.7))


def _treadmill(img: np.ndarray, c: np.ndarray, s: str | None) -> None:
    fill_coords(img, point_in_rect(0.12, 0.88, 0.0, 1.0), c)
    fill_coords(img, point_in_rect(0.22, 0.78, 0.0, 1.0), (40, 40, 40))
    if s == "running":
        for y in (0.15, 0.45, 0.75):
            fill_coords(img, point_in_rect(0.22, 0.78, y, y + 0.06), (120, 120, 120))


def _exercise_bike(img: np.ndarray, c: np.ndarray, s: str | None) -> None:
    fill_coords(img, point_in_circle(0.5, 0.68, 0.22), _dark(c, 0.4))
    fill_coords(img, point_in_circle(0.5, 0.68, 0.12), c)
    fill_coords(img, point_in_line(0.5, 0.68, 0.5, 0.15, 0.06), c)
    fill_coords(img, point_in_rect(0.32, 0.68, 0.1, 0.2), _dark(c))


def _dumbbell_rack(img: np.ndarray, c: np.ndarray, s: str | None) -> None:
    fill_coords(img, point_in_rect(0.02, 0.98, 0.44, 0.6), c)
    for x in (0.18, 0.5, 0.82):
        fill_coords(img, point_in_rect(x - 0.03, x + 0.03, 0.22, 0.8), (70, 70, 70))
        fill_coords(img, point_in_circle(x, 0.24, 0.1), (30, 30, 30))
        fill_coords(img, point_in_circle(x, 0.78, 0.1), (30, 30, 30))


def _bench_press(img: np.ndarray, c: np.ndarray, s: str | None) -> None:
    fill_coords(img, point_in_rect(0.34, 0.66, 0.0, 1.0), c)
    fill_coords(img, point_in_line(0.02, 0.3, 0.98, 0.3, 0.03), (150, 150, 150))
    fill_coords(img, point_in_rect(0.04, 0.14, 0.16, 0.44), (30, 30, 30))
    fill_coords(img, point_in_rect(0.86, 0.96, 0.16, 0.44), (30, 30, 30))


def _mirror(img: np.ndarray, c: np.ndarray, s: str | None) -> None:
    fill_coords(img, point_in_rect(0.02, 0.98, 0.14, 0.86), c)
    fill_coords(img, point_in_rect(0.07, 0.93, 0.2, 0.8), (205, 220, 230))
    fill_coords(img, point_in_line(0.2, 0.72, 0.5, 0.28, 0.03), _WHITE)


def _water_dispenser(img: np.ndarray, c: np.ndarray, s: str | None) -> None:
    fill_coords(img, point_in_rect(0.24, 0.76, 0.42, 0.96), c)
    fill_coords(img, point_in_circle(0.5, 0.24, 0.2), (120, 185, 240))
    fill_coords(img, point_in_rect(0.44, 0.56, 0.6, 0.7), (40, 90, 200))


def _locker(img: np.ndarray, c: np.ndarray, s: str | None) -> None:
    fill_coords(img, point_in_rect(0.1, 0.9, 0.02, 0.98), c)
    for y in (0.1, 0.17, 0.24):
        fill_coords(img, point_in_rect(0.25, 0.75, y, y + 0.03), _dark(c))
    fill_coords(img, point_in_rect(0.7, 0.78, 0.45, 0.6), _light(c, 0.7))
    if s == "open":
        fill_coords(img, point_in_rect(0.16, 0.84, 0.34, 0.92), (30, 30, 30))


def _potted_plant(img: np.ndarray, c: np.ndarray, s: str | None) -> None:
    fill_coords(img, point_in_triangle((0.28, 0.62), (0.72, 0.62), (0.5, 0.95)), c)
    fill_coords(img, point_in_rect(0.3, 0.7, 0.6, 0.8), c)
    for x, y, r in ((0.5, 0.32, 0.2), (0.32, 0.42, 0.15), (0.68, 0.42, 0.15)):
        fill_coords(img, point_in_circle(x, y, r), _LEAF)


def _bin(img: np.ndarray, c: np.ndarray, s: str | None) -> None:
    fill_coords(img, point_in_rect(0.26, 0.74, 0.32, 0.9), c)
    fill_coords(img, point_in_rect(0.2, 0.8, 0.22, 0.32), _dark(c))
    for x in (0.38, 0.5, 0.62):
        fill_coords(img, point_in_rect(x - 0.02, x + 0.02, 0.4, 0.82), _dark(c, 0.75))


_C = Category
_ROWS = [
    # office
    _C("desk", (2, 1), ("brown", "white", "grey", "black"), ("wooden", "metal"),
       glyph=_desk),
    _C("swivel chair", (1, 1), ("black", "grey", "blue", "red"),
       ("fabric", "leather", "plastic"), glyph=_swivel_chair),
    _C("printer", (1, 1), ("white", "grey", "black"), ("plastic",), ("on", "off"),
       glyph=_printer),
    _C("computer", (1, 1), ("black", "white", "grey"), ("plastic", "metal"),
       ("on", "off"), glyph=_computer),
    _C("whiteboard", (2, 1), ("white", "grey", "black"), ("metal", "plastic"),
       tall=True, wall=True, glyph=_whiteboard),
    _C("cabinet", (1, 1), ("grey", "white", "brown", "black"), ("metal", "wooden"),
       ("open", "closed"), tall=True, wall=True, glyph=_cabinet),
    _C("table", (2, 2), ("brown", "white", "black", "grey"),
       ("wooden", "glass", "marble"), glyph=_table),
    _C("chair", (1, 1), ("brown", "white", "black", "grey", "red"),
       ("wooden", "plastic", "metal"), glyph=_chair),
    # laboratory
    _C("lab bench", (3, 1), ("white", "grey", "black"), ("metal", "ceramic"),
       glyph=_lab_bench),
    _C("fume hood", (2, 1), ("white", "grey", "yellow"), ("metal", "glass"),
       ("open", "closed"), tall=True, wall=True, glyph=_fume_hood),
    _C("microscope", (1, 1), ("black", "white", "grey"), ("metal",),
       ("on", "off"), glyph=_microscope),
    _C("shelf", (2, 1), ("brown", "white", "grey", "black"), ("wooden", "metal"),
       tall=True, wall=True, glyph=_shelf),
    _C("sink", (1, 1), ("white", "grey"), ("ceramic", "metal"), wall=True,
       glyph=_sink),
    # home
    _C("sofa", (3, 1), ("grey", "blue", "brown", "red", "green"),
       ("fabric", "leather"), glyph=_sofa),
    _C("armchair", (1, 1), ("grey", "blue", "brown", "red", "green"),
       ("fabric", "leather"), glyph=_armchair),
    _C("tv", (2, 1), ("black", "grey", "white"), ("plastic", "metal"), ("on", "off"),
       wall=True, glyph=_tv),
    _C("bed", (2, 3), ("white", "blue", "grey", "pink", "green"), ("wooden", "fabric"),
       glyph=_bed),
    _C("fridge", (1, 1), ("white", "grey", "black"), ("metal",), ("open", "closed"),
       tall=True, wall=True, glyph=_fridge),
    _C("microwave", (1, 1), ("white", "black", "grey"), ("metal",),
       ("on", "off"), wall=True, glyph=_microwave),
    _C("coffee machine", (1, 1), ("black", "red", "grey", "white"),
       ("metal", "plastic"), ("on", "off"), wall=True, glyph=_coffee_machine),
    _C("coffee table", (2, 1), ("brown", "white", "black"),
       ("wooden", "glass"), glyph=_coffee_table),
    _C("wardrobe", (2, 1), ("brown", "white", "grey"), ("wooden",),
       ("open", "closed"), tall=True, wall=True, glyph=_wardrobe),
    # gym
    _C("treadmill", (1, 2), ("black", "grey"), ("metal",), ("running", "idle"),
       glyph=_treadmill),
    _C("exercise bike", (1, 1), ("black", "red", "grey"), ("metal",),
       glyph=_exercise_bike),
    _C("dumbbell rack", (2, 1), ("black", "grey"), ("metal",), wall=True,
       glyph=_dumbbell_rack),
    _C("bench press", (1, 2), ("black", "red", "blue"), ("metal", "leather"),
       glyph=_bench_press),
    _C("mirror", (2, 1), ("black", "grey", "white"), ("glass",), tall=True,
       wall=True, glyph=_mirror),
    _C("water dispenser", (1, 1), ("white", "blue", "grey"), ("plastic",),
       wall=True, glyph=_water_dispenser),
    _C("locker", (1, 1), ("grey", "blue", "red", "green"), ("metal",),
       ("open", "closed"), tall=True, wall=True, glyph=_locker),
    # anywhere
    _C("potted plant", (1, 1), ("white", "brown", "grey", "black", "orange"),
       ("ceramic", "plastic"), glyph=_potted_plant),
    _C("bin", (1, 1), ("grey", "black", "blue", "green", "white"), ("plastic", "metal"),
       ("full", "empty"), glyph=_bin),
]
CATEGORIES: dict[str, Category] = {c.name: c for c in _ROWS}
if set(CATEGORIES) != set(NOUNS):
    raise AssertionError("every category needs a noun in maconav.vocabulary.NOUNS and a row here")
#: Category names longest first (phrase parsing tries "coffee table" before "table").
CATEGORY_NAMES: tuple[str, ...] = tuple(sorted(CATEGORIES, key=lambda n: (-len(n), n)))
_INDEX = {name: i for i, name in enumerate(CATEGORIES)}
_COLOUR_INDEX = {name: i for i, name in enumerate(COLOURS)}
#: First encode() type index of scene objects, far above MiniGrid's own (0..10).
TYPE_BASE = 100
WINDOW_TYPE = TYPE_BASE + len(CATEGORIES)
DOOR_TYPE = WINDOW_TYPE + 1
VOID_TYPE = WINDOW_TYPE + 2


def category(name: str) -> Category:
    """The category called ``name``; ``KeyError`` with the known names otherwise."""
    try:
        return CATEGORIES[name]
    except KeyError:
        raise KeyError(f"unknown category {name!r}") from None


def plural(name: str) -> str:
    return CATEGORIES[name].plural


# --------------------------------------------------------------------------- world objects


class SceneThing(WorldObj):
    """One footprint cell of a scene object: MiniGrid ``type`` = category.

    ``WorldObj.__init__`` accepts MiniGrid's own types and colours only, so the
    attributes are set here directly; ``encode`` returns indices above MiniGrid's own
    (they key the tile cache, so each (category, colour, state) renders its own tile).
    """

    def __init__(self, category_name: str, color: str | None, material: str | None = None,
                 state: str | None = None, object_id: str | None = None) -> None:
        info = category(category_name)
        self.type = category_name
        self.color = color  # type: ignore[assignment]  # None: a colourless category
        self.material = material
        self.state = state
        self.object_id = object_id
        self.tall = info.tall
        self.contains = None
        self.init_pos = None
        self.cur_pos = None

    def can_overlap(self) -> bool:
        return False

    def see_behind(self) -> bool:
        return not self.tall

    def encode(self) -> tuple[int, int, int]:
        states = CATEGORIES[self.type].states
        state = states.index(self.state) + 1 if self.state in states else 0
        return (TYPE_BASE + _INDEX[self.type], _COLOUR_INDEX.get(self.color or "", 99), state)

    def render(self, img: np.ndarray) -> np.ndarray:
        rgb = np.array(PALETTE.get(self.color or "", (150, 150, 150)))
        CATEGORIES[self.type].glyph(img, rgb, self.state)
        return img


class Window(WorldObj):
    """A window in a wall: blocks motion, lets sight through; perceived as "window"."""

    def __init__(self) -> None:
        self.type = "window"
        self.color = "white"
        self.contains = None
        self.init_pos = None
        self.cur_pos = None

    def see_behind(self) -> bool:
        return True

    def encode(self) -> tuple[int, int, int]:
        return (WINDOW_TYPE, 0, 0)

    def render(self, img: np.ndarray) -> np.ndarray:
        fill_coords(img, point_in_rect(0, 1, 0, 1), (95, 125, 145))
        fill_coords(img, point_in_rect(0.1, 0.9, 0.1, 0.9), _GLASS)
        fill_coords(img, point_in_rect(0.47, 0.53, 0.1, 0.9), (95, 125, 145))
        fill_coords(img, point_in_line(0.2, 0.75, 0.4, 0.25, 0.03), _WHITE)
        return img


class VoidCell(Wall):
    """Outside the building: solid, drawn dark, perceived as a wall."""

    def __init__(self) -> None:
        super().__init__("grey")

    def encode(self) -> tuple[int, int, int]:
        return (VOID_TYPE, 0, 0)

    def render(self, img: np.ndarray) -> np.ndarray:
        fill_coords(img, point_in_rect(0, 1, 0, 1), (22, 22, 26))
        return img


class SceneDoor(Door):
    """A door that opens when the robot moves into it; a glass one lets sight through."""

    def __init__(self, glass: bool = False, color: str = "brown", is_open: bool = False) -> None:
        super().__init__("grey", is_open=is_open, is_locked=False)
        self.glass = glass
        self.color = color

    def see_behind(self) -> bool:
        return self.glass or self.is_open

    def encode(self) -> tuple[int, int, int]:
        return (DOOR_TYPE, _COLOUR_INDEX.get(self.color, 99),
                (0 if self.is_open else 1) + (2 if self.glass else 0))

    def render(self, img: np.ndarray) -> np.ndarray:
        frame = np.array(PALETTE.get(self.color, (150, 150, 150)))
        if self.is_open:
            fill_coords(img, point_in_rect(0.86, 1.0, 0.0, 1.0), frame)
            if self.glass:
                fill_coords(img, point_in_rect(0.9, 0.97, 0.04, 0.96), _GLASS)
            return img
        fill_coords(img, point_in_rect(0, 1, 0, 1), frame)
        if self.glass:
            fill_coords(img, point_in_rect(0.08, 0.92, 0.08, 0.92), _GLASS)
            fill_coords(img, point_in_line(0.25, 0.75, 0.55, 0.25, 0.03), _WHITE)
        else:
            fill_coords(img, point_in_rect(0.08, 0.92, 0.08, 0.92), _dark(frame, 0.7))
            fill_coords(img, point_in_circle(0.76, 0.52, 0.07), (230, 200, 90))
        return img
