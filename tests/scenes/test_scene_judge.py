"""The scene environment, its perception and its judge: objects are faced, regions entered,
in order, Stop after the last; the oracle's plan succeeds through the real environment."""

from __future__ import annotations

import numpy as np
import pytest
from minigrid.core.grid import Grid

from maconav.robots.minigrid import MiniGridRobot
from maconav.scenes.episode import Episode, KeyPointSpec, episode_from_task
from maconav.scenes.format import Scene, Start
from maconav.scenes.generators import SCENARIOS
from maconav.scenes.judge import (
    SceneJudge,
    SceneOracle,
)
from maconav.scenes.layout import SceneMap
from maconav.scenes.load import SceneEnv
from maconav.scenes.objects import CATEGORIES, SceneDoor, SceneThing, Window
from maconav.scenes.suites import scenario_suite
from maconav.tasks.oracle import Oracle, shortest_plan
from maconav.types import Action

F, L, R, S = Action.MOVE_FORWARD, Action.TURN_LEFT, Action.TURN_RIGHT, Action.STOP


def run_oracle(robot: MiniGridRobot) -> tuple[list[Action], bool]:
    robot.reset()
    plan = shortest_plan(robot.judge)
    for action in plan:
        robot.execute(action)
    report = robot.judge.report()
    # the simulator's own verifier (the env's go-to chain) agrees with the judge
    assert report.verifier_completed_at == report.completed_at
    return plan, report.success


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_oracle_plan_succeeds_through_the_environment(scenario: str) -> None:
    suite = scenario_suite(scenario)
    for seed in range(5):
        plan, ok = run_oracle(suite.make_robot(seed))
        assert ok and plan[-1] is S, seed


@pytest.mark.slow
@pytest.mark.parametrize("scenario", SCENARIOS)
def test_oracle_plan_succeeds_200(scenario: str) -> None:
    suite = scenario_suite(scenario)
    failures = [seed for seed in range(200) if not run_oracle(suite.make_robot(seed))[1]]
    assert failures == []


def _episode(scene: Scene, start: tuple[int, int], facing: str,
             refs: list[str]) -> Episode:
    from maconav.scenes.format import Task, TaskTarget
    task = Task(instruction="test", targets=[TaskTarget(ref=r) for r in refs],
                start=Start(at=start, facing=facing))  # type: ignore[arg-type]
    return episode_from_task(scene, task)


def _robot(episode: Episode) -> MiniGridRobot:
    robot = MiniGridRobot(SceneEnv(episode), seed=0, cell_size=episode.scene.cell_size)
    robot.reset()
    return robot


def test_regions_are_entered_objects_are_faced(my_lab: Scene) -> None:
    # start in the corridor under the glass door at (4, 6), facing north
    episode = _episode(my_lab, (4, 7), "north", ["doorway:4,6", "room:lab", "lab-bench-1"])
    robot = _robot(episode)
    judge = robot.judge
    assert isinstance(judge, SceneJudge)
    assert [k.kind for k in judge.key_points] == ["region", "region", "object"]
    robot.execute(F)  # opens the glass door and steps into it: the doorway is reached
    assert judge.progress.reached_at == [1, None, None]
    robot.execute(F)  # into the lab at (4, 5)
    assert judge.progress.reached_at == [1, 2, None]
    robot.execute(F)  # (4, 4): the bench at (4, 3) is in front
    assert judge.progress.reached_at == [1, 2, 3]
    assert not judge.report().success  # no Stop yet
    robot.execute(S)
    assert judge.report().success


def test_facing_a_region_is_not_entering_it(my_lab: Scene) -> None:
    episode = _episode(my_lab, (8, 2), "east", ["doorway:9,2", "swivel-chair-1"])
    robot = _robot(episode)
    robot.execute(L)
    robot.execute(R)  # facing the doorway cell again, still outside it
    assert robot.judge.progress.reached_at == [None, None]
    robot.execute(F)
    assert robot.judge.progress.reached_at[0] == 3


def test_key_points_count_only_in_order(my_lab: Scene) -> None:
    episode = _episode(my_lab, (4, 4), "east", ["sink-1", "lab-bench-1"])
    robot = _robot(episode)
    robot.execute(L)  # facing the first bench (the second key point): not yet
    assert robot.judge.progress.reached_at == [None, None]
    oracle = SceneOracle(robot.judge)
    assert len(oracle.plan((4, 3 + 1, 3), 1)) > 1


