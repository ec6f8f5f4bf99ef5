"""Tests for maconav.agents.observer.SemanticObserver.

Hand-made Views check the frame conversion, traversability, salience and the
target; a real MiniGridRobot view checks the conversion end to end against the
simulator's grid.
"""

from __future__ import annotations

import math
from typing import Any

import pytest

from maconav.agents.observer import SemanticObserver
from maconav.agents.protocols import Observer
from maconav.tasks.suites import get_suite
from maconav.types import (
    Action,
    Detection,
    Direction,
    LandmarkSpec,
    Pose,
    SceneDescription,
    Subtask,
    View,
    Views,
)

HEADINGS = {Direction.FRONT: 0.0, Direction.RIGHT: -math.pi / 2, Direction.BACK: math.pi,
            Direction.LEFT: math.pi / 2}


def _subtask(label: str | None, color: str | None, location: str | None = None) -> Subtask:
    return Subtask(index=0, text="go to it", group=0,
                   landmark=LandmarkSpec(label=label, color=color, location=location))


def _view(direction: Direction, pose: Pose, detections: list[Detection] | None = None,
          free: list[tuple[float, float]] | None = None) -> View:
    yaw = pose.theta + HEADINGS[direction]
    return View(direction=direction, yaw=math.atan2(math.sin(yaw), math.cos(yaw)),
                detections=detections or [], free=free or [])


def _det(label: str, color: str | None = None, forward: float = 1.0, left: float = 0.0,
         state: str | None = None) -> Detection:
    return Detection(label=label, color=color, state=state, forward=forward, left=left)


def _describe(pose: Pose, views: list[View],
              subtask: Subtask | None = None) -> SceneDescription:
    return SemanticObserver().describe(Views(pose=pose, views=views), subtask)


def test_semantic_observer_satisfies_the_protocol() -> None:
    assert isinstance(SemanticObserver(), Observer)


# --------------------------------------------------------------------------- odometry


def test_a_detection_in_the_left_view_lands_to_the_robots_left() -> None:
    pose = Pose(x=1, y=1, theta=0)
    d = _describe(pose, [_view(Direction.LEFT, pose, [_det("ball", "red", forward=2)])])
    (lm,) = d.landmarks
    assert (lm.x, lm.y) == pytest.approx((1, 3))
    assert lm.distance == pytest.approx(2)
    assert lm.bearing == pytest.approx(math.pi / 2)


@pytest.mark.parametrize(
    ("yaw", "expected"),
    [(0.0, (2, 1)), (math.pi / 2, (-1, 2)), (math.pi, (-2, -1)), (-math.pi / 2, (1, -2))],
)
def test_odometry_transform_for_each_camera_yaw(yaw: float, expected: tuple[int, int]) -> None:
    pose = Pose(x=0, y=0, theta=0)
    view = View(direction=Direction.FRONT, yaw=yaw,
                detections=[_det("key", "blue", forward=2, left=1)], free=[(1.0, 0.0)])
    d = _describe(pose, [view])
    assert (d.landmarks[0].x, d.landmarks[0].y) == pytest.approx(expected)
    fx, fy = round(math.cos(yaw)), round(math.sin(yaw))
    assert d.free_space == [(fx, fy)]
    assert d.landmarks[0].bearing == pytest.approx(math.atan2(expected[1], expected[0]))


@pytest.mark.parametrize("theta", [0.0, math.pi / 2, math.pi, -math.pi / 2])
def test_the_four_views_of_a_turned_robot(theta: float) -> None:
    # one ball 3 m along each view of a robot at (2, -1): the balls end up on the axes
    # through the robot, in the directions of the view yaws
    pose = Pose(x=2, y=-1, theta=theta)
    colours = {Direction.FRONT: "red", Direction.RIGHT: "green", Direction.BACK: "blue",
               Direction.LEFT: "grey"}
    views = [_view(d, pose, [_det("ball", colours[d], forward=3)]) for d in Direction]
    by_colour = {lm.color: lm for lm in _describe(pose, views).landmarks}
    for direction, colour in colours.items():
        yaw = theta + HEADINGS[direction]
        lm = by_colour[colour]
        assert (lm.x, lm.y) == pytest.approx((2 + 3 * math.cos(yaw), -1 + 3 * math.sin(yaw)),
                                             abs=1e-6)
        relative = math.atan2(math.sin(HEADINGS[direction]), math.cos(HEADINGS[direction]))
        assert abs(math.remainder(lm.bearing - relative, 2 * math.pi)) < 1e-6
        assert lm.distance == pytest.approx(3)


