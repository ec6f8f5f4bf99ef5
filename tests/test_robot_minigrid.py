"""Tests for maconav.robots.minigrid: odometry frame, views, door rule, judge."""

from __future__ import annotations

import math
import random
import subprocess
import sys

import pytest
from minigrid.core.world_object import Door

from maconav.robots.base import Robot, RobotError
from maconav.robots.minigrid import MiniGridRobot
from maconav.tasks.oracle import shortest_plan
from maconav.tasks.suites import get_suite
from maconav.types import Action, Direction, OutcomeStatus, Pose

DIR_VEC = [(1, 0), (0, 1), (-1, 0), (0, -1)]  # MiniGrid: 0=E, 1=S, 2=W, 3=N, grid y down
MOVES = [Action.MOVE_FORWARD, Action.TURN_LEFT, Action.TURN_RIGHT]


def wrap(angle: float) -> float:
    return math.atan2(math.sin(angle), math.cos(angle))


def same_angle(a: float, b: float) -> bool:
    return abs(wrap(a - b)) < 1e-9


def expected_pose(robot: MiniGridRobot, start_pos: tuple[int, int], start_dir: int) -> Pose:
    """The odometry pose from the simulator state, computed independently of the adapter:
    x along the start heading, y along its left (start heading turned left = dir − 1)."""
    fwd, left = DIR_VEC[start_dir], DIR_VEC[(start_dir - 1) % 4]
    dx = int(robot.env.agent_pos[0]) - start_pos[0]
    dy = int(robot.env.agent_pos[1]) - start_pos[1]
    x = dx * fwd[0] + dy * fwd[1]
    y = dx * left[0] + dy * left[1]
    left_turns = (start_dir - int(robot.env.agent_dir)) % 4
    return Pose(x=x * robot.step_m, y=y * robot.step_m, theta=left_turns * math.pi / 2)


def assert_pose(actual: Pose, expected: Pose) -> None:
    assert actual.x == pytest.approx(expected.x, abs=1e-9)
    assert actual.y == pytest.approx(expected.y, abs=1e-9)
    assert same_angle(actual.theta, expected.theta), (actual, expected)


def seeds_by_start_dir(suite: str = "chain-3") -> dict[int, int]:
    """One seed of ``suite`` per MiniGrid start direction 0..3."""
    found: dict[int, int] = {}
    s = get_suite(suite)
    for seed in range(200):
        robot = s.make_robot(seed)
        robot.reset()
        found.setdefault(int(robot.env.agent_dir), seed)
        if len(found) == 4:
            return found
    raise AssertionError(f"no seeds of {suite} cover all start directions: {found}")


@pytest.fixture(scope="module")
def dir_seeds() -> dict[int, int]:
    return seeds_by_start_dir()


# --------------------------------------------------------------------------- import, protocol


@pytest.mark.parametrize("module", ["maconav.robots.minigrid", "maconav.tasks.judge",
                                    "maconav.tasks.oracle", "maconav.tasks.levels"])
