"""The shared parts of the baselines: targets, goals on the map, the map memory, the
build contract the ablation registry relies on, and the modules' doctests."""

from __future__ import annotations

import doctest
import inspect
import math
from types import ModuleType

import pytest

from maconav.agents.baselines import coela, common, mapgpt, navgpt
from maconav.agents.baselines.common import Goal, MapMemory, Targets
from maconav.config import RunConfig
from maconav.eval.ablation_rows import get_ablation
from maconav.map import CellStatus, GeoTopoMap
from maconav.types import Action, Direction, Landmark, Pose, SceneDescription

EAST, NORTH, WEST, SOUTH = (0.0, math.pi / 2, math.pi, -math.pi / 2)


def landmark(label: str, color: str, x: float, y: float) -> Landmark:
    return Landmark(label=label, color=color, x=x, y=y, bearing=math.atan2(y, x),
                    distance=math.hypot(x, y), salience=0.1)


def scene(*landmarks: Landmark, theta: float = EAST) -> SceneDescription:
    return SceneDescription(pose=Pose(x=0, y=0, theta=theta), summary="test",
                            landmarks=list(landmarks))


@pytest.mark.parametrize("module", [common, navgpt, mapgpt, coela], ids=lambda m: m.__name__)
def test_doctests(module: ModuleType) -> None:
    assert doctest.testmod(module).failed == 0


# --------------------------------------------------------------------------- targets


def test_targets_advance_in_order_only_when_the_current_one_is_faced() -> None:
    targets = Targets("go to the red ball, then go to the blue key")
    ball, key = landmark("ball", "red", 1, 0), landmark("key", "blue", 1, 0)
    targets.update(scene(key), step=1.0)  # the second target in front: not yet
    assert (targets.index, targets.current.phrase()) == (0, "red ball")
    targets.update(scene(landmark("ball", "red", 2, 0)), step=1.0)  # seen, not adjacent
    assert targets.index == 0
    targets.update(scene(landmark("ball", "red", 0, 1)), step=1.0)  # adjacent, not faced
    assert targets.index == 0
    targets.update(scene(ball), step=1.0)
    assert (targets.done, targets.current.phrase()) == ([0], "blue key")
    targets.update(scene(key), step=1.0)
    assert targets.finished and targets.current is None and targets.done == [0, 1]


def test_a_room_is_not_observable_and_counts_as_passed() -> None:
    targets = Targets("enter the kitchen, then go to the red ball")
    assert [s.landmark.phrase() for s in targets.subtasks] == ["kitchen", "red ball"]
    assert targets.index == 1 and targets.plan.subtasks[1].group == 1


def test_an_instruction_without_targets_fails_at_once() -> None:
    from baseline_helpers import MODULES

    for module in MODULES.values():
        record = module.build(1.0).run_episode(_NoRobot(), "dance a little")
        assert (record.final_phase, record.num_actions) == ("FAILED", 0)
        assert "no navigable clause" in record.reason


class _NoRobot:
    """A robot that must not be used."""

    step_m = 1.0

    def __getattr__(self, name: str) -> object:
        raise AssertionError(f"the robot was asked for {name}")


# --------------------------------------------------------------------------- goals


def corridor() -> GeoTopoMap:
    """Free cells (0, 0) .. (3, 0) and (3, 1); a box at (4, 0)."""
    m = GeoTopoMap(1.0)
    for x, y in [(0, 0), (1, 0), (2, 0), (3, 0), (3, 1)]:
        m.mark(x, y, CellStatus.FREE)
    m.mark(4, 0, CellStatus.OCCUPIED)
    return m


def test_a_goal_is_walked_with_turns_and_faced_at_the_end() -> None:
    m = corridor()
    goal = Goal(m.find_vertex(3, 1), face=0)
    assert goal.next_action(m, Pose(x=0, y=0, theta=NORTH)) is Action.TURN_RIGHT
    assert goal.next_action(m, Pose(x=0, y=0, theta=EAST)) is Action.MOVE_FORWARD
    assert goal.next_action(m, Pose(x=3, y=0, theta=EAST)) is Action.TURN_LEFT
    assert goal.next_action(m, Pose(x=3, y=1, theta=NORTH)) is Action.TURN_RIGHT
    there = Pose(x=3, y=1, theta=EAST)
    assert goal.next_action(m, there) is None and goal.arrived(m, there)


