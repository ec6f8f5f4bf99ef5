"""The rule-based planner, executor and verifier on the indoor scenes' free English:
phrases with categories of several words, attributes and relations, places as waypoints,
and relation checks against what was seen."""

from __future__ import annotations

import math

import pytest

from maconav.agents.executor import MapExecutor
from maconav.agents.planner import RuleBasedPlanner, parse_object
from maconav.agents.relations import Surroundings, relation_holds
from maconav.phrases import parse_object_phrase
from maconav.scenes.generators import generate_episode
from maconav.types import (
    Action,
    ActionOutcome,
    AnchorSpec,
    Landmark,
    LandmarkSpec,
    MapStats,
    OutcomeStatus,
    Pose,
    SceneDescription,
    StepRecord,
    Subtask,
)


def _key(spec: LandmarkSpec) -> tuple:
    return (spec.label, spec.color, spec.state, spec.relation, spec.room,
            tuple((a.label, a.color) for a in spec.anchors))


@pytest.mark.parametrize("scenario", ["office", "lab", "home", "gym"])
def test_every_generated_instruction_is_read_key_point_by_key_point(scenario: str) -> None:
    planner = RuleBasedPlanner()
    for seed in range(40):
        episode = generate_episode(scenario, seed)
        plan = planner.decompose(episode.instruction, [])
        assert len(plan.subtasks) == len(episode.key_points), episode.instruction
        assert [s.group for s in plan.subtasks] == list(range(len(plan.subtasks)))
        rooms = [r.name for r in episode.scene.rooms]
        for subtask, key_point in zip(plan.subtasks, episode.key_points, strict=True):
            spec = subtask.landmark
            if key_point.kind == "region":
                assert spec.place is not None, (key_point.phrase, spec)
                continue
            ref = parse_object_phrase(key_point.phrase, rooms)
            assert spec.place is None
            assert _key(spec) == (ref.category, ref.color, ref.state, ref.relation, ref.room,
                                  tuple((a.category, a.color) for a in ref.anchors))


@pytest.mark.parametrize(
    ("text", "verbs", "phrases"),
    [
        ("Head over to the gray refrigerator, then make your way to the kitchen, and "
         "finally stop in front of the running treadmill against the wall.",
         ["go to", "go to", "go to"],
         ["grey fridge", "kitchen", "running treadmill against the wall"]),
        ("Start by stepping into the lab. Second, locate the microscope between the two lab "
         "benches. Your last stop is the bin next to the white sink.",
         ["enter", "find", "go to"],
         ["lab", "microscope between the two lab benches", "bin next to the white sink"]),
        ("Walk through the door into the office; once you are there, approach the black "
         "swivel chair near the window in the corner of the office",
         ["pass through", "go to"],
         ["door into the office", "black swivel chair in the corner of the office"]),
    ],
)
def test_free_english_by_hand(text: str, verbs: list[str], phrases: list[str]) -> None:
    plan = RuleBasedPlanner().decompose(text, [])
    assert [s.verb for s in plan.subtasks] == verbs
    assert [s.landmark.phrase() for s in plan.subtasks] == phrases


def test_babyai_phrases_are_read_as_before() -> None:
    spec = parse_object("a red ball on your left")
    assert (spec.label, spec.color, spec.location, spec.definite) == ("ball", "red", "left", False)
    assert parse_object("the door", "go to").place is None
    assert parse_object("the glass door of the meeting room", "go to").place == "glass door"


# --------------------------------------------------------------------------- relations


def _surroundings(things: dict, walls: set, known: set) -> Surroundings:
    s = Surroundings(step=1.0)
    s.things.update(things)
    s.walls |= walls
    s.known |= known
    return s


def _ring(cells: set) -> set:
    return {(x + dx, y + dy) for x, y in cells for dx in (-1, 0, 1) for dy in (-1, 0, 1)}


