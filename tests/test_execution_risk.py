"""Risky edges cost their expected probe: a near risky cell is tried, a far one avoided."""

from __future__ import annotations

import pytest

from maconav.agents.executor import MapExecutor, probe_cost
from maconav.types import (
    Action,
    Landmark,
    LandmarkSpec,
    Pose,
    SceneDescription,
    Subtask,
)

START = Pose(x=0, y=0, theta=0)
BALL = Subtask(index=0, text="go to the ball", landmark=LandmarkSpec(label="ball"), group=0)


def two_corridors() -> MapExecutor:
    """A direct corridor y=0 from (0,0) to the ball at (7,0), and a detour along y=2
    joined at x=0 and x=6: direct 6 actions to face the ball, detour 13."""
    free = [(x, 0) for x in range(7)] + [(x, 2) for x in range(7)] + [(0, 1), (6, 1)]
    free_f = [(float(x), float(y)) for x, y in free]
    walls = [(float(x), 1.0) for x in range(1, 6)] + [(7.0, 1.0), (7.0, 2.0)]
    executor = MapExecutor()
    executor.reset(START)
    description = SceneDescription(
        pose=START, summary="two corridors", free_space=free_f, obstacles=walls,
        landmarks=[Landmark(label="ball", x=7, y=0, bearing=0, distance=7, salience=1)])
    executor.update_map(START, description, 0)
    return executor


def first_action(executor: MapExecutor) -> tuple[Action, bool]:
    description = SceneDescription(pose=START, summary="")
    proposal = executor.decide(BALL, description, [])
    return proposal.action, proposal.risk_accepted


def test_without_risk_the_direct_corridor_is_taken() -> None:
    assert first_action(two_corridors()) == (Action.MOVE_FORWARD, False)


def test_a_risky_cell_next_to_the_robot_is_worth_probing() -> None:
    executor = two_corridors()
    executor.note_risk(1, 0, 0.75)  # probe: 6 extra actions < the 7-action detour
    assert first_action(executor) == (Action.MOVE_FORWARD, True)


def test_a_risky_cell_far_down_the_corridor_is_planned_around() -> None:
    executor = two_corridors()
    executor.note_risk(5, 0, 0.75)  # probe after 4 actions: 24 extra > the detour
    assert first_action(executor) == (Action.TURN_LEFT, False)


def test_a_vetoed_edge_is_a_wall_while_another_way_exists() -> None:
    executor = two_corridors()
    vetoed = executor.decide(BALL, SceneDescription(pose=START, summary=""), [])
    alternative = executor.alternative(BALL, SceneDescription(pose=START, summary=""), [],
                                       vetoed)
    assert alternative.action is Action.TURN_LEFT
    # next step, facing the same way again: the vetoed edge stays out of the plan
    assert first_action(executor)[0] is Action.TURN_LEFT


def test_a_memory_priced_veto_replans_with_the_price() -> None:
    executor = two_corridors()
    vetoed = executor.decide(BALL, SceneDescription(pose=START, summary=""), [])
    executor.note_risk(1, 0, 0.75)
    again = executor.alternative(BALL, SceneDescription(pose=START, summary=""), [], vetoed)
    assert (again.action, again.risk_accepted) == (Action.MOVE_FORWARD, True)


@pytest.mark.parametrize(("p", "after", "cost"), [(0.0, 5, 0.0), (0.5, 5, 10.0),
                                                   (0.75, 2, 12.0), (0.5, 0, 2.0)])
def test_probe_cost_is_the_expected_round_trip(p: float, after: float, cost: float) -> None:
    assert probe_cost(p, after) == pytest.approx(cost)


def test_probe_cost_of_a_certain_block_is_finite() -> None:
    assert probe_cost(1.0, 3) == pytest.approx(2 * 0.95 / 0.05 * 3)


def test_exploring_does_not_price_memory_risk() -> None:
    executor = two_corridors()
    executor.map.remove_landmark(executor.map.vertex_at(7, 0), "ball", None)
    executor.note_risk(1, 0, 0.75)  # would be probed anyway; price it far away too
    executor.note_risk(5, 0, 0.75)
    unknown = Subtask(index=0, text="go to the key", landmark=LandmarkSpec(label="key"),
                      group=0)
    description = SceneDescription(pose=START, summary="")
    routes = executor.routes(unknown, START)
    assert not routes.goals
    exploring = executor.decide(unknown, description, [])
    assert exploring.reason.startswith("exploring")
    # the same frontier as with no risk at all
    plain = two_corridors()
    plain.map.remove_landmark(plain.map.vertex_at(7, 0), "ball", None)
    assert (exploring.action, exploring.target_vertex) == (
        plain.decide(unknown, description, []).action,
        plain.decide(unknown, description, []).target_vertex)
