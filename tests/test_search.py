"""The executor's level-by-level BFS stops early without changing a single decision."""

from __future__ import annotations

from typing import Any

import pytest

from maconav.agents.executor import MapExecutor
from maconav.agents.search import LevelSearch
from maconav.config import RunConfig
from maconav.eval.ablation_rows import get_ablation
from maconav.tasks.suites import get_suite
from maconav.types import ActionProposal


class CheckedExecutor(MapExecutor):
    """Plans each step twice, with the early-stopping search and with a full one, and
    insists on the same proposal and the same remembered frontier."""

    checked = 0
    _explore_goal: int | None

    def _plan_pass(self, *args: Any, **kwargs: Any) -> ActionProposal:
        remembered = self._explore_goal
        fast = super()._plan_pass(*args, **kwargs)
        fast_goal, self._explore_goal = self._explore_goal, remembered
        self._full = True
        try:
            full = super()._plan_pass(*args, **kwargs)
        finally:
            self._full = False
        assert fast == full and self._explore_goal == fast_goal
        self.checked += 1
        return fast

    def _searcher(self, *args: Any, **kwargs: Any) -> LevelSearch:
        search = super()._searcher(*args, **kwargs)
        if getattr(self, "_full", False):
            search.run()
        return search


@pytest.mark.parametrize(("suite", "seed", "door_bonus"), [
    ("chain-3", 0, 0.0), ("babyai-gotoseq", 1, 0.0), ("hazard-mixed", 2, 0.0),
    ("babyai-gotoseq", 1, 10.0)])  # the bound counts the door bonus
def test_early_stopping_search_plans_as_the_full_one(suite: str, seed: int,
                                                     door_bonus: float) -> None:
    s = get_suite(suite)
    master = get_ablation("full").build(RunConfig(suite=suite), s.cell_size)
    master.executor = executor = CheckedExecutor(door_bonus=door_bonus)
    with s.make_robot(seed) as robot:
        robot.reset()
        record = master.run_episode(robot, robot.env.mission)
    assert record.final_phase == "DONE"
    assert executor.checked >= len(record.steps) - 1


def test_search_reaches_the_nearest_goal_level_only() -> None:
    # a corridor v0 – v1 – v2 – v3 along +x
    forward = [[1, None, None, None], [2, None, 0, None], [3, None, 1, None],
               [None, None, 2, None]]
    search = LevelSearch(forward, (0, 0))
    search.reach({(1, 0), (3, 0)})
    assert search.dist[(1, 0)] == 1 and (3, 0) not in search.dist and not search.done
    search.run()
    assert search.dist[(3, 0)] == 3 and search.done
    assert search.parent[(3, 0)] == ((2, 0), search.parent[(1, 0)][1])