def test_modules_import_first_in_a_fresh_interpreter(module) -> None:
    """Regression: robots.minigrid ↔ tasks used to be a circular import when imported first."""
    done = subprocess.run([sys.executable, "-c", f"import {module}"],
                          capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 0, (done.stderr.strip().splitlines() or [""])[-1]


def test_robot_satisfies_the_protocol_and_needs_reset(hand_level) -> None:
    robot = MiniGridRobot(hand_level(), seed=0)
    assert isinstance(robot, Robot)
    assert robot.step_m == 1.0
    with pytest.raises(RobotError):
        robot.pose()
    with pytest.raises(RobotError):
        robot.execute(Action.TURN_LEFT)
    with robot as same:
        assert same is robot
        assert robot.reset() == Pose(x=0, y=0, theta=0)


# --------------------------------------------------------------------------- odometry frame


def test_start_pose_is_origin_for_every_start_direction(dir_seeds) -> None:
    assert sorted(dir_seeds) == [0, 1, 2, 3]
    for seed in dir_seeds.values():
        robot = get_suite("chain-3").make_robot(seed)
        pose = robot.reset()
        assert (pose.x, pose.y, pose.theta) == (0.0, 0.0, 0.0)
        assert robot.pose() == pose
        assert not math.copysign(1, pose.x) < 0 and not math.copysign(1, pose.y) < 0


@pytest.mark.parametrize("start_dir", [0, 1, 2, 3])
def test_turn_left_is_plus_half_pi_and_right_then_forward_is_minus_y(hand_level, start_dir):
    # an empty 7×7 room, the agent in the middle: every neighbour is free
    robot = MiniGridRobot(hand_level(agent=(3, 3, start_dir), objects=(("ball", "red", 1, 1),)),
                          seed=0)
    robot.reset()
    out = robot.execute(Action.TURN_LEFT)
    assert out.status is OutcomeStatus.TURNED
    assert same_angle(out.pose.theta, math.pi / 2) and (out.pose.x, out.pose.y) == (0, 0)
    assert int(robot.env.agent_dir) == (start_dir - 1) % 4
    robot.execute(Action.TURN_RIGHT)
    out = robot.execute(Action.TURN_RIGHT)
    assert same_angle(out.pose.theta, -math.pi / 2)
    out = robot.execute(Action.MOVE_FORWARD)
    assert out.status is OutcomeStatus.MOVED
    assert (out.pose.x, out.pose.y) == pytest.approx((0.0, -1.0), abs=1e-12)
    assert same_angle(out.pose.theta, -math.pi / 2)
    rx, ry = DIR_VEC[(start_dir + 1) % 4]
    assert tuple(int(v) for v in robot.env.agent_pos) == (3 + rx, 3 + ry)
    out = robot.execute(Action.TURN_LEFT)
    out = robot.execute(Action.MOVE_FORWARD)
    assert (out.pose.x, out.pose.y) == pytest.approx((1.0, -1.0), abs=1e-12)
    assert same_angle(out.pose.theta, 0.0)


def test_right_then_forward_on_real_seeds(dir_seeds) -> None:
    """(0, −1) after TurnRight + MoveForward on suite seeds, whenever the right cell is free."""
    checked = 0
    suite = get_suite("chain-3")
    for seed in range(60):
        robot = suite.make_robot(seed)
        robot.reset()
        env = robot.env
        rx, ry = DIR_VEC[(int(env.agent_dir) + 1) % 4]
        right = (int(env.agent_pos[0]) + rx, int(env.agent_pos[1]) + ry)
        if env.grid.get(*right) is not None:
            continue
        robot.execute(Action.TURN_RIGHT)
        out = robot.execute(Action.MOVE_FORWARD)
        assert out.status is OutcomeStatus.MOVED
        assert (out.pose.x, out.pose.y) == pytest.approx((0.0, -1.0), abs=1e-12)
        assert tuple(int(v) for v in env.agent_pos) == right
        checked += 1
    assert checked >= 10


@pytest.mark.parametrize("start_dir", [0, 1, 2, 3])
def test_pose_tracks_the_simulator_along_random_walks(dir_seeds, start_dir) -> None:
    rng = random.Random(start_dir)
    robot = get_suite("chain-3").make_robot(dir_seeds[start_dir])
    robot.reset()
    start = (int(robot.env.agent_pos[0]), int(robot.env.agent_pos[1]))
    assert int(robot.env.agent_dir) == start_dir
    moved = 0
    for _ in range(150):
        before = robot.pose()
        cell = tuple(int(v) for v in robot.env.agent_pos)
        action = rng.choices(MOVES, weights=[3, 1, 1])[0]
        out = robot.execute(action)
        assert out.pose == robot.pose()
        assert_pose(out.pose, expected_pose(robot, start, start_dir))
        now = tuple(int(v) for v in robot.env.agent_pos)
        if action is Action.MOVE_FORWARD:
            assert out.status is (OutcomeStatus.MOVED if now != cell else OutcomeStatus.BLOCKED)
            if out.status is OutcomeStatus.MOVED:
                moved += 1
                assert out.pose.x == pytest.approx(before.x + math.cos(before.theta), abs=1e-9)
                assert out.pose.y == pytest.approx(before.y + math.sin(before.theta), abs=1e-9)
            else:
                assert out.pose == before
        else:
            assert out.status is OutcomeStatus.TURNED and now == cell
            turn = math.pi / 2 if action is Action.TURN_LEFT else -math.pi / 2
            assert same_angle(out.pose.theta, before.theta + turn)
    assert moved >= 20


def test_cell_size_scales_the_odometry(hand_level) -> None:
    robot = MiniGridRobot(hand_level(agent=(3, 3, 1)), seed=0, cell_size=0.25)
    robot.reset()
    assert robot.step_m == 0.25
    out = robot.execute(Action.MOVE_FORWARD)
    assert (out.pose.x, out.pose.y) == pytest.approx((0.25, 0.0))
    assert robot.judge.positions[-1] == pytest.approx((3 * 0.25, 4 * 0.25))


# --------------------------------------------------------------------------- views


def test_observe_consumes_no_step_and_changes_nothing(dir_seeds) -> None:
    for seed in dir_seeds.values():
        robot = get_suite("chain-3").make_robot(seed)
        robot.reset()
        for action in (Action.MOVE_FORWARD, Action.TURN_LEFT, Action.MOVE_FORWARD):
            robot.execute(action)
        env, judge = robot.env, robot.judge
        state = (env.step_count, int(env.agent_dir), tuple(int(v) for v in env.agent_pos),
                 list(judge.actions), list(judge.positions), list(judge.progress.reached_at),
                 judge.verifier_completed_at, robot.pose())
        views = robot.observe()
        views_again = robot.observe()
        assert views == views_again
        assert state == (env.step_count, int(env.agent_dir),
                         tuple(int(v) for v in env.agent_pos), list(judge.actions),
                         list(judge.positions), list(judge.progress.reached_at),
                         judge.verifier_completed_at, robot.pose())
        assert views.turns_used == 0
        assert views.pose == robot.pose()


def test_four_views_front_right_back_left_with_their_yaws(dir_seeds) -> None:
    for start_dir, seed in dir_seeds.items():
        robot = get_suite("chain-3").make_robot(seed)
        robot.reset()
        for turns in range(4):
            views = robot.observe()
            theta = robot.pose().theta
            assert [v.direction for v in views.views] == [
                Direction.FRONT, Direction.RIGHT, Direction.BACK, Direction.LEFT]
            wanted = [theta, theta - math.pi / 2, theta - math.pi, theta + math.pi / 2]
            for view, yaw in zip(views.views, wanted, strict=True):
                assert -math.pi - 1e-12 <= view.yaw <= math.pi + 1e-12
                assert same_angle(view.yaw, yaw), (start_dir, turns, view.direction)
                assert view.rgb_png is None
            robot.execute(Action.TURN_LEFT)


def test_each_view_is_what_the_front_camera_sees_after_turning_there(dir_seeds) -> None:
    """views[i] == the front view after i right turns (content, not just labels)."""
    for seed in dir_seeds.values():
        robot = get_suite("chain-3").make_robot(seed)
        robot.reset()
        robot.execute(Action.MOVE_FORWARD)
        first = robot.observe()
        for i in range(4):
            front = robot.observe().by_direction(Direction.FRONT)
            view = first.views[i]
            assert front.detections == view.detections
            assert front.free == view.free
            assert same_angle(front.yaw, view.yaw)
            robot.execute(Action.TURN_RIGHT)


def test_views_report_the_door_states(hand_level) -> None:
    robot = MiniGridRobot(hand_level(agent="door", door=("red", False), num_cols=2), seed=0)
    robot.reset()
    door = robot.observe().by_direction(Direction.FRONT).detections
    doors = [d for d in door if d.label == "door"]
    assert [(d.color, d.state, d.forward, d.left) for d in doors] == [("red", "closed", 1.0, 0.0)]
    robot.env.grid.get(*robot.env.door_pos).is_locked = True
    locked = [d for d in robot.observe().views[0].detections if d.label == "door"]
    assert locked[0].state == "locked"


def test_rgb_views_are_pngs_only_when_asked(hand_level) -> None:
    robot = MiniGridRobot(hand_level(), seed=0, include_rgb=True)
    robot.reset()
    views = robot.observe()
    assert all(v.rgb_png and v.rgb_png.startswith(b"\x89PNG") for v in views.views)
    plain = MiniGridRobot(hand_level(), seed=0)
    plain.reset()
    assert all(v.rgb_png is None for v in plain.observe().views)


# --------------------------------------------------------------------------- actions


def test_move_forward_into_a_closed_door_opens_and_moves_through(hand_level) -> None:
    robot = MiniGridRobot(hand_level(agent="door", door=("red", False), num_cols=2,
                                     targets=(("ball", "red"),),
                                     objects=(("ball", "red", 9, 3),)), seed=0)
    robot.reset()
    env = robot.env
    door = env.grid.get(*env.door_pos)
    assert isinstance(door, Door) and not door.is_open and not door.is_locked
    steps, actions = env.step_count, len(robot.judge.actions)
    out = robot.execute(Action.MOVE_FORWARD)
    assert out.status is OutcomeStatus.MOVED
    assert door.is_open
    assert tuple(int(v) for v in env.agent_pos) == env.door_pos
    assert (out.pose.x, out.pose.y) == (1.0, 0.0)
    assert len(robot.judge.actions) == actions + 1
    assert env.step_count == steps + 2
    # through the open door: an ordinary one-step move
    out = robot.execute(Action.MOVE_FORWARD)
    assert out.status is OutcomeStatus.MOVED and env.step_count == steps + 3
    assert door.is_open


def test_door_rule_along_oracle_plans_of_chain_3() -> None:
    """On real chain-3 episodes: every MoveForward into a closed door is one action, two
    simulator steps, and leaves the robot on the open door's cell."""
    doors = 0
    suite = get_suite("chain-3")
    for seed in range(5):
        robot = suite.make_robot(seed)
        robot.reset()
        env = robot.env
        for action in shortest_plan(robot.judge):
            front_pos = tuple(int(v) for v in env.front_pos)
            front = env.grid.get(*front_pos)
            closed_door = isinstance(front, Door) and not front.is_open
            steps, actions, pose = env.step_count, len(robot.judge.actions), robot.pose()
            out = robot.execute(action)
            if action is Action.MOVE_FORWARD and closed_door:
                doors += 1
                assert out.status is OutcomeStatus.MOVED
                assert front.is_open
                assert tuple(int(v) for v in env.agent_pos) == front_pos
                assert env.step_count == steps + 2
                assert len(robot.judge.actions) == actions + 1
                assert out.pose.x == pytest.approx(pose.x + math.cos(pose.theta), abs=1e-9)
                assert out.pose.y == pytest.approx(pose.y + math.sin(pose.theta), abs=1e-9)
            elif action is not Action.STOP:
                assert env.step_count == steps + 1
        assert robot.judge.report().success
    assert doors >= 5


def test_a_locked_door_blocks(hand_level) -> None:
    robot = MiniGridRobot(hand_level(agent="door", door=("red", True), num_cols=2), seed=0)
    robot.reset()  # the target is on this side: a locked door off the route is a wall
    env = robot.env
    door = env.grid.get(*env.door_pos)
    steps, pose = env.step_count, robot.pose()
    out = robot.execute(Action.MOVE_FORWARD)
    assert out.status is OutcomeStatus.BLOCKED
    assert out.pose == pose == robot.pose()
    assert door.is_locked and not door.is_open
    assert env.step_count == steps + 1  # no toggle attempted on a locked door
    assert robot.judge.actions == ["MoveForward"]


def test_an_open_door_is_one_plain_step(hand_level) -> None:
    robot = MiniGridRobot(hand_level(agent="door", door=("red", False), num_cols=2), seed=0)
    robot.reset()
    env = robot.env
    env.grid.get(*env.door_pos).is_open = True
    out = robot.execute(Action.MOVE_FORWARD)
    assert out.status is OutcomeStatus.MOVED and env.step_count == 1
    assert env.grid.get(*env.door_pos).is_open


@pytest.mark.parametrize("agent", [(1, 1, 3), (1, 1, 2), (5, 5, 0), (5, 5, 1)])
def test_moving_into_a_wall_is_blocked_and_the_pose_stays(hand_level, agent) -> None:
    robot = MiniGridRobot(hand_level(agent=agent), seed=0)
    robot.reset()
    out = robot.execute(Action.MOVE_FORWARD)
    assert out.status is OutcomeStatus.BLOCKED
    assert out.pose == Pose(x=0, y=0, theta=0)
    assert tuple(int(v) for v in robot.env.agent_pos) == agent[:2]
    assert robot.judge.actions == ["MoveForward"]
    assert robot.judge.positions == [(agent[0], agent[1])] * 2


def test_moving_into_an_object_is_blocked(hand_level) -> None:
    robot = MiniGridRobot(hand_level(agent=(2, 2, 0), objects=(("box", "blue", 3, 2),),
                                     targets=(("box", "blue"),)), seed=0)
    robot.reset()
    out = robot.execute(Action.MOVE_FORWARD)
    assert out.status is OutcomeStatus.BLOCKED and out.pose == Pose(x=0, y=0, theta=0)


def test_stop_then_every_action_is_episode_over() -> None:
    robot = get_suite("chain-3").make_robot(0)
    robot.reset()
    robot.execute(Action.MOVE_FORWARD)
    pose = robot.pose()
    out = robot.execute(Action.STOP)
    assert out.status is OutcomeStatus.STOPPED and out.pose == pose
    assert robot.judge.stopped
    env = robot.env
    steps, dir_, pos = env.step_count, int(env.agent_dir), tuple(int(v) for v in env.agent_pos)
    for action in (*MOVES, Action.STOP):
        out = robot.execute(action)
        assert out.status is OutcomeStatus.EPISODE_OVER
        assert out.pose == pose
    assert (env.step_count, int(env.agent_dir), tuple(int(v) for v in env.agent_pos)) == (
        steps, dir_, pos)
    assert robot.judge.actions == ["MoveForward", "Stop"]
    assert len(robot.judge.positions) == 3
    # reset starts a new episode
    assert robot.reset() == Pose(x=0, y=0, theta=0)
    assert robot.execute(Action.TURN_LEFT).status is OutcomeStatus.TURNED
    assert robot.judge.actions == ["TurnLeft"]


# --------------------------------------------------------------------------- the judge


def run_plan(robot: MiniGridRobot, plan: list[Action]) -> None:
    for action in plan:
        robot.execute(action)


@pytest.mark.parametrize("seed", range(20))
def test_judge_completion_equals_babyai_verifier_on_gotoseq(seed) -> None:
    robot = get_suite("babyai-gotoseq").make_robot(seed)
    robot.reset()
    plan = shortest_plan(robot.judge)
    t = 0
    for action in plan:
        robot.execute(action)
        t += 1
        judge = robot.judge
        # before completion neither reports; at completion both report the same t
        assert (judge.progress.completed_at is None) == (judge.verifier_completed_at is None)
    report = robot.judge.report()
    assert report.completed_at == report.verifier_completed_at == len(plan) - 1
    assert report.success and report.stopped
    assert len(report.actions) == t == len(report.positions) - 1


def test_gotoseq_seeds_cover_and_before_and_after_clauses() -> None:
    missions = []
    for seed in range(20):
        robot = get_suite("babyai-gotoseq").make_robot(seed)
        robot.reset()
        missions.append(robot.env.mission)
    text = " | ".join(missions)
    assert " after you " in text and ", then " in text and " and " in text


@pytest.mark.parametrize("seed", range(0, 30))
def test_judge_and_verifier_agree_along_random_walks(seed) -> None:
    """GoToLocal random walks (within and beyond BabyAI's own step limit)."""
    rng = random.Random(seed)
    robot = get_suite("babyai:BabyAI-GoToLocal-v0").make_robot(seed)
    robot.reset()
    for _ in range(120):
        robot.execute(rng.choices(MOVES, weights=[2, 1, 1])[0])
        judge = robot.judge
        assert judge.progress.completed_at == judge.verifier_completed_at


def test_random_walks_do_complete_sometimes() -> None:
    done = 0
    for seed in range(30):
        rng = random.Random(seed)
        robot = get_suite("babyai:BabyAI-GoToLocal-v0").make_robot(seed)
        robot.reset()
        for _ in range(50):
            robot.execute(rng.choices(MOVES, weights=[2, 1, 1])[0])
        done += robot.judge.verifier_completed_at is not None
    assert done >= 5


def test_verifier_completion_is_recorded_after_babyai_step_limit(hand_level) -> None:
    """Regression: BabyAI's reward is <= 0 once step_count >= max_steps / 0.9, so success
    must not be read from the reward."""
    env = hand_level(agent=(1, 1, 0), objects=(("ball", "red", 5, 5),))
    robot = MiniGridRobot(env, seed=0)
    robot.reset()
    for _ in range(60):  # 15 full turns in place: back to the start state
        robot.execute(Action.TURN_LEFT)
    assert robot.judge.progress.completed_at is None
    run_plan(robot, shortest_plan(robot.judge))
    assert env.step_count > env.max_steps / 0.9
    report = robot.judge.report()
    assert report.success
    assert report.verifier_completed_at == report.completed_at


def test_success_needs_stop_when_stop_required() -> None:
    suite = get_suite("chain-3")
    robot = suite.make_robot(3)
    robot.reset()
    assert robot.judge.stop_required
    plan = shortest_plan(robot.judge)
    run_plan(robot, plan[:-1])
    report = robot.judge.report()
    assert report.completed_at == len(plan) - 1
    assert not report.stopped and not report.success
    robot.execute(Action.STOP)
    assert robot.judge.report().success


def test_without_stop_required_completion_is_success() -> None:
    suite = get_suite("chain-3")
    robot = MiniGridRobot(suite.make_env(), seed=3, stop_required=False)
    robot.reset()
    plan = shortest_plan(robot.judge)
    run_plan(robot, plan[:-1])
    report = robot.judge.report()
    assert not report.stopped and not report.stop_required and report.success


def test_stopping_early_fails_even_if_the_mission_is_done_later() -> None:
    robot = get_suite("chain-3").make_robot(3)
    robot.reset()
    plan = shortest_plan(robot.judge)
    robot.execute(Action.STOP)
    run_plan(robot, plan)  # all EPISODE_OVER
    report = robot.judge.report()
    assert report.actions == ["Stop"] and report.completed_at is None and not report.success


def test_judge_key_points_and_positions_are_ground_truth() -> None:
    robot = get_suite("chain-3").make_robot(1)
    robot.reset()
    judge = robot.judge
    env = robot.env
    assert judge.positions == [(float(env.agent_pos[0]), float(env.agent_pos[1]))]
    assert [k.group for k in judge.key_points] == [0, 1, 2]
    objects = {(t, c): p for t, c, p in judge.object_positions()}
    for kp in judge.key_points:
        (cell,) = kp.cells
        obj = env.grid.get(int(cell[0]), int(cell[1]))
        assert obj is not None and objects[(obj.type, obj.color)] == cell
        assert f"{obj.color} {obj.type}" in kp.phrase
    assert all(t != "wall" for t, _, _ in judge.object_positions())