def test_scene_oracle_equals_tasks_oracle_without_regions() -> None:
    suite = scenario_suite("lab")
    for seed in range(6):
        robot = suite.make_robot(seed)
        robot.reset()
        judge = robot.judge
        if all(k.kind == "object" for k in judge.key_points):  # type: ignore[attr-defined]
            start = (judge.start_pos[0], judge.start_pos[1], judge.start_dir)
            assert len(SceneOracle(judge).plan(start, 0)) == len(Oracle(judge).plan(start, 0))


def test_the_hand_written_scene_runs(my_lab: Scene) -> None:
    for task in my_lab.tasks:
        episode = episode_from_task(my_lab, task)
        _, ok = run_oracle(MiniGridRobot(SceneEnv(episode), seed=0, cell_size=0.5))
        assert ok


# --------------------------------------------------------------------------- perception


def test_detections_carry_category_colour_and_state(my_lab: Scene) -> None:
    episode = _episode(my_lab, (5, 4), "north", ["scope"])
    robot = _robot(episode)
    views = robot.observe()
    front = views.views[0]
    labels = {(d.label, d.color, d.state) for d in front.detections}
    assert ("microscope", "black", "off") in labels
    assert ("lab bench", "white", None) in labels
    assert ("window", None, None) in labels  # windows are seen through and reported
    back = views.views[2]
    # a glass door is a detector class of its own, and see-through
    assert any(d.label == "glass door" and d.state == "closed" for d in back.detections)
    assert not any(d.label == "door" for d in back.detections)
    # the corridor beyond it: the corridor beyond it is seen as floor
    assert any(f[0] >= 2.0 for f in back.free)


def test_tall_things_block_sight_low_ones_do_not() -> None:
    assert not SceneThing("shelf", "brown").see_behind()
    assert SceneThing("desk", "brown").see_behind()
    assert Window().see_behind() and SceneDoor(glass=True).see_behind()
    assert not SceneDoor(glass=False).see_behind()


def test_every_category_renders_its_own_tile() -> None:
    tiles = {}
    for name in CATEGORIES:
        tile = Grid.render_tile(SceneThing(name, "grey"), tile_size=32)
        tiles[name] = tile
        assert tile.sum() > 0
    names = list(tiles)
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            assert not np.array_equal(tiles[a], tiles[b]), (a, b)
    # colour and state change the picture too
    assert not np.array_equal(Grid.render_tile(SceneThing("tv", "black", state="on")),
                              Grid.render_tile(SceneThing("tv", "black", state="off")))
    assert not np.array_equal(Grid.render_tile(SceneThing("sofa", "red")),
                              Grid.render_tile(SceneThing("sofa", "blue")))


def test_observations_encode_without_minigrid_types() -> None:
    robot = scenario_suite("home").make_robot(4)
    robot.reset()
    obs = robot.env.gen_obs()
    assert obs["image"].dtype == np.uint8 and obs["mission"] == robot.env.mission


def test_make_judge_hook_works_for_a_plain_minigrid_robot(monkeypatch) -> None:
    """What MiniGridRobot.reset will do once it asks ``env.make_judge`` (the hook)."""
    env = SceneEnv(lambda seed: scenario_suite("gym").make_env().source(seed))
    robot = MiniGridRobot(env, seed=2, cell_size=0.5)
    robot.reset()
    base = robot.judge  # without the hook: the plain judge over the go-to chain
    assert [k.phrase for k in base.key_points] == [k.phrase for k in env.episode.key_points]
    judge = env.make_judge(0.5, True)
    assert isinstance(judge, SceneJudge) and judge.make_oracle().plan(
        (judge.start_pos[0], judge.start_pos[1], judge.start_dir), 0)[-1] is S


def test_key_point_cells_are_metres(my_lab: Scene) -> None:
    episode = _episode(my_lab, (4, 7), "north", ["scope"])
    robot = _robot(episode)
    assert robot.judge.key_points[0].cells == [(2.5, 1.5)]
    assert robot.judge.report().cell_size == 0.5
    assert SceneMap(my_lab).objects["scope"].cells() == [(5, 3)]


def test_key_point_spec_round_trips() -> None:
    spec = KeyPointSpec(ref="room:lab", kind="region", phrase="the lab", cells=[(1, 1)])
    assert KeyPointSpec.model_validate_json(spec.model_dump_json()) == spec
