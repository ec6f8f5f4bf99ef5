"""Rooms from the robot's own map, qualifiers checked on everything seen, the noisy
indoor suites, repeats and the judge's room accuracy."""

from __future__ import annotations

import numpy as np
import pytest

from maconav.agents.executor import MapExecutor
from maconav.agents.planner import RuleBasedPlanner, parse_object
from maconav.agents.qualifiers import Evidence, SeenCells
from maconav.agents.relations import Surroundings
from maconav.agents.rooms import UNKNOWN, doorway_cells, kind_of, segment
from maconav.eval.room_accuracy import label_fits
from maconav.robots.perception import Percept
from maconav.scenes.noise import CONFUSABLE, IndoorNoise
from maconav.types import (
    Action,
    ActionOutcome,
    Landmark,
    MapStats,
    OutcomeStatus,
    Pose,
    SceneDescription,
    StepRecord,
    Subtask,
)

# A kitchen (north) and an office (south) joined by an open doorway; a door from the
# office to a bare store room (east). Letters are objects.
PLAN = [
    "#########",
    "#f.m..s.#",
    "#..b....#",
    "####+####",
    "#d.c..bD.#",
    "#s.d....##",
    "#########",
]
OBJECTS = {"f": ("fridge", "white"), "m": ("microwave", "black"), "s": ("sink", "grey"),
           "b": ("bin", "green"), "d": ("desk", "brown"), "c": ("computer", "black")}
ROW5 = {(1, 5): ("swivel chair", "black")}  # the office's 's' is a swivel chair


def _thing(x: int, y: int, ch: str) -> tuple[str, str | None]:
    return ROW5.get((x, y)) or OBJECTS[ch]


def _description(plan: list[str], pose: Pose) -> SceneDescription:
    landmarks, obstacles, free, passable = [], [], [], []
    for y, row in enumerate(plan):
        for x, ch in enumerate(row):
            if ch == "#":
                obstacles.append((float(x), float(y)))
            elif ch in ".+":
                free.append((float(x), float(y)))
            elif ch in "DG":
                passable.append((float(x), float(y)))
                landmarks.append(_lm("door" if ch == "D" else "glass door", "brown", x, y))
            elif ch == "W":
                obstacles.append((float(x), float(y)))
                landmarks.append(_lm("window", None, x, y))
            else:
                label, colour = _thing(x, y, ch)
                obstacles.append((float(x), float(y)))
                landmarks.append(_lm(label, colour, x, y))
    return SceneDescription(pose=pose, summary="test", landmarks=landmarks,
                            obstacles=obstacles, free_space=free, passable=passable)


def _lm(label: str, colour: str | None, x: float, y: float) -> Landmark:
    return Landmark(label=label, color=colour, x=x, y=y, bearing=0.0, distance=1.0,
                    salience=0.5)


def _step(pose: Pose, observation: SceneDescription) -> StepRecord:
    return StepRecord(
        t=0, pose=pose, subtask=0, action=Action.MOVE_FORWARD, reason="test",
        outcome=ActionOutcome(action=Action.MOVE_FORWARD, status=OutcomeStatus.MOVED,
                              pose=pose),
        observation=observation,
        map=MapStats(vertices=1, edges=0, blocked_edges=0, frontiers=0, landmarks=0))


def _surroundings(plan: list[str]) -> Surroundings:
    seen = SeenCells(1.0)
    return seen.update([_description(plan, Pose(x=2, y=2, theta=0))])


def test_rooms_are_cut_at_doorways_and_doors_and_named_from_their_objects() -> None:
    rooms = segment(_surroundings(PLAN))
    assert rooms.label_at((2, 1)) == "kitchen"
    assert rooms.label_at((5, 4)) == "office"
    assert rooms.label_at((8, 4)) == UNKNOWN  # the store room beyond the door: empty
    assert rooms.segment_at((4, 3)) is None and rooms.openings[(4, 3)] == {
        rooms.room_of[(4, 2)], rooms.room_of[(4, 4)]}
    assert rooms.in_room((1, 1), "the kitchen") is True
    assert rooms.in_room((1, 1), "office") is False
    assert rooms.in_room((1, 1), "the garage") is None


def test_a_two_cell_wide_corridor_is_no_doorway() -> None:
    plan = ["##########", "#........#", "#........#", "##########"]
    assert doorway_cells(_surroundings(plan)) == set()
    two_wide = ["#######", "#.....#", "#.....#", "##..###", "#.....#", "#######"]
    assert doorway_cells(_surroundings(two_wide)) == {(2, 3), (3, 3)}


def test_room_names_read_through_the_kind_table() -> None:
    assert kind_of("the prep room").name == "storage room"  # type: ignore[union-attr]
    assert kind_of("yoga studio").name == "studio"  # type: ignore[union-attr]
    assert kind_of("main office").name == "office"  # type: ignore[union-attr]
    assert kind_of("the lab").name == "laboratory"  # type: ignore[union-attr]
    assert kind_of("the garage") is None
    assert label_fits("office", "lab office", "office")
    assert label_fits("storage room", "prep room", "storage room")
    assert not label_fits(UNKNOWN, "kitchen", "kitchen")


