"""Tests for maconav.tasks.oracle: shortest plans are feasible, agree with the verifier,
and are minimal (checked against independent searches)."""

from __future__ import annotations

import itertools
from collections import deque

import pytest
from minigrid.core.world_object import Door

from maconav.robots.minigrid import MiniGridRobot
from maconav.tasks.oracle import OracleError, shortest_plan
from maconav.tasks.suites import get_suite
from maconav.types import Action, OutcomeStatus

SUITES = ["babyai-gotoseq", "chain-3", "chain-5"]
MOVES = (Action.MOVE_FORWARD, Action.TURN_LEFT, Action.TURN_RIGHT)
DIR_VEC = [(1, 0), (0, 1), (-1, 0), (0, -1)]


def check_plan_through_robot(suite: str, seed: int) -> None:
    robot = get_suite(suite).make_robot(seed)
    robot.reset()
    plan = shortest_plan(robot.judge)
    assert plan[-1] is Action.STOP and Action.STOP not in plan[:-1]
    for action in plan[:-1]:
        out = robot.execute(action)
        assert out.status is not OutcomeStatus.EPISODE_OVER
        # the plan never completes early: completion happens exactly at its last move
        if len(robot.judge.actions) < len(plan) - 1:
            assert robot.judge.progress.completed_at is None, (suite, seed)
    assert robot.execute(Action.STOP).status is OutcomeStatus.STOPPED
    report = robot.judge.report()
    assert report.success, (suite, seed)
    assert report.completed_at == report.verifier_completed_at == len(plan) - 1, (suite, seed)
    assert report.key_points_reached == len(report.key_points)
    assert len(report.actions) == len(plan)


@pytest.mark.parametrize("suite", SUITES)
def test_oracle_plans_succeed_through_the_robot(suite) -> None:
    for seed in range(20):
        check_plan_through_robot(suite, seed)


@pytest.mark.slow
@pytest.mark.parametrize("suite", SUITES)
def test_oracle_plans_succeed_through_the_robot_200_seeds(suite) -> None:
    for seed in range(200):
        check_plan_through_robot(suite, seed)


def test_oracle_leaves_the_simulator_alone_and_is_deterministic() -> None:
    robot = get_suite("chain-3").make_robot(4)
    robot.reset()
    env = robot.env
    state = (env.step_count, tuple(int(v) for v in env.agent_pos), int(env.agent_dir))
    plan = shortest_plan(robot.judge)
    assert (env.step_count, tuple(int(v) for v in env.agent_pos), int(env.agent_dir)) == state
    assert shortest_plan(robot.judge) == plan
    again = get_suite("chain-3").make_robot(4)
    again.reset()
    assert shortest_plan(again.judge) == plan


# --------------------------------------------------------------------------- independent BFS


def independent_bfs(robot: MiniGridRobot) -> int:
    """Minimum actions (Stop included) for a single go-to mission, written from the robot's
    documented action model: MoveForward moves onto a free cell, an overlappable object or an
    unlocked door (a closed one is toggled first, and BabyAI's verifier looks at the door
    during that toggle); the verifier tests the cell in front after every simulator step."""
    env = robot.env
    desc = env.instrs.desc
    assert desc.loc is None
    targets = set()
    for j in range(env.grid.height):
        for i in range(env.grid.width):
            obj = env.grid.get(i, j)
            if obj is not None and obj.type == desc.type and desc.color in (None, obj.color):
                targets.add((i, j))
    assert targets

    def free(cell: tuple[int, int]) -> bool:
        obj = env.grid.get(*cell)
        return obj is None or obj.can_overlap() or (isinstance(obj, Door) and not obj.is_locked)

    start = (int(env.agent_pos[0]), int(env.agent_pos[1]), int(env.agent_dir))
    seen = {start}
    queue = deque([(start, 0)])
    while queue:
        (x, y, d), n = queue.popleft()
        for action in MOVES:
            nx, ny, nd, fronts = x, y, d, []
            if action is Action.TURN_LEFT:
                nd = (d - 1) % 4
            elif action is Action.TURN_RIGHT:
                nd = (d + 1) % 4
            else:
                ahead = (x + DIR_VEC[d][0], y + DIR_VEC[d][1])
                obj = env.grid.get(*ahead)
                if isinstance(obj, Door) and not obj.is_open and not obj.is_locked:
                    fronts.append(ahead)  # the toggle step
                if free(ahead):
                    nx, ny = ahead
            fronts.append((nx + DIR_VEC[nd][0], ny + DIR_VEC[nd][1]))
            if targets & set(fronts):
                return n + 2  # this action, then Stop
            if (nx, ny, nd) not in seen:
                seen.add((nx, ny, nd))
                queue.append(((nx, ny, nd), n + 1))
    raise AssertionError("unreachable target")


