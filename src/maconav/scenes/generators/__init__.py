"""Procedural scene generators, one per scenario of the paper, seeded and deterministic.

>>> sorted(GENERATORS)
['gym', 'home', 'lab', 'office']
>>> generate_scene("lab", 4) == generate_scene("lab", 4)
True
"""

from __future__ import annotations

from collections.abc import Callable

from maconav.scenes.episode import Episode
from maconav.scenes.format import Scene, SceneError
from maconav.scenes.generators import gym, home, lab, office

GENERATORS: dict[str, Callable[[int], Scene]] = {
    "office": office.generate,
    "lab": lab.generate,
    "home": home.generate,
    "gym": gym.generate,
}
SCENARIOS: tuple[str, ...] = tuple(GENERATORS)


def generate_scene(scenario: str, seed: int) -> Scene:
    """The scene of one scenario for one seed."""
    try:
        make = GENERATORS[scenario]
    except KeyError:
        raise SceneError(f"unknown scenario {scenario!r}; known: {', '.join(SCENARIOS)}") \
            from None
    return make(seed)


def generate_episode(scenario: str, seed: int) -> Episode:
    """A generated scene and a generated instruction on it (both from ``seed``)."""
    from maconav.scenes.instructions import generate_task

    return generate_task(generate_scene(scenario, seed), seed=seed)


__all__ = ["GENERATORS", "SCENARIOS", "generate_episode", "generate_scene"]
