"""What a simulated robot's detector reports for one cell, and seeded perception noise.

``Percept`` is one cell as the detector sees it; ``default_percept`` is an ideal
detector. ``PerceptionNoise`` injects missed, hallucinated and mislabelled
objects. Noise acts per cell and per view, after the scene's own perception model, so
it wraps any suite. Rates are probabilities: ``missed`` and ``wrong_colour``
per visible object, ``hallucinated`` per visible floor cell.

>>> import numpy as np
>>> noise = PerceptionNoise(missed=1.0)
>>> noise.apply(Percept("ball", "red"), np.random.default_rng(0))
(Percept(label=None, color=None, state=None), 'missed')
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from minigrid.core.world_object import Door, WorldObj
from pydantic import Field

from maconav.types import Model

#: Objects that noise may miss, invent or recolour (scenery is never affected).
NOISY_LABELS = ("ball", "box", "key")
COLOURS = ("red", "green", "blue", "purple", "yellow", "grey")


@dataclass(frozen=True)
class Percept:
    """One cell as the detector sees it; ``label=None`` is walkable floor (``state`` may
    then carry a visual cue such as "glare")."""

    label: str | None
    color: str | None = None
    state: str | None = None


def default_percept(obj: WorldObj | None) -> Percept:
    """An ideal detector: exactly what the cell holds."""
    if obj is None:
        return Percept(None)
    if isinstance(obj, Door):
        return Percept("door", obj.color,
                       "locked" if obj.is_locked else ("open" if obj.is_open else "closed"))
    return Percept(obj.type, obj.color)


class PerceptionNoise(Model):
    """Rates of the three perception errors the paper names."""

    missed: float = Field(default=0.0, ge=0, le=1, description="an object seen as floor")
    hallucinated: float = Field(default=0.0, ge=0, le=1, description="floor seen as an object")
    wrong_colour: float = Field(default=0.0, ge=0, le=1, description="an object's colour wrong")

    def apply(self, percept: Percept, rng: np.random.Generator) -> tuple[Percept, str | None]:
        """The noisy percept and the kind of error injected (None when exact)."""
        if percept.label in NOISY_LABELS:
            if rng.random() < self.missed:
                return Percept(None), "missed"
            if rng.random() < self.wrong_colour:
                others = [c for c in COLOURS if c != percept.color]
                return Percept(percept.label, str(rng.choice(others)), percept.state), \
                    "wrong_colour"
        elif percept.label is None and percept.state is None and rng.random() < self.hallucinated:
            return Percept(str(rng.choice(NOISY_LABELS)), str(rng.choice(COLOURS))), \
                "hallucinated"
        return percept, None
