"""The suites: named families of seeded episodes, all registered.

This module defines the MiniGrid suites (BabyAI, ``chain-*``, ``hazard-*``) and
``babyai:<env id>``, and loads the indoor ones of ``maconav.scenes.suites``
(``indoor-*``, ``scene:PATH``) into the registry of :mod:`maconav.tasks.registry`.
Episode ``i`` of a suite uses seed ``seed_offset + i``.

>>> get_suite("chain-3").name
'chain-3'
>>> sorted(list_suites())[:2]
['babyai-gotoseq', 'chain-3']
"""

from __future__ import annotations

from collections.abc import Callable

import gymnasium as gym
import minigrid  # noqa: F401  (registers the BabyAI environments)
from minigrid.minigrid_env import MiniGridEnv

from maconav.robots.minigrid import UnsupportedMissionError
from maconav.robots.perception import PerceptionNoise
from maconav.scenes.suites import SCENE_PREFIX, register_indoor_suites
from maconav.tasks.hazards import HazardLevel
from maconav.tasks.levels import ChainLevel
from maconav.tasks.registry import (
    Suite,
    UnknownSuiteError,
    get_suite,
    list_suites,
    register_prefix,
    register_suite,
)

__all__ = ["BABYAI_PREFIX", "SCENE_PREFIX", "Suite", "UnknownSuiteError", "get_suite",
           "list_suites", "register_suite"]

BABYAI_PREFIX = "babyai:"
_PROBE_SEEDS = (0, 1, 2)


def _babyai_env(env_id: str) -> Callable[[], MiniGridEnv]:
    def make() -> MiniGridEnv:
        return gym.make(env_id).unwrapped  # type: ignore[return-value]
    return make


def _babyai_suite(env_id: str) -> Suite:
    """``babyai:<env id>``: any go-to BabyAI level."""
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
register_prefix(BABYAI_PREFIX, _babyai_suite, "babyai:<env id>")
register_indoor_suites()
