"""The indoor suites and ``scene:PATH``, for the suites registry (``maconav.tasks.registry``).

- ``indoor-office``, ``indoor-lab``, ``indoor-home``, ``indoor-gym``: episode ``i`` is a
  generated scene of that scenario and a generated instruction on it, both from seed i.
- ``indoor-mixed``: the scenario is drawn from the seed too.
- ``indoor-<scenario>-noisy`` and ``indoor-mixed-noisy``: the same episodes seen through
  a noisy detector (:mod:`maconav.scenes.noise`: missed, hallucinated, confused and
  recoloured objects, every error logged on the judge side).
- ``scene:PATH``: a scene file. Its hand-written ``[[tasks]]`` are the episodes
  (seed ``s`` runs task ``s mod n``); a file without tasks gets a generated
  instruction per seed on its fixed floor plan.

:func:`register_indoor_suites` adds the five named suites and the ``scene:`` prefix
(answered by :func:`scene_suite`) to the registry; it is idempotent, and
``maconav.tasks.suites`` calls it, so every suite is there once that module is imported.
The environments bring their own judge and oracle (regions are entered), so
``maconav.eval.episode.run_episode`` runs and judges them like any suite.

>>> suite = scenario_suite("gym")
>>> robot = suite.make_robot(7)
>>> _ = robot.reset()
>>> robot.judge.key_points[-1].kind
'object'
"""

from __future__ import annotations

from collections.abc import Callable
from functools import lru_cache
from pathlib import Path

from maconav.scenes.episode import Episode, episode_from_task
from maconav.scenes.format import Scene, SceneError
from maconav.scenes.generators import SCENARIOS, generate_episode
from maconav.scenes.generators.common import Rng
from maconav.scenes.instructions import generate_task
from maconav.scenes.load import EpisodeSource, SceneEnv, load_scene
from maconav.scenes.noise import NOISY
from maconav.tasks.registry import (
    Suite,
    UnknownSuiteError,
    list_prefixes,
    list_suites,
    register_prefix,
    register_suite,
)

SCENE_PREFIX = "scene:"

#: Metres per cell of the generated scenes.
CELL_SIZE = 0.5
DESCRIPTIONS = {
    "office": "open-plan office, meeting room, print room and corridor; composite "
              "free-English instructions, 3-5 targets and pass-through waypoints",
    "lab": "laboratory with bench islands and fume hoods, prep room, lab office, corridor; "
           "composite free-English instructions",
    "home": "living room, kitchen, bedroom, bathroom (study) off a hallway; composite "
            "free-English instructions",
    "gym": "workout floor, locker room (studio) and reception; composite free-English "
           "instructions",
}


def mixed_episode(seed: int) -> Episode:
    """``indoor-mixed``: a scenario drawn from the seed, then its episode for that seed."""
    return generate_episode(Rng("mixed", seed).choice(SCENARIOS), seed)


def _env_factory(source: EpisodeSource) -> Callable[[], SceneEnv]:
    def make() -> SceneEnv:
        return SceneEnv(source)
    return make


def scenario_suite(scenario: str, noisy: bool = False) -> Suite:
    """``indoor-<scenario>`` (``mixed`` for all four); ``noisy``: ``…-noisy``."""
    noise, suffix, extra = (NOISY, "-noisy", "; noisy detector") if noisy else (None, "", "")
    if scenario == "mixed":
        return Suite(f"indoor-mixed{suffix}", "office, lab, home and gym episodes, the "
                     f"scenario drawn per seed{extra}", _env_factory(mixed_episode),
                     cell_size=CELL_SIZE, noise=noise)
    if scenario not in SCENARIOS:
        raise SceneError(f"unknown scenario {scenario!r}; known: {', '.join(SCENARIOS)}, mixed")
    return Suite(f"indoor-{scenario}{suffix}", DESCRIPTIONS[scenario] + extra,
                 _env_factory(lambda seed: generate_episode(scenario, seed)),
                 cell_size=CELL_SIZE, noise=noise)


def indoor_suites() -> list[Suite]:
    return [scenario_suite(s, noisy) for noisy in (False, True) for s in (*SCENARIOS, "mixed")]


def register_indoor_suites() -> list[str]:
    """Add the ten indoor suites and ``scene:PATH`` to the registry (again is a no-op);
    the suites' names."""
    known = set(list_suites())
    names = []
    for suite in indoor_suites():
        if suite.name not in known:
            register_suite(suite)
        names.append(suite.name)
    if SCENE_PREFIX not in list_prefixes():
        register_prefix(SCENE_PREFIX, _scene_file_suite, "scene:PATH")
    return names


def _scene_file_suite(path: str) -> Suite:
    try:
        return scene_suite(path)
    except SceneError as exc:
        raise UnknownSuiteError(str(exc)) from None


def scene_episodes(scene: Scene) -> EpisodeSource:
    """Seed → episode for a fixed scene: its tasks in turn, or generated instructions."""
    def source(seed: int) -> Episode:
        if scene.tasks:
            return episode_from_task(scene, scene.tasks[seed % len(scene.tasks)], seed)
        return generate_task(scene, seed=seed)
    return source


@lru_cache(maxsize=32)
def _file_suite(path: str, mtime_ns: int) -> Suite:
    scene = load_scene(path)
    kind = f"{len(scene.tasks)} hand-written task(s)" if scene.tasks else \
        "generated instructions"
    return Suite(f"{SCENE_PREFIX}{path}", f"scene file {path} ({scene.name}), {kind}",
                 _env_factory(scene_episodes(scene)), cell_size=scene.cell_size)


def scene_suite(path: str | Path) -> Suite:
    """The ``scene:PATH`` suite of a scene file (validated when first asked for, and again
    after the file changes)."""
    try:
        mtime = Path(path).stat().st_mtime_ns
    except OSError:
        mtime = -1  # load_scene names the problem
    return _file_suite(str(path), mtime)