# --------------------------------------------------------------------------- traversability


def test_traversability_per_direction_from_free_points_and_doors() -> None:
    pose = Pose(x=0, y=0, theta=math.pi / 2)  # facing +y
    views = [
        _view(Direction.FRONT, pose, free=[(1.0, 0.0), (2.0, 0.0)]),
        _view(Direction.RIGHT, pose, [_det("door", "red", state="closed")]),
        _view(Direction.BACK, pose, [_det("door", "blue", state="locked")]),
        _view(Direction.LEFT, pose, [_det("wall", "grey")], free=[(2.0, 0.0)]),
    ]
    d = _describe(pose, views)
    assert d.traversable == {Direction.FRONT: True, Direction.RIGHT: True,
                             Direction.BACK: False, Direction.LEFT: False}


def test_nothing_seen_means_nothing_traversable() -> None:
    pose = Pose(x=0, y=0, theta=0)
    d = _describe(pose, [_view(Direction.FRONT, pose, free=[(2.0, 0.0), (1.0, 1.0)])])
    assert not any(d.traversable.values())
    assert set(d.traversable) == set(Direction)


def test_walls_are_obstacles_not_landmarks() -> None:
    pose = Pose(x=0, y=0, theta=0)
    views = [_view(Direction.FRONT, pose, [_det("wall", "grey", forward=1),
                                           _det("ball", "red", forward=2, left=1)])]
    d = _describe(pose, views)
    assert (1.0, 0.0) in d.obstacles
    assert [lm.label for lm in d.landmarks] == ["ball"]
    assert (2.0, 1.0) in d.obstacles  # objects block the cell they stand on


def test_door_states() -> None:
    pose = Pose(x=0, y=0, theta=0)
    views = [_view(Direction.FRONT, pose, [
        _det("door", "red", forward=1, state="open"),
        _det("door", "green", forward=2, state="closed"),
        _det("door", "blue", forward=3, state="locked"),
    ])]
    d = _describe(pose, views)
    assert (1.0, 0.0) in d.free_space and (1.0, 0.0) not in d.obstacles
    assert d.passable == [(2.0, 0.0)] and (2.0, 0.0) not in d.obstacles
    assert (2.0, 0.0) not in d.free_space
    assert d.obstacles == [(3.0, 0.0)]
    # all three are landmarks, with their state
    assert {(lm.color, lm.state) for lm in d.landmarks} == {
        ("red", "open"), ("green", "closed"), ("blue", "locked")}


# --------------------------------------------------------------------------- salience, target


def test_salience_ranking() -> None:
    pose = Pose(x=0, y=0, theta=0)
    # the background object is nearest, the full match farthest
    views = [_view(Direction.FRONT, pose, [
        _det("box", "green", forward=1),
        _det("key", "red", forward=2),
        _det("ball", "blue", forward=3),
        _det("ball", "red", forward=4),
    ])]
    d = _describe(pose, views, _subtask("ball", "red"))
    assert [lm.phrase() for lm in d.landmarks] == ["red ball", "blue ball", "red key",
                                                   "green box"]
    saliences = [lm.salience for lm in d.landmarks]
    assert saliences == sorted(saliences, reverse=True)
    assert len(set(saliences)) == 4
    assert d.target is not None and d.target.phrase() == "red ball"


def test_without_a_subtask_there_is_no_target_and_doors_rank_first() -> None:
    pose = Pose(x=0, y=0, theta=0)
    views = [_view(Direction.FRONT, pose, [_det("ball", "red", forward=1),
                                           _det("door", "red", forward=3, state="closed")])]
    d = _describe(pose, views, None)
    assert d.target is None
    assert [lm.label for lm in d.landmarks] == ["door", "ball"]


def test_target_is_the_nearest_full_match() -> None:
    pose = Pose(x=0, y=0, theta=0)
    views = [
        _view(Direction.FRONT, pose, [_det("ball", "red", forward=3), _det("ball", "blue", 1)]),
        _view(Direction.BACK, pose, [_det("ball", "red", forward=2)]),
    ]
    d = _describe(pose, views, _subtask("ball", "red"))
    assert d.target is not None
    assert (d.target.x, d.target.y) == pytest.approx((-2, 0))
    assert d.target.distance == pytest.approx(2)
    assert abs(d.target.bearing) == pytest.approx(math.pi)
    assert "red ball 2.0 m" in d.to_text()