def test_relations_true_false_and_unknown() -> None:
    desk = {(0, 0): ("desk", "brown"), (1, 0): ("desk", "brown")}
    seen = _ring(set(desk))
    walled = _surroundings(desk, {(0, -1), (1, -1), (-1, 0)}, seen)
    open_floor = _surroundings(desk, set(), seen)
    unseen = _surroundings(desk, set(), set())
    wall = LandmarkSpec(label="desk", relation="against_wall")
    corner = LandmarkSpec(label="desk", relation="in_corner")
    assert relation_holds(wall, walled, (1, 0)) is True  # any cell of the footprint
    assert relation_holds(corner, walled, (0, 0)) is True
    assert relation_holds(wall, open_floor, (0, 0)) is False
    assert relation_holds(corner, open_floor, (0, 0)) is False
    assert relation_holds(wall, unseen, (0, 0)) is None
    assert relation_holds(LandmarkSpec(label="desk"), unseen, (0, 0)) is True


def test_next_to_and_between_anchors() -> None:
    things = {(0, 0): ("computer", "grey"), (-1, 0): ("desk", "white"),
              (1, 0): ("desk", "brown"), (0, 1): ("swivel chair", "black")}
    s = _surroundings(things, set(), _ring({(0, 0)}))
    two_desks = LandmarkSpec(label="computer", relation="between",
                             anchors=[AnchorSpec(label="desk"), AnchorSpec(label="desk")])
    desk_and_chair = LandmarkSpec(label="computer", relation="between",
                                  anchors=[AnchorSpec(label="desk"),
                                           AnchorSpec(label="swivel chair")])
    assert relation_holds(two_desks, s, (0, 0)) is True
    assert relation_holds(desk_and_chair, s, (0, 0)) is False  # not on opposite sides
    beside = LandmarkSpec(label="computer", relation="next_to",
                          anchors=[AnchorSpec(label="swivel chair", color="black")])
    assert relation_holds(beside, s, (0, 0)) is True
    beside.anchors = [AnchorSpec(label="swivel chair", color="red")]
    assert relation_holds(beside, s, (0, 0)) is False


def test_opposite_is_the_first_thing_across_open_floor() -> None:
    floor = {(x, y) for x in range(-1, 6) for y in range(-1, 2)}
    walls = _ring(floor) - floor
    things = {(0, 0): ("sofa", "grey"), (4, 0): ("tv", "black"), (0, 1): ("bin", "green")}
    s = _surroundings(things, walls, floor)
    spec = LandmarkSpec(label="sofa", relation="opposite", anchors=[AnchorSpec(label="tv")])
    assert relation_holds(spec, s, (0, 0)) is True
    spec.anchors = [AnchorSpec(label="bin")]  # adjacent is "next to", not "opposite"
    assert relation_holds(spec, s, (0, 0)) is False
    blocked = _surroundings({**things, (2, 0): ("chair", "red")}, walls, floor)
    spec.anchors = [AnchorSpec(label="tv")]
    assert relation_holds(spec, blocked, (0, 0)) is False  # the chair is in between
    half_seen = _surroundings(things, set(), {(1, 0), (-1, 0), (0, -1)})
    assert relation_holds(spec, half_seen, (0, 0)) is None


def test_a_piece_of_furniture_is_never_its_own_anchor() -> None:
    # two-cell desks: brown at x=2..3, grey at x=0..1
    things = {(0, 0): ("desk", "grey"), (1, 0): ("desk", "grey"),
              (2, 0): ("desk", "brown"), (3, 0): ("desk", "brown")}
    s = _surroundings(things, set(), _ring(set(things)))
    s.step = 0.5  # a desk (1 m long) is two cells
    beside_brown = LandmarkSpec(label="desk", relation="next_to",
                                anchors=[AnchorSpec(label="desk", color="brown")])
    assert relation_holds(beside_brown, s, (1, 0)) is True
    assert relation_holds(beside_brown, s, (3, 0)) is False  # only itself is brown


# --------------------------------------------------------------------------- agents


def _lm(label: str, color: str | None, x: float, y: float, pose: Pose) -> Landmark:
    dx, dy = x - pose.x, y - pose.y
    return Landmark(label=label, color=color, x=x, y=y, distance=math.hypot(dx, dy),
                    bearing=math.atan2(dy, dx) - pose.theta, salience=1.0)