def _subtask(phrase: str, verb: str = "go to") -> Subtask:
    return Subtask(index=0, text=f"{verb} {phrase}", verb=verb, group=0,
                   landmark=parse_object(phrase, verb))


def test_the_verifier_takes_the_bin_in_the_named_room_only() -> None:
    planner = RuleBasedPlanner(evidence=1)
    bin_in_kitchen = _subtask("the green bin in the kitchen")
    at_office_bin = Pose(x=5, y=4, theta=0)  # facing the office's bin at (6, 4)
    seen = _description(PLAN, at_office_bin)
    verdict = planner.verify(bin_in_kitchen, seen, [_step(at_office_bin, seen)])
    assert not verdict.done and "from the front" in verdict.evidence  # the kitchen's, further
    at_kitchen_bin = Pose(x=2, y=2, theta=0)  # facing the kitchen's bin at (3, 2)
    seen = _description(PLAN, at_kitchen_bin)
    assert planner.verify(bin_in_kitchen, seen, [_step(at_kitchen_bin, seen)]).done


def test_places_are_checked_rooms_doorways_and_doors() -> None:
    planner = RuleBasedPlanner(evidence=1)
    kitchen = _subtask("the kitchen", "enter")
    for pose, done in ((Pose(x=5, y=4, theta=0), False), (Pose(x=5, y=2, theta=0), True)):
        seen = _description(PLAN, pose)
        assert planner.verify(kitchen, seen, [_step(pose, seen)]).done is done
    doorway = _subtask("the doorway into the kitchen", "pass through")
    pose = Pose(x=4, y=3, theta=0)
    seen = _description(PLAN, pose)
    assert planner.verify(doorway, seen, [_step(pose, seen)]).done
    door = _subtask("the door into the office", "pass through")
    pose = Pose(x=7, y=4, theta=0)  # in the door between the office and the store room
    seen = _description(PLAN, pose)
    assert planner.verify(door, seen, [_step(pose, seen)]).done
    into_kitchen = _subtask("the door into the kitchen", "pass through")
    assert not planner.verify(into_kitchen, seen, [_step(pose, seen)]).done


def test_the_executor_heads_for_the_bin_in_the_named_room() -> None:
    executor = MapExecutor()
    pose = Pose(x=2, y=2, theta=0)
    executor.reset(pose)
    executor.update_map(pose, _description(PLAN, pose), 0)
    for phrase, target in (("the green bin in the office", (6.0, 4.0)),
                           ("the green bin in the kitchen", (3.0, 2.0))):
        goals = executor.routes(_subtask(phrase), pose).goals
        assert goals
        for vertex, heading in goals:
            x, y = executor.map.position(vertex)
            dx, dy = [(1, 0), (0, 1), (-1, 0), (0, -1)][heading]
            assert (x + dx, y + dy) == target
    room = executor.routes(_subtask("the kitchen", "enter"), pose).goals
    assert room and all(executor.map.position(v)[1] <= 2 for v, _ in room)


def test_a_glass_door_is_the_glass_door_and_a_door_only_when_no_plain_one_may_be() -> None:
    plan = [
        "##########",
        "#f..#..d.#",
        "#m..G..c.#",
        "#s..D..d.#",
        "#...#....#",
        "##########",
    ]
    evidence = Evidence(_surroundings(plan))
    glass, plain = parse_object("the glass door into the office", "go through"), \
        parse_object("the door into the office", "go through")
    assert evidence.place_cells(glass) == ({(4, 2)}, set())
    assert evidence.place_cells(plain) == ({(4, 3)}, set())
    only_glass = Evidence(_surroundings([row.replace("D", "#") for row in plan]))
    assert only_glass.place_cells(plain) == ({(4, 2)}, set())  # the only door there is
    # a doorway beside a door is a doorway: its run ends at the door as at a wall
    beside = Evidence(_surroundings([row.replace("D", "+") for row in plan]))
    doorway = parse_object("the doorway into the office", "go through")
    assert beside.place_cells(doorway) == ({(4, 3)}, set())


def test_a_room_that_will_not_hold_the_target_is_worth_less_to_search() -> None:
    from maconav.agents.rooms import UNLIKELY

    rooms = segment(_surroundings(PLAN))
    kitchen, office, store = (2, 1), (5, 4), (8, 4)
    assert rooms.search_worth(kitchen, "fridge", None) > 0.9  # as likely as the room is a kitchen
    assert rooms.search_worth(kitchen, "desk", None) < 0.5  # desks are not kitchen things
    assert rooms.search_worth(kitchen, "desk", None) >= UNLIKELY
    assert rooms.search_worth(kitchen, "bin", "the office") == UNLIKELY  # named elsewhere
    assert rooms.search_worth(store, "desk", None) == 1.0  # nothing seen there yet
    assert rooms.search_worth((4, 3), "desk", None) == 1.0  # a doorway is in no room
    assert rooms.search_worth(office, None, "the office") == 1.0


