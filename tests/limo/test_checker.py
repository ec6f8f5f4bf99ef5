"""The robot conformance check: MiniGrid and Limo serial pass, broken robots fail by name."""

from __future__ import annotations

import math

import pytest

from maconav.robots.base import RobotBase
from maconav.robots.checker import (
    RobotCheckError,
    Tolerances,
    check_observe,
    check_reset,
    check_robot,
    check_turns,
)
from maconav.robots.limo.emulator import LimoEmulator
from maconav.robots.views import SyntheticViewSource
from maconav.tasks.suites import get_suite
from maconav.types import (
    Action,
    ActionOutcome,
    Direction,
    OutcomeStatus,
    Pose,
    View,
    Views,
)

from .conftest import FAST_BASE, make_robot, open_world


def test_minigrid_passes() -> None:
    report = check_robot(get_suite("chain-3").make_robot(0))
    assert report.turn_left_deg == pytest.approx(90) and report.turn_right_deg == -90


def test_limo_serial_passes_against_the_emulator() -> None:
    with LimoEmulator(world=open_world(), **FAST_BASE) as emu:
        robot = make_robot(emu, view_source=SyntheticViewSource(emu.world))
        report = check_robot(robot, distance_tolerance=0.01, angle_tolerance_deg=1.0,
                             deterministic=False)  # a real base is not back at its start
        print(f"\nLimo check: forward {report.forward_m:.4f} m, left "
              f"{report.turn_left_deg:.2f}°, right {report.turn_right_deg:.2f}°")
        assert report.forward_status == "moved"
        assert not robot.client.reader_alive  # the check closed it


class FakeRobot:
    """An ideal grid robot; subclasses break one rule each."""

    step_m = 1.0

    def __init__(self) -> None:
        self.x = self.y = self.theta = 0.0
        self.over = False

    def reset(self) -> Pose:
        self.x = self.y = self.theta = 0.0
        self.over = False
        return self.pose()

    def pose(self) -> Pose:
        return Pose(x=self.x, y=self.y, theta=math.atan2(math.sin(self.theta),
                                                         math.cos(self.theta)))

    def observe(self) -> Views:
        pose = self.pose()
        return Views(pose=pose, views=[View(direction=d, yaw=pose.theta + d.yaw_offset)
                                       for d in Direction])

    def turn(self, sign: int) -> None:
        self.theta += sign * math.pi / 2

    def forward(self) -> OutcomeStatus:
        self.x += self.step_m * math.cos(self.theta)
        self.y += self.step_m * math.sin(self.theta)
        return OutcomeStatus.MOVED

    def execute(self, action: Action) -> ActionOutcome:
        if self.over:
            return ActionOutcome(action=action, status=OutcomeStatus.EPISODE_OVER,
                                 pose=self.pose())
        if action is Action.STOP:
            self.over = True
            status = OutcomeStatus.STOPPED
        elif action is Action.MOVE_FORWARD:
            status = self.forward()
        else:
            self.turn(1 if action is Action.TURN_LEFT else -1)
            status = OutcomeStatus.TURNED
        return ActionOutcome(action=action, status=status, pose=self.pose())

    def close(self) -> None:
        pass

    def __enter__(self) -> FakeRobot:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class ClockwiseTurns(FakeRobot):
    def turn(self, sign: int) -> None:
        super().turn(-sign)


class HalfTurns(FakeRobot):
    def turn(self, sign: int) -> None:
        self.theta += sign * math.pi / 4


class ObserveMoves(FakeRobot):
    def observe(self) -> Views:
        self.theta += 0.5
        return super().observe()


class ThreeViews(FakeRobot):
    def observe(self) -> Views:
        views = super().observe()
        return views.model_copy(update={"views": views.views[:3]})


class ShortSteps(FakeRobot):
    def forward(self) -> OutcomeStatus:
        self.x += 0.5
        return OutcomeStatus.MOVED


class BlockedButMoves(FakeRobot):
    def forward(self) -> OutcomeStatus:
        super().forward()
        return OutcomeStatus.BLOCKED


class StartsElsewhere(FakeRobot):
    def reset(self) -> Pose:
        super().reset()
        self.x = 3.0
        return self.pose()


class StopMoves(FakeRobot):
    def execute(self, action: Action) -> ActionOutcome:
        if action is Action.STOP and not self.over:
            self.x += 1.0
        return super().execute(action)


class NoEpisodeEnd(FakeRobot):
    def execute(self, action: Action) -> ActionOutcome:
        self.over = False
        return super().execute(action)


class ReturnsTuple(FakeRobot):
    def reset(self):  # type: ignore[override]
        super().reset()
        return (0.0, 0.0, 0.0)


class Restless(FakeRobot):
    """Each reset shows the world differently: not a deterministic simulator."""

    resets = 0

    def reset(self) -> Pose:
        self.resets += 1
        return super().reset()

    def observe(self) -> Views:
        views = super().observe()
        front = views.views[0].model_copy(update={"free": [(float(self.resets), 0.0)]})
        return views.model_copy(update={"views": [front, *views.views[1:]]})


class NoClose:
    step_m = 1.0

    def reset(self) -> Pose:
        return Pose(x=0, y=0, theta=0)


@pytest.mark.parametrize(("robot", "rule"), [
    (ClockwiseTurns(), "turn-is-90-degrees"),
    (HalfTurns(), "turn-is-90-degrees"),
    (ObserveMoves(), "observe-consumes-no-step"),
    (ThreeViews(), "views-are-four-cardinal-directions"),
    (ShortSteps(), "move-forward-moves-one-step"),
    (BlockedButMoves(), "blocked-does-not-move"),
    (StartsElsewhere(), "pose-after-reset-at-origin"),
    (StopMoves(), "stop-does-not-move"),
    (NoEpisodeEnd(), "no-motion-after-stop"),
    (ReturnsTuple(), "reset-returns-pose"),
    (Restless(), "same-reset-same-observation"),
    (NoClose(), "implements-robot-protocol"),
])
def test_broken_robots_fail_naming_the_rule(robot, rule) -> None:
    with pytest.raises(RobotCheckError) as info:
        check_robot(robot)
    assert info.value.rule == rule
    assert f"[{rule}]" in str(info.value)


def test_the_ideal_fake_passes() -> None:
    assert check_robot(FakeRobot()).forward_m == pytest.approx(1.0)


def test_a_real_base_may_skip_the_determinism_check() -> None:
    assert check_robot(Restless(), deterministic=False).forward_status == "moved"


def test_the_parts_run_alone() -> None:
    tol = Tolerances(distance=0.1, origin=0.1, angle=math.radians(3))
    robot = ClockwiseTurns()
    check_reset(robot, tol)
    assert len(check_observe(robot, tol).views) == 4
    with pytest.raises(RobotCheckError, match="turn-is-90-degrees"):
        check_turns(robot, tol)


class GridBot(RobotBase):
    """A robot on RobotBase: only the four actions' logic, no close or context boilerplate."""

    def __init__(self) -> None:
        super().__init__(step_m=1.0)
        self.inner = FakeRobot()
        self.released = 0

    def reset(self) -> Pose:
        return self.inner.reset()

    def pose(self) -> Pose:
        return self.inner.pose()

    def observe(self) -> Views:
        return self.inner.observe()

    def execute(self, action: Action) -> ActionOutcome:
        return self.inner.execute(action)

    def _shutdown(self) -> None:
        self.released += 1


def test_a_robot_on_robotbase_passes_and_closes_once() -> None:
    robot = GridBot()
    check_robot(robot)
    assert robot.closed and robot.released == 1