def _two_chairs(pose: Pose) -> SceneDescription:
    """A chair at (3, 2) by a window at (3, 3), a chair at (3, -2) in the open."""
    free = [(x, y) for x in range(0, 5) for y in range(-3, 3) if (x, y) not in
            {(3, 2), (3, -2)}]
    return SceneDescription(
        pose=pose, summary="two chairs",
        landmarks=[_lm("chair", "black", 3, 2, pose), _lm("chair", "black", 3, -2, pose),
                   _lm("window", None, 3, 3, pose)],
        obstacles=[(3.0, 2.0), (3.0, -2.0), (3.0, 3.0)],
        free_space=[(float(x), float(y)) for x, y in free])


def _by_window() -> Subtask:
    return Subtask(index=0, text="go to the black chair by the window", group=0,
                   landmark=LandmarkSpec(label="chair", color="black", relation="by_window"))


def test_the_executor_heads_only_for_the_chair_whose_surroundings_fit() -> None:
    executor = MapExecutor()
    pose = Pose(x=0, y=0, theta=0)
    executor.reset(pose)
    executor.update_map(pose, _two_chairs(pose), 0)
    goals = executor.routes(_by_window(), pose).goals
    faced = {(v, h) for v, h in goals}
    assert faced
    for vertex, heading in faced:
        x, y = executor.map.position(vertex)
        dx, dy = [(1, 0), (0, 1), (-1, 0), (0, -1)][heading]
        assert (x + dx, y + dy) == (3.0, 2.0)


def _step(after: Pose, observation: SceneDescription) -> StepRecord:
    return StepRecord(
        t=0, pose=after, subtask=0, action=Action.MOVE_FORWARD, reason="test",
        outcome=ActionOutcome(action=Action.MOVE_FORWARD, status=OutcomeStatus.MOVED,
                              pose=after),
        observation=observation,
        map=MapStats(vertices=1, edges=0, blocked_edges=0, frontiers=0, landmarks=0))


def test_the_verifier_rejects_the_chair_the_relation_does_not_fit() -> None:
    planner = RuleBasedPlanner(evidence=1)
    wrong = Pose(x=2, y=-2, theta=0)  # facing the chair in the open
    verdict = planner.verify(_by_window(), _two_chairs(wrong), [_step(wrong, _two_chairs(wrong))])
    assert not verdict.done
    right = Pose(x=2, y=2, theta=0)
    verdict = planner.verify(_by_window(), _two_chairs(right), [_step(right, _two_chairs(right))])
    assert verdict.done, verdict.evidence


def test_places_a_door_into_a_room_not_seen_yet_is_not_passed() -> None:
    """A door is the door into the office once the office beyond it is told apart; a
    room the robot has seen nothing of is not entered yet (tests/test_rooms.py has the
    rooms that are)."""
    planner = RuleBasedPlanner(evidence=1)
    door = Subtask(index=0, text="pass through the door into the office", group=0,
                   verb="pass through", landmark=parse_object("the door into the office",
                                                             "pass through"))
    before = Pose(x=0, y=0, theta=0)
    seen = SceneDescription(pose=before, summary="a door ahead",
                            landmarks=[_lm("door", "brown", 1, 0, before)],
                            passable=[(1.0, 0.0)])
    inside = Pose(x=1, y=0, theta=0)
    assert not planner.verify(door, seen, [_step(before, seen)]).done
    assert not planner.verify(door, seen, [_step(inside, seen)]).done
    room = Subtask(index=1, text="enter the kitchen", group=1, verb="enter",
                   landmark=parse_object("the kitchen", "enter"))
    assert not planner.verify(room, seen, [_step(before, seen)]).done
    garage = Subtask(index=1, text="enter the garage", group=1, verb="enter",
                     landmark=parse_object("the garage", "enter"))
    verdict = planner.verify(garage, seen, [_step(before, seen)])
    assert verdict.done and "not observable" in verdict.evidence
