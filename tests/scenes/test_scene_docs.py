"""docs/scenes.md: its complete example validates and its task runs."""

from __future__ import annotations

import re
from pathlib import Path

from maconav.robots.minigrid import MiniGridRobot
from maconav.scenes.episode import episode_from_task
from maconav.scenes.format import parse_scene
from maconav.scenes.load import SceneEnv
from maconav.scenes.objects import CATEGORIES
from maconav.scenes.validate import first_problem
from maconav.tasks.oracle import shortest_plan

DOC = Path(__file__).resolve().parents[2] / "docs" / "scenes.md"


def _blocks() -> list[str]:
    return re.findall(r"```toml\n(.*?)```", DOC.read_text(encoding="utf-8"), flags=re.S)


def test_the_complete_example_validates_and_runs() -> None:
    scene = parse_scene(_blocks()[0], "toml", source="docs/scenes.md")
    assert first_problem(scene) is None
    episode = episode_from_task(scene, scene.tasks[0])
    robot = MiniGridRobot(SceneEnv(episode), seed=0, cell_size=scene.cell_size)
    robot.reset()
    for action in shortest_plan(robot.judge):
        robot.execute(action)
    assert robot.judge.report().success


def test_the_category_table_lists_every_category() -> None:
    text = DOC.read_text(encoding="utf-8")
    for name, info in CATEGORIES.items():
        row = f"| {name} | {info.size[0]}x{info.size[1]} |"
        assert row in text, row


def test_the_pictures_exist() -> None:
    for scenario in ("office", "lab", "home", "gym"):
        assert (DOC.parent / "img" / f"scene-{scenario}.png").stat().st_size > 10_000
