"""The indoor suites and ``scene:PATH``, for the suites registry of ``maconav.tasks.suites``.

- ``indoor-office``, ``indoor-lab``, ``indoor-home``, ``indoor-gym``: episode ``i`` is a
  generated scene of that scenario and a generated instruction on it, both from seed i.
- ``indoor-mixed``: the scenario is drawn from the seed too.
- ``scene:PATH``: a scene file. Its hand-written ``[[tasks]]`` are the episodes
  (seed ``s`` runs task ``s mod n``); a file without tasks gets a generated
  instruction per seed on its fixed floor plan.

:func:`register_indoor_suites` adds the five named suites to the registry (idempotent);
:func:`resolve_suite` answers ``scene:PATH`` names. :func:`run_scene_episode` runs and
judges one episode like ``maconav.eval.runner.run_episode`` but with the scene oracle,
for use until the registry and the oracle know about scenes.

>>> suite = scenario_suite("gym")
>>> robot = suite.make_robot(7)
>>> _ = robot.reset()
>>> robot.judge.key_points[-1].kind
'object'
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING

from maconav.robots.minigrid import MiniGridRobot
from maconav.scenes.episode import Episode, episode_from_task
from maconav.scenes.format import Scene, SceneError
from maconav.scenes.generators import SCENARIOS, generate_episode
from maconav.scenes.generators.common import Rng
from maconav.scenes.instructions import generate_task
from maconav.scenes.judge import SceneRobot, scene_shortest_plan
from maconav.scenes.load import EpisodeSource, SceneEnv, load_scene
from maconav.tasks.suites import Suite, get_suite, list_suites, register_suite

if TYPE_CHECKING:
    from maconav.config import RunConfig
    from maconav.eval.runner import EpisodeResult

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


@dataclass(frozen=True)
class SceneSuite(Suite):
    """A suite of scene episodes: its robots use the scene judge."""

    def make_robot(self, seed: int, include_rgb: bool = False) -> MiniGridRobot:
        return SceneRobot(self.make_env(), seed=seed, cell_size=self.cell_size,
                          include_rgb=include_rgb, noise=self.noise)


def mixed_episode(seed: int) -> Episode:
    """``indoor-mixed``: a scenario drawn from the seed, then its episode for that seed."""
    return generate_episode(Rng("mixed", seed).choice(SCENARIOS), seed)


def _env_factory(source: EpisodeSource) -> Callable[[], SceneEnv]:
    def make() -> SceneEnv:
        return SceneEnv(source)
    return make


def scenario_suite(scenario: str) -> SceneSuite:
    """``indoor-<scenario>`` (``mixed`` for all four)."""
    if scenario == "mixed":
        return SceneSuite("indoor-mixed", "office, lab, home and gym episodes, the scenario "
                          "drawn per seed", _env_factory(mixed_episode), cell_size=CELL_SIZE)
    if scenario not in SCENARIOS:
        raise SceneError(f"unknown scenario {scenario!r}; known: {', '.join(SCENARIOS)}, mixed")
    return SceneSuite(f"indoor-{scenario}", DESCRIPTIONS[scenario],
                      _env_factory(lambda seed: generate_episode(scenario, seed)),
                      cell_size=CELL_SIZE)


def indoor_suites() -> list[SceneSuite]:
    return [scenario_suite(s) for s in (*SCENARIOS, "mixed")]


def register_indoor_suites() -> list[str]:
    """Add the five indoor suites to the registry (again is a no-op); their names."""
    known = set(list_suites())
    names = []
    for suite in indoor_suites():
        if suite.name not in known:
            register_suite(suite)
        names.append(suite.name)
    return names


def scene_episodes(scene: Scene) -> EpisodeSource:
    """Seed → episode for a fixed scene: its tasks in turn, or generated instructions."""
    def source(seed: int) -> Episode:
        if scene.tasks:
            return episode_from_task(scene, scene.tasks[seed % len(scene.tasks)], seed)
        return generate_task(scene, seed=seed)
    return source


@lru_cache(maxsize=32)
def _file_suite(path: str, mtime_ns: int) -> SceneSuite:
    scene = load_scene(path)
    kind = f"{len(scene.tasks)} hand-written task(s)" if scene.tasks else \
        "generated instructions"
    return SceneSuite(f"{SCENE_PREFIX}{path}", f"scene file {path} ({scene.name}), {kind}",
                      _env_factory(scene_episodes(scene)), cell_size=scene.cell_size)


def scene_suite(path: str | Path) -> SceneSuite:
    """The ``scene:PATH`` suite of a scene file (validated when first asked for, and again
    after the file changes)."""
    try:
        mtime = Path(path).stat().st_mtime_ns
    except OSError:
        mtime = -1  # load_scene names the problem
    return _file_suite(str(path), mtime)


def resolve_suite(name: str) -> SceneSuite | None:
    """``scene:PATH`` → its suite; ``indoor-*`` → the indoor suite; None for other names."""
    if name.startswith(SCENE_PREFIX):
        return scene_suite(name[len(SCENE_PREFIX):])
    if name.startswith("indoor-"):
        scenario = name.removeprefix("indoor-")
        if scenario in (*SCENARIOS, "mixed"):
            return scenario_suite(scenario)
    return None


def find_suite(name: str) -> Suite:
    """A scene suite by name, else whatever the registry has under that name."""
    return resolve_suite(name) or get_suite(name)


# --------------------------------------------------------------------------- running


def run_scene_episode(config: RunConfig, index: int,
                      suite: Suite | None = None) -> EpisodeResult:
    """Run and judge one episode of a scene suite with the agent stack of
    ``config.ablation`` (rule-based): an ``EpisodeResult`` whose L* comes from the scene
    oracle. ``suite`` defaults to ``config.suite``. No run directory is written.

    Reflection accuracy (RA) is tallied by ``eval.reflection`` with its own oracle, which
    treats region key points like objects until ``tasks.oracle`` asks the judge for its
    oracle; everything else is exact.
    """
    from maconav.eval.ablations import get_ablation
    from maconav.eval.metrics import episode_metrics
    from maconav.eval.reflection import reflection_counts
    from maconav.eval.runner import EpisodeResult, OracleViolation, Timing

    suite = suite or find_suite(config.suite)
    seed = config.seed_offset + index
    master = get_ablation(config.ablation).build(config, suite.cell_size)
    started = time.perf_counter()
    with suite.make_robot(seed) as robot:
        robot.reset()
        judge = robot.judge
        judge.oracle_actions = len(scene_shortest_plan(judge))
        record = master.run_episode(robot, robot.env.mission)
        report = judge.report()
        reflection = reflection_counts(record, judge)
    total = time.perf_counter() - started
    metrics = episode_metrics(report, radius=config.radius_m, wall_s=total,
                              reflection=reflection)
    if metrics.success and metrics.NL < judge.oracle_actions:
        raise OracleViolation(f"seed {seed}: success in {metrics.NL} < L* = "
                              f"{judge.oracle_actions} actions")
    plan = [s.landmark.phrase() for s in record.plan.subtasks] if record.plan else []
    return EpisodeResult(
        suite=suite.name, index=index, seed=seed, instruction=record.instruction, plan=plan,
        final_phase=record.final_phase, reason=record.reason, actions=report.actions,
        oracle_actions=judge.oracle_actions, view_turns=record.view_turns, metrics=metrics,
        timing=Timing(env_s=record.wall_env_s, agents_s=record.wall_agents_s, total_s=total))