def test_no_full_match_no_target() -> None:
    pose = Pose(x=0, y=0, theta=0)
    views = [_view(Direction.FRONT, pose, [_det("ball", "blue", 1), _det("key", "red", 2)])]
    d = _describe(pose, views, _subtask("ball", "red"))
    assert d.target is None
    assert "no red ball in view" in d.summary


def test_any_object_of_a_colour_is_a_full_match() -> None:
    pose = Pose(x=0, y=0, theta=0)
    views = [_view(Direction.FRONT, pose, [_det("ball", "blue", 1), _det("key", "grey", 2)])]
    d = _describe(pose, views, _subtask(None, "grey"))
    assert d.target is not None and d.target.phrase() == "grey key"


def test_the_target_respects_the_location_of_the_spec() -> None:
    pose = Pose(x=0, y=0, theta=0)  # the start pose: left is +y, right is −y
    views = [_view(Direction.RIGHT, pose, [_det("ball", "red", forward=1)]),
             _view(Direction.LEFT, pose, [_det("ball", "red", forward=3)])]
    d = _describe(pose, views, _subtask("ball", "red", location="left"))
    assert d.target is not None
    assert d.target.y > 0


def test_relations_name_the_targets_neighbours() -> None:
    pose = Pose(x=0, y=0, theta=0)
    views = [_view(Direction.FRONT, pose, [_det("ball", "red", forward=3),
                                           _det("box", "green", forward=4),
                                           _det("key", "blue", forward=6)])]
    d = _describe(pose, views, _subtask("ball", "red"))
    assert d.relations == ["red ball is next to the green box"]


# --------------------------------------------------------------------------- a real robot


def _grid_cell(judge: Any, x: float, y: float) -> tuple[int, int]:
    """Odometry (x forward at the start, y to the start's left) → MiniGrid cell (y down)."""
    dx, dy = [(1, 0), (0, 1), (-1, 0), (0, -1)][judge.start_dir]
    left = (dy, -dx)  # in a y-down grid, the left of heading (dx, dy)
    sx, sy = judge.start_pos
    i, j = round(x / judge.cell_size), round(y / judge.cell_size)
    return sx + i * dx + j * left[0], sy + i * dy + j * left[1]


@pytest.mark.parametrize("seed", [0, 1, 3, 10])  # start headings N, W, E and S
def test_a_real_minigrid_view_maps_back_onto_the_grid(seed: int) -> None:
    robot = get_suite("chain-3").make_robot(seed)
    robot.reset()
    observer = SemanticObserver(step=robot.step_m)
    actions = [Action.TURN_LEFT, Action.MOVE_FORWARD, Action.MOVE_FORWARD, Action.TURN_RIGHT,
               Action.MOVE_FORWARD]
    checked = 0
    for action in [None, *actions]:
        if action is not None:
            robot.execute(action)
        d = observer.describe(robot.observe(), None)
        assert d.pose == robot.pose()
        assert d.landmarks or d.obstacles
        for lm in d.landmarks:
            obj = robot.env.grid.get(*_grid_cell(robot.judge, lm.x, lm.y))
            assert obj is not None, lm
            assert (obj.type, obj.color) == (lm.label, lm.color), lm
            checked += 1
        for x, y in d.obstacles:
            obj = robot.env.grid.get(*_grid_cell(robot.judge, x, y))
            assert obj is not None and not (obj.type == "door" and not obj.is_locked)
        for x, y in d.free_space:
            obj = robot.env.grid.get(*_grid_cell(robot.judge, x, y))
            assert obj is None or (obj.type == "door" and obj.is_open)
        for direction, ok in d.traversable.items():
            heading = (int(robot.env.agent_dir) + direction.index) % 4
            vx, vy = [(1, 0), (0, 1), (-1, 0), (0, -1)][heading]
            obj = robot.env.grid.get(int(robot.env.agent_pos[0]) + vx,
                                     int(robot.env.agent_pos[1]) + vy)
            assert ok == (obj is None or obj.type == "door"), direction
        # the robot itself is where the pose says
        here = tuple(int(v) for v in robot.env.agent_pos)
        assert _grid_cell(robot.judge, d.pose.x, d.pose.y) == here
    assert checked > 0
    robot.close()
