"""The suites registry: named families of seeded episodes.

Episode ``i`` of a suite uses seed ``seed_offset + i``.

>>> get_suite("chain-3").name
'chain-3'
>>> sorted(list_suites())[:2]
['babyai-gotoseq', 'chain-3']
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import gymnasium as gym
import minigrid  # noqa: F401  (registers the BabyAI environments)
from minigrid.minigrid_env import MiniGridEnv

from maconav.robots.minigrid import MiniGridRobot, UnsupportedMissionError
from maconav.robots.perception import PerceptionNoise
from maconav.tasks.hazards import HazardLevel
from maconav.tasks.levels import ChainLevel

BABYAI_PREFIX = "babyai:"
SCENE_PREFIX = "scene:"
_PROBE_SEEDS = (0, 1, 2)


class UnknownSuiteError(KeyError):
    """A suite name that the registry does not know."""

    def __str__(self) -> str:
        return str(self.args[0])


@dataclass(frozen=True)
class Suite:
    """A named, seeded family of MiniGrid episodes."""

    name: str
    description: str
    make_env: Callable[[], MiniGridEnv]
    cell_size: float = 1.0
    noise: PerceptionNoise | None = None

    def make_robot(self, seed: int, include_rgb: bool = False, repeat: int = 0) -> MiniGridRobot:
        """The robot of episode seed ``seed``; ``repeat`` > 0 reseeds its perception noise."""
        return MiniGridRobot(self.make_env(), seed=seed, cell_size=self.cell_size,
                             include_rgb=include_rgb, noise=self.noise, noise_seed=repeat)

    def seeds(self, episodes: int, seed_offset: int = 0) -> list[int]:
        if episodes < 0 or seed_offset < 0:
            raise ValueError("episodes and seed offset must be non-negative")
        return [seed_offset + i for i in range(episodes)]


_REGISTRY: dict[str, Suite] = {}


def register_suite(suite: Suite) -> Suite:
    if suite.name in _REGISTRY:
        raise ValueError(f"suite {suite.name!r} is already registered")
    _REGISTRY[suite.name] = suite
    return suite


def list_suites() -> list[str]:
    _load_scene_suites()
    return list(_REGISTRY)


_scenes_loaded = False


def _load_scene_suites() -> None:
    """The indoor suites, registered on first use: ``maconav.scenes`` imports this module,
    so registering them at import time would be circular."""
    global _scenes_loaded
    if not _scenes_loaded:
        _scenes_loaded = True
        from maconav.scenes.suites import register_indoor_suites

        register_indoor_suites()


def _babyai_env(env_id: str) -> Callable[[], MiniGridEnv]:
    def make() -> MiniGridEnv:
        return gym.make(env_id).unwrapped  # type: ignore[return-value]
    return make


def _babyai_suite(env_id: str) -> Suite:
    if env_id not in gym.registry or not env_id.startswith("BabyAI-"):
        raise UnknownSuiteError(
            f"unknown BabyAI level {env_id!r}: expected a registered id like "
            "'BabyAI-GoToLocal-v0'"
        )
    suite = Suite(name=BABYAI_PREFIX + env_id, description=f"BabyAI level {env_id}",
                  make_env=_babyai_env(env_id))
    for seed in _PROBE_SEEDS:  # a level that needs pickup or keys fails here, by name
        try:
            suite.make_robot(seed).reset()
        except UnsupportedMissionError as exc:
            raise UnsupportedMissionError(f"{env_id}: {exc}") from None
    return suite


def get_suite(name: str) -> Suite:
    """Look a suite up by name; ``babyai:<env id>`` works for any go-to BabyAI level and
    ``scene:PATH`` for a scene file (docs/scenes.md)."""
    _load_scene_suites()
    if name in _REGISTRY:
        return _REGISTRY[name]
    if name.startswith(BABYAI_PREFIX):
        return _babyai_suite(name[len(BABYAI_PREFIX):])
    if name.startswith(SCENE_PREFIX):
        from maconav.scenes.format import SceneError
        from maconav.scenes.suites import scene_suite

        try:
            return scene_suite(name[len(SCENE_PREFIX):])
        except SceneError as exc:
            raise UnknownSuiteError(str(exc)) from None
    known = ", ".join(sorted(_REGISTRY))
    raise UnknownSuiteError(f"unknown suite {name!r}; known suites: {known}, "
                            "babyai:<env id> or scene:PATH")


register_suite(Suite("babyai-gotoseq", "BabyAI-GoToSeq-v0: sequences of go-to clauses, 3×3 rooms",
                     _babyai_env("BabyAI-GoToSeq-v0")))
register_suite(Suite("chain-3", "ordered chain of 3 uniquely described targets, 3×3 rooms",
                     lambda: ChainLevel(num_targets=3)))
register_suite(Suite("chain-5", "ordered chain of 5 uniquely described targets, 3×3 rooms",
                     lambda: ChainLevel(num_targets=5)))
register_suite(Suite("hazard-glass", "3 ordered targets; glass panes in doorways on the route, "
                     "glare decoys", lambda: HazardLevel(num_targets=3, glass_panes=3, decoys=1)))
register_suite(Suite("hazard-noise", "chain-3 with missed, hallucinated and mislabelled objects",
                     lambda: ChainLevel(num_targets=3),
                     noise=PerceptionNoise(missed=0.15, hallucinated=0.004, wrong_colour=0.05)))
register_suite(Suite("hazard-mixed", "glass doorways, glare decoys, dead ends and perception "
                     "noise; 3 ordered targets",
                     lambda: HazardLevel(num_targets=3, glass_panes=2, decoys=2, dead_ends=2),
                     noise=PerceptionNoise(missed=0.1, hallucinated=0.002, wrong_colour=0.03)))
