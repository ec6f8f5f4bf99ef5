"""Helpers for the LLM agent tests: JSON replies and a real chain-3 scene."""

from __future__ import annotations

import json
from typing import Any

from maconav.agents import RuleBasedPlanner, SemanticObserver
from maconav.robots.minigrid import MiniGridRobot
from maconav.tasks.suites import get_suite
from maconav.types import SceneDescription, Subtask, Views


def reply(**fields: Any) -> str:
    """A model reply: the fields as JSON."""
    return json.dumps(fields)


class Scene:
    """The start of chain-3 episode 0: robot, views, first subtask, rule-based description."""

    def __init__(self) -> None:
        self.robot: MiniGridRobot = get_suite("chain-3").make_robot(0)
        self.robot.reset()
        self.plan = RuleBasedPlanner().decompose(self.robot.env.mission, [])
        self.subtask: Subtask = self.plan.subtasks[0]
        self.views: Views = self.robot.observe()
        self.description: SceneDescription = SemanticObserver().describe(self.views,
                                                                         self.subtask)