def test_a_goal_without_a_known_way_has_no_action() -> None:
    m = corridor()
    island = m.mark(0, 5, CellStatus.FREE)
    pose = Pose(x=0, y=0, theta=EAST)
    assert Goal(island).next_action(m, pose) is None and not Goal(island).arrived(m, pose)


def test_a_landmark_is_approached_from_its_nearest_open_neighbour_facing_it() -> None:
    memory = MapMemory(1.0)
    memory.map = corridor()
    box = memory.map.find_vertex(4, 0)
    goal = memory.approach(box, memory.distances(Pose(x=0, y=0, theta=EAST)))
    assert goal == Goal(memory.map.find_vertex(3, 0), face=0)


def test_a_blocked_step_walls_in_the_cell_ahead() -> None:
    memory = MapMemory(1.0)
    memory.map = corridor()
    m = memory.map
    memory.block_ahead(Pose(x=2, y=0, theta=EAST))
    ahead = m.find_vertex(3, 0)
    assert m.neighbors(ahead) == [] and m.is_blocked(m.find_vertex(2, 0), ahead)
    assert Goal(m.find_vertex(3, 1)).next_action(m, Pose(x=0, y=0, theta=EAST)) is None


def test_the_memory_maps_a_description_and_forgets_what_is_seen_gone() -> None:
    memory = MapMemory(1.0)
    ball = landmark("ball", "red", 2, 0)
    seen = SceneDescription(pose=Pose(x=0, y=0, theta=EAST), summary="", landmarks=[ball],
                            free_space=[(1, 0), (0, 1)], obstacles=[(2, 0)],
                            traversable={Direction.FRONT: True})
    memory.record(seen, t=0)
    m = memory.map
    assert [(s.label, s.color) for s in m.landmarks()] == [("ball", "red")]
    assert m.status(m.find_vertex(2, 0)) is CellStatus.OCCUPIED
    gone = seen.model_copy(update={"landmarks": [], "obstacles": [], "free_space": [(2, 0)]})
    memory.record(gone, t=1)
    assert m.landmarks() == []


def test_candidates_offer_landmarks_then_one_cell_per_frontier_region() -> None:
    memory = MapMemory(1.0)
    m = memory.map = corridor()
    m.add_landmark(4, 0, "box", "grey", None, t=0)
    pose = Pose(x=0, y=0, theta=EAST)
    found = memory.candidates(pose)
    assert [c.kind for c in found] == ["landmark", "frontier"]
    assert found[0].goal == Goal(m.find_vertex(3, 0), face=0) and found[0].hops == 3
    # every free cell of the corridor borders unknown space: one region, its nearest cell
    # (the robot's own cell is no frontier of its own)
    assert found[1].vertex == m.find_vertex(1, 0) and found[1].hops == 1
    spec = Targets("go to the grey box").current
    assert memory.ranked(found, spec) == found
    other = Targets("go to the red ball").current
    assert memory.ranked(found, other) == [found[1]]


# --------------------------------------------------------------------------- contract


@pytest.mark.parametrize("module", [navgpt, mapgpt, coela], ids=lambda m: m.__name__)
def test_build_has_the_registry_contract(module: ModuleType) -> None:
    parameters = inspect.signature(module.build).parameters
    assert list(parameters) == ["step", "backend", "ledger", "max_reasks", "decoding",
                                "budget"]
    assert [p.default for p in list(parameters.values())[1:]] == [None, None, 2, None, None]
    name = module.__name__.rsplit(".", 1)[1]
    config = RunConfig(suite="chain-3", master={"max_steps_base": 7})
    built = get_ablation(f"{name}-rules").navigator_for(config, 1.0)
    assert type(built).__module__ == module.__name__ and built.brain.asker is None
    assert built.budget.max_steps_base == 7  # the run's budget reaches the baseline