def test_an_unreported_state_is_undecided_until_the_detector_shows_it_reports_states() -> None:
    around = _surroundings(PLAN)
    evidence = Evidence(around)
    spec = parse_object("the switched-on black microwave")
    assert evidence.qualifiers(spec, (3, 1), "on") is True
    assert evidence.qualifiers(spec, (3, 1), None) is None
    assert evidence.qualifiers(spec, (3, 1), "off") is False
    around.note_state("door", "open")  # doors' states say nothing of objects'
    assert evidence.qualifiers(spec, (3, 1), None) is None
    around.note_state("fridge", "closed")
    assert evidence.qualifiers(spec, (3, 1), None) is False


def test_indoor_noise_confuses_only_similar_categories_and_logs_every_error() -> None:
    noise = IndoorNoise(confused=1.0)
    rng = np.random.default_rng(0)
    for group in CONFUSABLE:
        for label in group:
            got, kind = noise.apply(Percept(label, "grey"), rng)
            assert kind == "confused" and got.label in group and got.label != label
    assert noise.apply(Percept("window"), rng) == (Percept("window"), None)
    assert noise.apply(Percept("fridge", "white"), rng) == (Percept("fridge", "white"), None)
    assert noise.apply(Percept("door", "brown", "closed"), rng)[1] is None
    glass = IndoorNoise(glass_missed=1.0)
    assert glass.apply(Percept("glass door", "grey", "closed"), rng) == \
        (Percept(None), "glass_missed")
    assert glass.apply(Percept("glass door", "grey", "open"), rng)[1] is None  # a gap anyway

    from maconav.tasks.suites import get_suite

    robot = get_suite("indoor-mixed-noisy").make_robot(3)
    robot.reset()
    for action in (Action.TURN_LEFT, Action.TURN_LEFT, Action.TURN_LEFT):
        robot.observe()
        robot.execute(action)
    kinds = {kind for _, _, kind in robot.judge.noise_events}
    assert kinds and kinds <= {"missed", "hallucinated", "confused", "wrong_colour",
                               "glass_missed"}
    again = get_suite("indoor-mixed-noisy").make_robot(3, repeat=1)
    again.reset()
    for action in (Action.TURN_LEFT, Action.TURN_LEFT, Action.TURN_LEFT):
        again.observe()
        again.execute(action)
    assert again.judge.noise_events != robot.judge.noise_events


@pytest.mark.parametrize("suite", ["indoor-home", "indoor-gym"])
def test_an_episode_reports_room_accuracy(suite: str) -> None:
    from maconav.config import RunConfig
    from maconav.eval.metrics import suite_metrics
    from maconav.eval.runner import run_episode

    result = run_episode(RunConfig(suite=suite), 0)
    assert result.metrics.rooms_counted and result.metrics.rooms_right is not None
    accuracy = suite_metrics([result.metrics]).room_accuracy
    assert accuracy is not None and accuracy >= 0.9


def test_repeats_summarise_per_instruction() -> None:
    from maconav.config import RunConfig
    from maconav.eval.repeats import summarise
    from maconav.eval.runner import run_suite

    config = RunConfig(suite="chain-3", episodes=2)
    runs = [run_suite(config.model_copy(update={"repeat": r})) for r in range(2)]
    summary = summarise("chain-3", runs)
    assert summary.repeats == 2 and len(summary.instructions) == 2
    assert all(row.runs == 2 for row in summary.instructions)
    assert summary.std["SR"] == 0.0  # no noise in chain-3: the repeats agree


def test_each_repeat_samples_the_llm_with_its_own_seed() -> None:
    from maconav.config import LLMConfig, RunConfig
    from maconav.eval.ablation_rows import get_ablation
    from maconav.eval.llm_runtime import llm_runtime
    from maconav.llm.testing import MinimalBackend

    runtime = llm_runtime(LLMConfig(base_url="mirror", schedule="economy", temperature=0.7))
    assert runtime is not None
    backend = MinimalBackend()
    runtime.backends = {role: backend for role in runtime.backends}
    row = get_ablation("full")
    for repeat in (0, 2):
        config = RunConfig(suite="chain-3", episodes=1, repeat=repeat)
        master = row.master_for(config, 1.0, runtime=runtime)
        backend.requests.clear()
        master.planner.decompose("go to the red ball, then the blue key", [])
        seeds = {r.decoding.seed for r in backend.requests}
        temperatures = {r.decoding.temperature for r in backend.requests}
        assert seeds == {repeat} and temperatures == {0.7}
