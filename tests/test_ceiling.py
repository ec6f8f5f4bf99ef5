"""Tests for maconav.tasks.ceiling: the layout-aware searchers succeed through the robot,
never beat the oracle, and the expected-cost order is the best order."""

from __future__ import annotations

import itertools
import random

import pytest

from maconav.tasks.ceiling import (
    ORDERS,
    ExpectedCost,
    FloorPlan,
    NearestRoom,
    SoonestFound,
    layout_search_plan,
)
from maconav.tasks.oracle import shortest_plan
from maconav.tasks.suites import get_suite
from maconav.types import Action, OutcomeStatus


@pytest.mark.parametrize("suite", ["babyai-gotoseq", "chain-3"])
@pytest.mark.parametrize("order", sorted(ORDERS))
def test_layout_searchers_succeed_through_the_robot(suite: str, order: str) -> None:
    for seed in range(8):
        robot = get_suite(suite).make_robot(seed)
        robot.reset()
        env = robot.env
        before = (tuple(int(v) for v in env.agent_pos), int(env.agent_dir), env.step_count)
        plan = layout_search_plan(robot.judge, ORDERS[order])
        assert (tuple(int(v) for v in env.agent_pos), int(env.agent_dir),
                env.step_count) == before  # planning leaves the simulator alone
        assert plan[-1] is Action.STOP and Action.STOP not in plan[:-1]
        assert len(plan) >= len(shortest_plan(robot.judge))
        for action in plan:
            assert robot.execute(action).status is not OutcomeStatus.EPISODE_OVER
        report = robot.judge.report()
        assert report.success, (suite, order, seed)
        robot.close()


def test_a_level_without_rooms_is_refused_by_name() -> None:
    robot = get_suite("indoor-office").make_robot(0)
    robot.reset()
    with pytest.raises(ValueError, match="no room grid"):
        layout_search_plan(robot.judge, NearestRoom())
    robot.close()


def _corridor(doorways: list[int], length: int = 14) -> FloorPlan:
    """A corridor of cells (x, 0); room r opens onto it at (doorways[r], 0)."""
    return FloorPlan(passable={(x, 0) for x in range(length)},
                     rooms=[{(x, 1)} for x in doorways],
                     doorways=[{(x, 0)} for x in doorways])


def _brute_force(plan: FloorPlan, here: tuple[int, int], unseen: frozenset[int]) -> float:
    """min over every order of Σ_k (cells of trip k) · P(target not revealed before k)."""
    best = float("inf")
    for order in itertools.permutations(sorted(unseen)):
        left, at, cost = set(unseen), here, 0.0
        for room in order:
            if room not in left:
                continue
            trip = plan.trip(at, room)
            cost += trip.length * len(left) / len(unseen)
            left -= trip.reveals
            at = trip.doorway
        best = min(best, cost)
    return best


def test_the_expected_cost_order_is_the_best_of_all_orders() -> None:
    rng = random.Random(7)
    departures = 0
    for _ in range(40):
        doorways = rng.sample(range(14), 5)
        plan = _corridor(doorways)
        here = (rng.randrange(14), 0)
        unseen = frozenset(r for r in range(5) if (doorways[r], 0) != here)
        expected = ExpectedCost().expected(plan, here, unseen)
        assert expected == pytest.approx(_brute_force(plan, here, unseen))
        first = ExpectedCost().next_room(plan, here, unseen)
        nearest = NearestRoom().next_room(plan, here, unseen)
        if first != nearest:
            departures += 1
            # going to the nearest room first costs more, in expectation
            trip = plan.trip(here, nearest)
            rest = unseen - trip.reveals
            via_nearest = trip.length + (len(rest) / len(unseen)) * (
                ExpectedCost().expected(plan, trip.doorway, rest) if rest else 0.0)
            assert via_nearest > expected
    assert departures > 0  # the orders differ somewhere, or the test shows nothing


def test_rooms_passed_on_the_way_count_as_revealed() -> None:
    plan = _corridor([2, 4, 6], length=7)
    trip = plan.trip((0, 0), 2)
    assert trip.length == 6 and trip.reveals == frozenset({0, 1, 2})
    # with every room on one line, walking to the far end reveals all three
    assert ExpectedCost().expected(plan, (0, 0), frozenset({0, 1, 2})) == pytest.approx(
        2 + 2 * 2 / 3 + 2 * 1 / 3)


def test_the_soonest_found_order_starts_the_best_order() -> None:
    """Its branch and bound keeps the first room of the order with the highest
    Σ (rooms revealed on trip k) / (slack + cells walked by the end of trip k)."""
    rng = random.Random(11)
    for slack in (3.0, 10.0, 40.0):
        for _ in range(20):
            doorways = rng.sample(range(14), 5)
            plan = _corridor(doorways)
            here = (rng.randrange(14), 0)
            unseen = frozenset(r for r in range(5) if (doorways[r], 0) != here)
            scores: dict[int, float] = {}
            for order in itertools.permutations(sorted(unseen)):
                left, at, walked, score = set(unseen), here, 0, 0.0
                for room in order:
                    if room in left:
                        trip = plan.trip(at, room)
                        walked += trip.length
                        score += len(left & trip.reveals) / (walked + slack)
                        left -= trip.reveals
                        at = trip.doorway
                scores[order[0]] = max(scores.get(order[0], 0.0), score)
            chosen = SoonestFound(slack).next_room(plan, here, unseen)
            assert scores[chosen] == pytest.approx(max(scores.values()))
