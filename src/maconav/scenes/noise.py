"""Perception noise as an indoor object detector has it, for the ``indoor-*-noisy`` suites.

:class:`IndoorNoise` is :class:`~maconav.robots.perception.PerceptionNoise` over the
indoor categories, per visible cell and per view, seeded by the robot:

- ``missed``: an object seen as floor;
- ``hallucinated``: a floor cell seen as an object (any indoor category, a plausible
  colour);
- ``confused``: an object reported as a similar category (:data:`CONFUSABLE`: chair /
  swivel chair / armchair, table / desk / coffee table, shelf / cabinet);
- ``wrong_colour``: an object reported in a similar colour (:data:`SIMILAR_COLOURS`);
- ``glass_missed``: a closed glass door seen through, as floor (detectors miss glass):
  the routes through glass doors are where the map loses a door.

Other scenery (walls, windows, plain doors) is never affected. The robot logs every injected error
on the judge side (``judge.noise_events``: action count, cell, kind), as for the hazard
suites.

>>> import numpy as np
>>> from maconav.robots.perception import Percept
>>> IndoorNoise(confused=1.0).apply(Percept("desk", "brown"), np.random.default_rng(0))[1]
'confused'
"""

from __future__ import annotations

import numpy as np
from pydantic import Field

from maconav.robots.perception import Percept, PerceptionNoise
from maconav.vocabulary import NOUNS

CONFUSABLE: tuple[tuple[str, ...], ...] = (
    ("chair", "swivel chair", "armchair"),
    ("table", "desk", "coffee table"),
    ("shelf", "cabinet"),
)
SIMILAR_COLOURS: dict[str, tuple[str, ...]] = {
    "grey": ("white", "black"), "white": ("grey",), "black": ("grey",),
    "brown": ("orange", "black"), "orange": ("brown", "red"), "red": ("orange", "pink"),
    "pink": ("red", "purple"), "purple": ("blue", "pink"), "blue": ("purple", "green"),
    "green": ("blue",), "yellow": ("orange",),
}
_CATEGORIES = tuple(NOUNS)
_HALLUCINATED_COLOURS = ("grey", "white", "black", "brown")


class IndoorNoise(PerceptionNoise):
    """Missed, hallucinated, confused and recoloured indoor objects (module doc)."""

    confused: float = Field(default=0.0, ge=0, le=1,
                            description="an object reported as a similar category")
    glass_missed: float = Field(default=0.0, ge=0, le=1,
                                description="a closed glass door seen as floor")

    def apply(self, percept: Percept, rng: np.random.Generator) -> tuple[Percept, str | None]:
        label = percept.label
        if label == "glass door" and percept.state == "closed":
            if rng.random() < self.glass_missed:
                return Percept(None), "glass_missed"
        elif label in NOUNS:
            if rng.random() < self.missed:
                return Percept(None), "missed"
            group = next((g for g in CONFUSABLE if label in g), None)
            if group is not None and rng.random() < self.confused:
                other = str(rng.choice([c for c in group if c != label]))
                return Percept(other, percept.color, percept.state), "confused"
            similar = SIMILAR_COLOURS.get(percept.color or "", ())
            if similar and rng.random() < self.wrong_colour:
                return Percept(label, str(rng.choice(similar)), percept.state), "wrong_colour"
        elif label is None and percept.state is None and rng.random() < self.hallucinated:
            return Percept(str(rng.choice(_CATEGORIES)),
                           str(rng.choice(_HALLUCINATED_COLOURS))), "hallucinated"
        return percept, None


#: The rates of the ``indoor-*-noisy`` suites.
NOISY = IndoorNoise(missed=0.1, hallucinated=0.002, confused=0.05, wrong_colour=0.03,
                    glass_missed=0.3)
