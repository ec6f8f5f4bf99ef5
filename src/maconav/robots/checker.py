"""The robot conformance check, in the spirit of gymnasium's ``utils/env_checker.py``.

``check_robot(robot)`` drives a robot through reset / pose / observe / every action /
close and the context manager, and checks the Robot contract of DESIGN.md: types,
the pose after reset at the odometry origin, four cardinal views captured without
moving, MoveForward covering ≈ step_m (or reporting BLOCKED without moving), turns of
±90° in place, Stop not moving and ending the episode. The first broken rule raises
:class:`RobotCheckError` naming it.

It moves the robot: about one step forward and two turns. Run it on a real robot
only with free space ahead.

>>> from maconav.tasks.suites import get_suite
>>> report = check_robot(get_suite("chain-3").make_robot(0))
>>> report.forward_status in ("moved", "blocked")
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from maconav.robots.base import Robot, RobotError
from maconav.types import Action, ActionOutcome, Direction, OutcomeStatus, Pose, Views

_ORDER = [Direction.FRONT, Direction.RIGHT, Direction.BACK, Direction.LEFT]


class RobotCheckError(AssertionError):
    """A robot breaks a rule of the Robot contract; ``rule`` names it."""

    def __init__(self, rule: str, detail: str) -> None:
        super().__init__(f"robot check failed [{rule}]: {detail}")
        self.rule = rule
        self.detail = detail


@dataclass
class CheckReport:
    """What the check measured (for printing), when every rule held."""

    step_m: float
    forward_status: str
    forward_m: float
    turn_left_deg: float
    turn_right_deg: float
    view_turns: int
    notes: list[str] = field(default_factory=list)


def _wrap(angle: float) -> float:
    return math.atan2(math.sin(angle), math.cos(angle))


def _rule(ok: bool, rule: str, detail: str) -> None:
    if not ok:
        raise RobotCheckError(rule, detail)


def _pose(value: Any, rule: str, what: str) -> Pose:
    _rule(isinstance(value, Pose), rule, f"{what} returned {type(value).__name__}, not Pose")
    _rule(all(math.isfinite(v) for v in (value.x, value.y, value.theta)), rule,
          f"{what} returned a non-finite pose {value}")
    return value


def _outcome(value: Any, action: Action) -> ActionOutcome:
    rule = "execute-returns-outcome"
    _rule(isinstance(value, ActionOutcome), rule,
          f"execute({action.value}) returned {type(value).__name__}, not ActionOutcome")
    _rule(value.action == action, rule,
          f"execute({action.value}) reported action {value.action.value}")
    _pose(value.pose, rule, f"execute({action.value}).pose")
    return value


def _moved(a: Pose, b: Pose) -> float:
    return math.hypot(b.x - a.x, b.y - a.y)


def _check_views(views: Any, pose: Pose, angle_tol: float) -> Views:
    _rule(isinstance(views, Views), "observe-returns-views",
          f"observe() returned {type(views).__name__}, not Views")
    directions = [v.direction for v in views.views]
    _rule(directions == _ORDER, "views-are-four-cardinal-directions",
          f"views came as {[d.value for d in directions]}; expected front, right, back, left")
    _rule(isinstance(views.turns_used, int) and views.turns_used >= 0, "views-turns-used",
          f"Views.turns_used must be a non-negative int, got {views.turns_used!r}")
    for view in views.views:
        expected = _wrap(pose.theta + view.direction.yaw_offset)
        _rule(abs(_wrap(view.yaw - expected)) <= angle_tol, "view-yaw-matches-direction",
              f"the {view.direction.value} view's yaw is {math.degrees(view.yaw):.1f}°; "
              f"at heading {math.degrees(pose.theta):.1f}° it should be "
              f"{math.degrees(expected):.1f}°")
    return views


def check_robot(
    robot: Robot,
    *,
    distance_tolerance: float | None = None,
    angle_tolerance_deg: float = 3.0,
    origin_tolerance: float | None = None,
    close: bool = True,
) -> CheckReport:
    """Check ``robot`` against the Robot contract; raise RobotCheckError on the first
    broken rule. ``distance_tolerance`` defaults to 10 % of ``step_m``; poses are
    compared in the robot's own odometry frame. ``close=False`` leaves it open."""
    _rule(isinstance(robot, Robot), "implements-robot-protocol",
          f"{type(robot).__name__} lacks part of the Robot protocol (step_m, reset, pose, "
          "observe, execute, close, __enter__, __exit__)")
    step = getattr(robot, "step_m", None)
    _rule(isinstance(step, (int, float)) and not isinstance(step, bool) and step > 0,
          "step-m-positive", f"step_m must be a positive number of metres, got {step!r}")
    assert isinstance(step, (int, float))
    dist_tol = 0.1 * step if distance_tolerance is None else distance_tolerance
    origin_tol = dist_tol if origin_tolerance is None else origin_tolerance
    angle_tol = math.radians(angle_tolerance_deg)
    notes: list[str] = []

    # reset and pose
    start = _pose(robot.reset(), "reset-returns-pose", "reset()")
    _rule(math.hypot(start.x, start.y) <= origin_tol and abs(_wrap(start.theta)) <= angle_tol,
          "pose-after-reset-at-origin",
          f"reset() returned {start}; the odometry frame starts at (0, 0, 0)")
    now = _pose(robot.pose(), "pose-returns-pose", "pose()")
    _rule(_moved(start, now) <= origin_tol and abs(_wrap(now.theta - start.theta)) <= angle_tol,
          "pose-matches-reset", f"pose() = {now} right after reset() = {start}")

    # observe: four cardinal views, no navigation step consumed
    views = robot.observe()
    after = _pose(robot.pose(), "pose-returns-pose", "pose()")
    _rule(_moved(now, after) <= dist_tol and abs(_wrap(after.theta - now.theta)) <= angle_tol,
          "observe-consumes-no-step",
          f"observe() moved the robot from {now} to {after}")
    views = _check_views(views, after, angle_tol)
    _rule(_moved(views.pose, after) <= dist_tol
          and abs(_wrap(views.pose.theta - after.theta)) <= angle_tol,
          "views-pose-is-current-pose", f"Views.pose = {views.pose} but pose() = {after}")

    # MoveForward: ≈ step_m along the heading, or BLOCKED without moving
    before = after
    out = _outcome(robot.execute(Action.MOVE_FORWARD), Action.MOVE_FORWARD)
    dx, dy = out.pose.x - before.x, out.pose.y - before.y
    along = dx * math.cos(before.theta) + dy * math.sin(before.theta)
    across = -dx * math.sin(before.theta) + dy * math.cos(before.theta)
    forward_status = out.status
    if out.status is OutcomeStatus.MOVED:
        _rule(abs(along - step) <= dist_tol and abs(across) <= dist_tol,
              "move-forward-moves-one-step",
              f"MoveForward reported MOVED after {along:.3f} m ahead and {across:.3f} m "
              f"aside; expected {step} m ± {dist_tol:.3f} straight ahead")
    else:
        _rule(out.status is OutcomeStatus.BLOCKED, "move-forward-status",
              f"MoveForward reported {out.status.value}; expected moved or blocked")
        _rule(math.hypot(dx, dy) <= dist_tol, "blocked-does-not-move",
              f"MoveForward reported BLOCKED but the pose moved {math.hypot(dx, dy):.3f} m")
        notes.append("MoveForward was blocked: the step length was not measured")
    _rule(abs(_wrap(out.pose.theta - before.theta)) <= angle_tol, "move-forward-keeps-heading",
          f"MoveForward changed the heading by {math.degrees(out.pose.theta - before.theta):.1f}°")
    now = _pose(robot.pose(), "pose-returns-pose", "pose()")
    _rule(_moved(now, out.pose) <= dist_tol, "outcome-pose-is-current-pose",
          f"the outcome's pose {out.pose} differs from pose() = {now}")

    # turns: ±90° in place
    turns = {}
    for action, sign in ((Action.TURN_LEFT, 1), (Action.TURN_RIGHT, -1)):
        before = _pose(robot.pose(), "pose-returns-pose", "pose()")
        out = _outcome(robot.execute(action), action)
        _rule(out.status is OutcomeStatus.TURNED, "turn-status",
              f"{action.value} reported {out.status.value}; expected turned")
        turned = _wrap(out.pose.theta - before.theta)
        _rule(abs(turned - sign * math.pi / 2) <= angle_tol, "turn-is-90-degrees",
              f"{action.value} changed the heading by {math.degrees(turned):.1f}°; expected "
              f"{90 * sign:+d}° ± {angle_tolerance_deg}° (counter-clockwise positive)")
        _rule(_moved(before, out.pose) <= dist_tol, "turn-in-place",
              f"{action.value} moved the robot {_moved(before, out.pose):.3f} m")
        turns[action] = math.degrees(turned)

    # Stop: no motion, the episode is over
    before = _pose(robot.pose(), "pose-returns-pose", "pose()")
    out = _outcome(robot.execute(Action.STOP), Action.STOP)
    _rule(out.status in (OutcomeStatus.STOPPED, OutcomeStatus.EPISODE_OVER), "stop-status",
          f"Stop reported {out.status.value}; expected stopped")
    _rule(_moved(before, out.pose) <= dist_tol
          and abs(_wrap(out.pose.theta - before.theta)) <= angle_tol, "stop-does-not-move",
          f"Stop moved the robot from {before} to {out.pose}")
    late = _outcome(robot.execute(Action.MOVE_FORWARD), Action.MOVE_FORWARD)
    _rule(late.status is OutcomeStatus.EPISODE_OVER and _moved(out.pose, late.pose) <= dist_tol,
          "no-motion-after-stop",
          f"after Stop, MoveForward reported {late.status.value} and moved "
          f"{_moved(out.pose, late.pose):.3f} m; expected episode_over in place")

    # a second episode starts at the origin again
    again = _pose(robot.reset(), "reset-returns-pose", "reset()")
    _rule(math.hypot(again.x, again.y) <= origin_tol and abs(_wrap(again.theta)) <= angle_tol,
          "reset-restarts-at-origin", f"the second reset() returned {again}")

    # the context manager returns the robot and closes it; close() is idempotent
    if close:
        entered = robot.__enter__()
        _rule(entered is robot, "context-manager-returns-robot",
              f"__enter__ returned {type(entered).__name__}, not the robot")
        robot.__exit__(None, None, None)
        try:
            robot.close()
        except RobotError as exc:  # pragma: no cover - reported as a rule
            raise RobotCheckError("close-is-idempotent", f"a second close() raised {exc}") \
                from exc
        except Exception as exc:
            raise RobotCheckError("close-is-idempotent",
                                  f"a second close() raised {type(exc).__name__}: {exc}") \
                from exc
    return CheckReport(step_m=float(step), forward_status=forward_status.value,
                       forward_m=along, turn_left_deg=turns[Action.TURN_LEFT],
                       turn_right_deg=turns[Action.TURN_RIGHT],
                       view_turns=views.turns_used, notes=notes)
