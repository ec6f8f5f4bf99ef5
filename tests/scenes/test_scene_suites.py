"""The indoor suites, ``scene:PATH``, and the rule-based stack on every scenario."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from maconav.config import RunConfig
from maconav.eval.metrics import suite_metrics
from maconav.eval.runner import run_episode
from maconav.master import MasterConfig
from maconav.scenes.format import SceneError
from maconav.scenes.generators import SCENARIOS
from maconav.scenes.judge import SceneJudge
from maconav.scenes.suites import register_indoor_suites, scenario_suite, scene_suite
from maconav.tasks.suites import UnknownSuiteError, get_suite, list_suites
from maconav.types import Pose

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "scenes" / "my_lab.toml"
NAMES = ["indoor-office", "indoor-lab", "indoor-home", "indoor-gym", "indoor-mixed"]
NOISY = [f"{name}-noisy" for name in NAMES]


def test_register_indoor_suites_is_idempotent() -> None:
    assert register_indoor_suites() == NAMES + NOISY
    assert register_indoor_suites() == NAMES + NOISY
    assert set(NAMES + NOISY) <= set(list_suites())
    for name in NAMES + NOISY:
        suite = get_suite(name)
        assert suite.cell_size == 0.5 and suite.description
        assert (suite.noise is not None) == name.endswith("-noisy")


@pytest.mark.parametrize("name", NAMES)
def test_suites_make_working_robots(name: str) -> None:
    robot = get_suite(name).make_robot(3)
    assert robot.reset() == Pose(x=0, y=0, theta=0)
    assert isinstance(robot.judge, SceneJudge)
    assert robot.env.mission == robot.env.episode.instruction
    assert 3 <= len(robot.judge.key_points) <= 6
    assert robot.step_m == 0.5


def test_mixed_draws_every_scenario() -> None:
    suite = scenario_suite("mixed")
    env = suite.make_env()
    seen = set()
    for seed in range(16):
        env.reset(seed=seed)
        seen.add(env.episode.scenario)
    assert seen == set(SCENARIOS)


def test_scene_path_suite(tmp_path) -> None:
    suite = get_suite(f"scene:{EXAMPLE}")
    assert suite.name == f"scene:{EXAMPLE}"
    assert "2 hand-written task(s)" in suite.description
    env = suite.make_env()
    env.reset(seed=0)
    first = env.episode.instruction
    env.reset(seed=1)
    assert env.episode.instruction != first
    env.reset(seed=2)
    assert env.episode.instruction == first  # tasks in turn


def test_scene_path_without_tasks_generates_instructions(tmp_path) -> None:
    text = EXAMPLE.read_text(encoding="utf-8")
    path = tmp_path / "no_tasks.toml"
    path.write_text(text[: text.index("[[tasks]]")], encoding="utf-8")
    suite = scene_suite(path)
    assert "generated instructions" in suite.description
    env = suite.make_env()
    env.reset(seed=5)
    assert env.episode.scene.name == "my lab" and len(env.episode.key_points) >= 3


def test_a_broken_scene_path_fails_in_one_line() -> None:
    broken = EXAMPLE.with_name("broken_overlap.toml")
    with pytest.raises(UnknownSuiteError) as err:
        get_suite(f"scene:{broken}")
    assert str(err.value) == f"{broken}: objects 'scope' and 'bin-1' overlap at (5, 3)"
    with pytest.raises(UnknownSuiteError, match="cannot read"):
        get_suite("scene:/nonexistent/scene.toml")
    with pytest.raises(SceneError, match="cannot read"):
        scene_suite("/nonexistent/scene.toml")


def _config(suite: str) -> RunConfig:
    # a smaller budget keeps this fast; the benchmark uses the default one
    return RunConfig(suite=suite, master=MasterConfig(max_steps_base=60,
                                                      max_steps_per_subtask=40))


@pytest.mark.parametrize("name", NAMES)
def test_rule_based_stack_runs_episodes(name: str) -> None:
    results = [run_episode(_config(name), i) for i in range(2)]
    for result in results:
        assert result.oracle_actions >= 2 and result.metrics.key_points >= 3
        assert result.final_phase in ("DONE", "FAILED")
        assert result.actions and result.metrics.NL == len(result.actions)
    summary = suite_metrics([r.metrics for r in results])
    assert summary.episodes == 2 and summary.SR is not None and summary.KPA is not None


def test_rule_based_stack_on_the_example_scene() -> None:
    result = run_episode(RunConfig(suite=f"scene:{EXAMPLE}"), 0)
    assert result.plan[:3] == ["glass door into the lab",  # what rules make of it
                               "microscope between the two lab benches",
                               "sink by the window"]
    assert result.metrics.key_points == 5


@pytest.mark.slow
@pytest.mark.parametrize("name", NAMES)
def test_rule_based_stack_50_episodes(name: str) -> None:
    results = [run_episode(RunConfig(suite=name), i) for i in range(50)]
    summary = suite_metrics([r.metrics for r in results])
    print(f"\n{name}: SR={summary.SR:.3f} SPL={summary.SPL:.3f} KPA={summary.KPA:.3f} "
          f"OSR={summary.OSR:.3f} NL={summary.NL:.1f}")
    assert summary.episodes == 50


def test_an_edited_scene_file_is_read_again(tmp_path) -> None:
    path = tmp_path / "lab.toml"
    path.write_text(EXAMPLE.read_text(encoding="utf-8"), encoding="utf-8")
    assert scene_suite(path) is scene_suite(path)
    broken = EXAMPLE.with_name("broken_overlap.toml").read_text(encoding="utf-8")
    path.write_text(broken, encoding="utf-8")
    os.utime(path, ns=(1, 10**18))
    with pytest.raises(SceneError, match="overlap"):
        scene_suite(path)
