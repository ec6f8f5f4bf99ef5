"""Door-first exploration: a closed door on the frontier earns ``door_bonus`` actions."""

from __future__ import annotations

import pytest

from maconav.agents.executor import MapExecutor
from maconav.types import Action, LandmarkSpec, Pose, SceneDescription, Subtask

START = Pose(x=0, y=0, theta=0)  # facing +x


def corridor(door_bonus: float) -> MapExecutor:
    """A walled corridor y=0: open floor from x=-1 to x=4 with unknown space past x=-1
    (3 actions away: two turns and a step), and a closed door at x=5 (5 steps ahead)."""
    executor = MapExecutor(door_bonus=door_bonus)
    executor.reset(START)
    free = [(float(x), 0.0) for x in range(-1, 5)]
    walls = [(float(x), float(y)) for x in range(-1, 6) for y in (-1, 1)]
    executor.update_map(START, SceneDescription(
        pose=START, summary="a corridor", free_space=free, passable=[(5.0, 0.0)],
        obstacles=walls), 0)
    return executor


def first(executor: MapExecutor, spec: LandmarkSpec) -> Action:
    subtask = Subtask(index=0, text="go to it", landmark=spec, group=0)
    return executor.decide(subtask, SceneDescription(pose=START, summary=""), []).action


@pytest.mark.parametrize(("bonus", "spec", "expected"), [
    (0.0, LandmarkSpec(label="ball"), Action.TURN_LEFT),  # the nearer frontier
    (10.0, LandmarkSpec(label="ball"), Action.MOVE_FORWARD),  # the door, farther
    # the target's room is named: which door leads there is for the rooms, not the bonus
    (10.0, LandmarkSpec(label="ball", room="kitchen"), Action.TURN_LEFT),
])
def test_a_closed_door_is_explored_first_only_with_the_bonus(
        bonus: float, spec: LandmarkSpec, expected: Action) -> None:
    assert first(corridor(bonus), spec) is expected