@pytest.mark.parametrize("seed", range(40))
def test_oracle_matches_an_independent_bfs_on_gotolocal(seed) -> None:
    robot = get_suite("babyai:BabyAI-GoToLocal-v0").make_robot(seed)
    robot.reset()
    assert len(shortest_plan(robot.judge)) == independent_bfs(robot)


def test_oracle_matches_an_independent_bfs_on_single_clause_gotoseq() -> None:
    """GoToSeq episodes with one clause: 3×3 rooms with closed doors."""
    checked = 0
    for seed in range(60):
        robot = get_suite("babyai-gotoseq").make_robot(seed)
        robot.reset()
        if len(robot.judge.key_points) != 1:
            continue
        assert len(shortest_plan(robot.judge)) == independent_bfs(robot), seed
        checked += 1
    assert checked >= 5


# --------------------------------------------------------------------------- brute force


def brute_force(robot: MiniGridRobot, max_moves: int) -> int | None:
    """Iterative deepening over action sequences executed through the real robot:
    the minimum number of actions (Stop included) that the judge scores a success.
    Leaves the robot freshly reset."""
    for depth in range(max_moves + 1):
        for moves in itertools.product(MOVES, repeat=depth):
            robot.reset()
            for action in moves:
                robot.execute(action)
            robot.execute(Action.STOP)
            if robot.judge.report().success:
                robot.reset()
                return depth + 1
    robot.reset()
    return None


@pytest.mark.parametrize("seed", [7, 39, 0, 1, 9, 8, 21])
def test_oracle_is_minimal_by_brute_force_on_short_gotolocal(seed) -> None:
    robot = get_suite("babyai:BabyAI-GoToLocal-v0").make_robot(seed)
    robot.reset()
    oracle = len(shortest_plan(robot.judge))
    assert oracle <= 4, "pick seeds with a short L* to keep the brute force cheap"
    assert brute_force(robot, oracle - 1) == oracle


def test_two_ordered_targets_next_to_the_start(hand_level) -> None:
    # ball in front, box on the left: a blocked MoveForward reaches the ball, TurnLeft the box
    env = hand_level(agent=(3, 3, 0), objects=(("ball", "red", 4, 3), ("box", "blue", 3, 2)),
                     targets=(("ball", "red"), ("box", "blue")))
    robot = MiniGridRobot(env, seed=0)
    robot.reset()
    plan = shortest_plan(robot.judge)
    assert plan == [Action.MOVE_FORWARD, Action.TURN_LEFT, Action.STOP]
    assert brute_force(robot, 2) == 3
    # the reverse order needs a longer way round: TurnLeft, TurnRight, Stop
    env = hand_level(agent=(3, 3, 0), objects=(("ball", "red", 4, 3), ("box", "blue", 3, 2)),
                     targets=(("box", "blue"), ("ball", "red")))
    robot = MiniGridRobot(env, seed=0)
    robot.reset()
    assert len(shortest_plan(robot.judge)) == brute_force(robot, 2) == 3


def test_three_ordered_targets_around_the_start(hand_level) -> None:
    """OrderedInstr (chains of 3+): ball ahead, then key on the right, then box on the left."""
    env = hand_level(agent=(3, 3, 0),
                     objects=(("ball", "red", 4, 3), ("key", "green", 3, 4), ("box", "blue", 3, 2)),
                     targets=(("ball", "red"), ("key", "green"), ("box", "blue")))
    robot = MiniGridRobot(env, seed=0)
    robot.reset()
    plan = shortest_plan(robot.judge)
    assert len(plan) == 5 == brute_force(robot, 4)
    robot.reset()
    for action in plan:
        robot.execute(action)
    report = robot.judge.report()
    assert report.success and report.completed_at == report.verifier_completed_at == 4


def test_one_front_cell_can_complete_consecutive_groups_at_once(hand_level) -> None:
    """'go to the red ball, then go to a ball' is done by facing the red ball once
    (BeforeInstr checks the next clause on the same action)."""
    env = hand_level(agent=(3, 3, 0), objects=(("ball", "red", 3, 2),),
                     targets=(("ball", "red"), ("ball", None)))
    robot = MiniGridRobot(env, seed=0)
    robot.reset()
    plan = shortest_plan(robot.judge)
    assert plan == [Action.TURN_LEFT, Action.STOP]
    for action in plan:
        robot.execute(action)
    report = robot.judge.report()
    assert report.reached_at == [1, 1] and report.verifier_completed_at == 1 and report.success


