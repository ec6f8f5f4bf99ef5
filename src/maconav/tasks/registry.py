"""The suites registry itself: named suites and name prefixes, and nothing built in.

The packages that define suites register them: ``maconav.tasks.suites`` the MiniGrid
ones and ``babyai:<env id>``, ``maconav.scenes.suites`` the indoor ones and
``scene:PATH``. Import :mod:`maconav.tasks.suites` to get the registry with all of them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from minigrid.minigrid_env import MiniGridEnv

from maconav.robots.minigrid import MiniGridRobot
from maconav.robots.perception import PerceptionNoise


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


@dataclass(frozen=True)
class Prefix:
    """Names ``<prefix><rest>`` that ``resolve(rest)`` turns into a suite (or raises
    :class:`UnknownSuiteError`); ``hint`` is how an error message spells the form."""

    prefix: str
    resolve: Callable[[str], Suite]
    hint: str


_SUITES: dict[str, Suite] = {}
_PREFIXES: dict[str, Prefix] = {}


def register_suite(suite: Suite) -> Suite:
    if suite.name in _SUITES:
        raise ValueError(f"suite {suite.name!r} is already registered")
    _SUITES[suite.name] = suite
    return suite


def register_prefix(prefix: str, resolve: Callable[[str], Suite], hint: str) -> None:
    """Answer every name starting with ``prefix`` by ``resolve`` (the rest of the name)."""
    if prefix in _PREFIXES:
        raise ValueError(f"suite prefix {prefix!r} is already registered")
    _PREFIXES[prefix] = Prefix(prefix, resolve, hint)


def list_suites() -> list[str]:
    """The named suites, in the order they were registered."""
    return list(_SUITES)


def list_prefixes() -> list[str]:
    """The registered name prefixes (``babyai:``, ``scene:``), in registration order."""
    return list(_PREFIXES)


def get_suite(name: str) -> Suite:
    """Look a suite up by name, or by a registered prefix."""
    if name in _SUITES:
        return _SUITES[name]
    for prefix in _PREFIXES.values():
        if name.startswith(prefix.prefix):
            return prefix.resolve(name[len(prefix.prefix):])
    known = ", ".join(sorted(_SUITES))
    forms = " or ".join(p.hint for p in _PREFIXES.values())
    raise UnknownSuiteError(f"unknown suite {name!r}; known suites: {known}"
                            + (f", {forms}" if forms else ""))