# --------------------------------------------------------------------------- the start state


def test_facing_the_target_at_the_start_needs_two_actions(hand_level) -> None:
    """The verifier never looks at the start state: a blocked MoveForward, then Stop."""
    env = hand_level(agent=(2, 2, 0), objects=(("ball", "red", 3, 2),))
    robot = MiniGridRobot(env, seed=0)
    robot.reset()
    assert robot.judge.progress.completed_at is None
    plan = shortest_plan(robot.judge)
    assert plan == [Action.MOVE_FORWARD, Action.STOP]
    assert robot.execute(Action.MOVE_FORWARD).status is OutcomeStatus.BLOCKED
    assert robot.execute(Action.STOP).status is OutcomeStatus.STOPPED
    report = robot.judge.report()
    assert report.success and report.actions == ["MoveForward", "Stop"]
    assert report.completed_at == report.verifier_completed_at == 1
    # Stop alone is not enough
    robot.reset()
    robot.execute(Action.STOP)
    assert not robot.judge.report().success
    assert brute_force(robot, 1) == 2


@pytest.mark.parametrize("start_dir", [0, 1, 2, 3])
def test_facing_the_target_in_every_heading(hand_level, start_dir) -> None:
    dx, dy = DIR_VEC[start_dir]
    env = hand_level(agent=(3, 3, start_dir), objects=(("key", "green", 3 + dx, 3 + dy),),
                     targets=(("key", "green"),))
    robot = MiniGridRobot(env, seed=0)
    robot.reset()
    assert len(shortest_plan(robot.judge)) == 2 == independent_bfs(robot)


def test_facing_a_closed_door_target_at_the_start(hand_level) -> None:
    """Regression: MoveForward toggles the door first and the verifier looks at it then, so
    the robot succeeds in 2 actions; the oracle must count the same."""
    env = hand_level(agent="door", door=("red", False), num_cols=2, objects=(),
                     targets=(("door", "red"),))
    robot = MiniGridRobot(env, seed=0)
    robot.reset()
    robot.execute(Action.MOVE_FORWARD)
    robot.execute(Action.STOP)
    assert robot.judge.report().success  # the robot does it in 2 actions
    assert brute_force(robot, 1) == 2 == independent_bfs(robot)
    robot.reset()
    assert len(shortest_plan(robot.judge)) == 2


def test_an_unreachable_target_raises_oracle_error(hand_level) -> None:
    env = hand_level(agent=(2, 2, 0), door=("red", False), num_cols=2,
                     objects=(("ball", "red", 9, 3),))
    robot = MiniGridRobot(env, seed=0)
    robot.reset()
    assert len(shortest_plan(robot.judge)) > 2
    env.grid.get(*env.door_pos).is_locked = True
    with pytest.raises(OracleError):
        shortest_plan(robot.judge)


@pytest.mark.parametrize(("suite", "seed"), [
    ("chain-3", 3), ("babyai-gotoseq", 1),  # two closed doors as targets
    ("indoor-mixed", 0)])  # a room (reached from inside) and a closed-door target
def test_distance_to_go_table_matches_forward_plans(suite, seed) -> None:
    """The reverse-BFS table agrees with a forward plan from sampled poses at every
    stage of progress (reached key points set by hand)."""
    import random

    from maconav.tasks.oracle import oracle_for

    robot = get_suite(suite).make_robot(seed)
    robot.reset()
    oracle = oracle_for(robot.judge)
    rng = random.Random(seed)
    cells = sorted(oracle.passable)
    # poses one or two steps from facing a key point (where progress changes), and others
    near = sorted({(x - k * dx, y - k * dy, d) for kp in oracle.cells for x, y in kp
                   for d, (dx, dy) in enumerate(DIR_VEC) for k in (1, 2)
                   if (x - k * dx, y - k * dy) in oracle.passable})
    points = len(oracle.inside)
    for reached in range(points + 1):
        oracle.reached_at = [0 if k < reached else None for k in range(points)]
        poses = rng.sample(near, min(10, len(near))) + [
            (*rng.choice(cells), rng.randrange(4)) for _ in range(3)]
        for pose in poses:
            try:
                expected = len(oracle.plan(pose, 0))
            except OracleError:
                with pytest.raises(OracleError):
                    oracle.distance_to_go(pose, 0)
                continue
            assert oracle.distance_to_go(pose, 0) == expected, (suite, reached, pose)
    robot.close()
