"""The robot conformance check, in the spirit of gymnasium's ``utils/env_checker.py``.

``check_robot(robot)`` drives a robot through reset / pose / observe / every action /
close and the context manager, and checks the Robot contract of DESIGN.md: types,
the pose after reset at the odometry origin, four cardinal views captured without
moving, MoveForward covering ≈ step_m (or reporting BLOCKED without moving), turns of
±90° in place, Stop not moving and ending the episode, and (for simulators) the same
first observation after every reset. It is composed of one function per part
(``check_reset``, ``check_observe``, ``check_forward``, ``check_turns``, ``check_stop``,
``check_restart``, ``check_determinism``, ``check_context_manager``), which can be run
alone. The first broken rule raises :class:`RobotCheckError` naming it.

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

from maconav.robots.base import Robot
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


@dataclass(frozen=True)
class Tolerances:
    """How far a robot may be from the contract's exact numbers."""

    distance: float
    origin: float
    angle: float
    """radians"""


def check_protocol(robot: Any) -> float:
    """The Robot protocol's members are there and ``step_m`` is a positive number."""
    _rule(isinstance(robot, Robot), "implements-robot-protocol",
          f"{type(robot).__name__} lacks part of the Robot protocol (step_m, reset, pose, "
          "observe, execute, close, __enter__, __exit__)")
    step = getattr(robot, "step_m", None)
    _rule(isinstance(step, (int, float)) and not isinstance(step, bool) and step > 0,
          "step-m-positive", f"step_m must be a positive number of metres, got {step!r}")
    assert isinstance(step, (int, float))
    return float(step)


def check_reset(robot: Robot, tol: Tolerances) -> Pose:
    """``reset()`` returns the odometry origin and ``pose()`` agrees."""
    start = _pose(robot.reset(), "reset-returns-pose", "reset()")
    _rule(math.hypot(start.x, start.y) <= tol.origin and abs(_wrap(start.theta)) <= tol.angle,
          "pose-after-reset-at-origin",
          f"reset() returned {start}; the odometry frame starts at (0, 0, 0)")
    now = _pose(robot.pose(), "pose-returns-pose", "pose()")
    _rule(_moved(start, now) <= tol.origin and abs(_wrap(now.theta - start.theta)) <= tol.angle,
          "pose-matches-reset", f"pose() = {now} right after reset() = {start}")
    return now


def check_observe(robot: Robot, tol: Tolerances) -> Views:
    """``observe()`` gives four cardinal views at the current pose without moving."""
    now = _pose(robot.pose(), "pose-returns-pose", "pose()")
    views = robot.observe()
    after = _pose(robot.pose(), "pose-returns-pose", "pose()")
    _rule(_moved(now, after) <= tol.distance and abs(_wrap(after.theta - now.theta)) <= tol.angle,
          "observe-consumes-no-step",
          f"observe() moved the robot from {now} to {after}")
    views = _check_views(views, after, tol.angle)
    _rule(_moved(views.pose, after) <= tol.distance
          and abs(_wrap(views.pose.theta - after.theta)) <= tol.angle,
          "views-pose-is-current-pose", f"Views.pose = {views.pose} but pose() = {after}")
    return views


def check_forward(robot: Robot, step: float, tol: Tolerances) -> tuple[ActionOutcome, float]:
    """MoveForward covers ≈ ``step`` along the heading, or reports BLOCKED without moving.
    Returns the outcome and the distance covered along the heading."""
    before = _pose(robot.pose(), "pose-returns-pose", "pose()")
    out = _outcome(robot.execute(Action.MOVE_FORWARD), Action.MOVE_FORWARD)
    dx, dy = out.pose.x - before.x, out.pose.y - before.y
    along = dx * math.cos(before.theta) + dy * math.sin(before.theta)
    across = -dx * math.sin(before.theta) + dy * math.cos(before.theta)
    if out.status is OutcomeStatus.MOVED:
        _rule(abs(along - step) <= tol.distance and abs(across) <= tol.distance,
              "move-forward-moves-one-step",
              f"MoveForward reported MOVED after {along:.3f} m ahead and {across:.3f} m "
              f"aside; expected {step} m ± {tol.distance:.3f} straight ahead")
    else:
        _rule(out.status is OutcomeStatus.BLOCKED, "move-forward-status",
              f"MoveForward reported {out.status.value}; expected moved or blocked")
        _rule(math.hypot(dx, dy) <= tol.distance, "blocked-does-not-move",
              f"MoveForward reported BLOCKED but the pose moved {math.hypot(dx, dy):.3f} m")
    _rule(abs(_wrap(out.pose.theta - before.theta)) <= tol.angle, "move-forward-keeps-heading",
          f"MoveForward changed the heading by {math.degrees(out.pose.theta - before.theta):.1f}°")
    now = _pose(robot.pose(), "pose-returns-pose", "pose()")
    _rule(_moved(now, out.pose) <= tol.distance, "outcome-pose-is-current-pose",
          f"the outcome's pose {out.pose} differs from pose() = {now}")
    return out, along


def check_turns(robot: Robot, tol: Tolerances) -> dict[Action, float]:
    """TurnLeft and TurnRight turn ±90° in place (counter-clockwise positive); returns
    the measured turns in degrees."""
    turns = {}
    for action, sign in ((Action.TURN_LEFT, 1), (Action.TURN_RIGHT, -1)):
        before = _pose(robot.pose(), "pose-returns-pose", "pose()")
        out = _outcome(robot.execute(action), action)
        _rule(out.status is OutcomeStatus.TURNED, "turn-status",
              f"{action.value} reported {out.status.value}; expected turned")
        turned = _wrap(out.pose.theta - before.theta)
        _rule(abs(turned - sign * math.pi / 2) <= tol.angle, "turn-is-90-degrees",
              f"{action.value} changed the heading by {math.degrees(turned):.1f}°; expected "
              f"{90 * sign:+d}° ± {math.degrees(tol.angle):.1f}° (counter-clockwise positive)")
        _rule(_moved(before, out.pose) <= tol.distance, "turn-in-place",
              f"{action.value} moved the robot {_moved(before, out.pose):.3f} m")
        turns[action] = math.degrees(turned)
    return turns


def check_stop(robot: Robot, tol: Tolerances) -> None:
    """Stop does not move and ends the episode: a later MoveForward is EPISODE_OVER."""
    before = _pose(robot.pose(), "pose-returns-pose", "pose()")
    out = _outcome(robot.execute(Action.STOP), Action.STOP)
    _rule(out.status in (OutcomeStatus.STOPPED, OutcomeStatus.EPISODE_OVER), "stop-status",
          f"Stop reported {out.status.value}; expected stopped")
    _rule(_moved(before, out.pose) <= tol.distance
          and abs(_wrap(out.pose.theta - before.theta)) <= tol.angle, "stop-does-not-move",
          f"Stop moved the robot from {before} to {out.pose}")
    late = _outcome(robot.execute(Action.MOVE_FORWARD), Action.MOVE_FORWARD)
    _rule(late.status is OutcomeStatus.EPISODE_OVER and _moved(out.pose, late.pose)
          <= tol.distance, "no-motion-after-stop",
          f"after Stop, MoveForward reported {late.status.value} and moved "
          f"{_moved(out.pose, late.pose):.3f} m; expected episode_over in place")


def check_restart(robot: Robot, tol: Tolerances) -> None:
    """A second episode starts at the odometry origin again."""
    again = _pose(robot.reset(), "reset-returns-pose", "reset()")
    _rule(math.hypot(again.x, again.y) <= tol.origin and abs(_wrap(again.theta)) <= tol.angle,
          "reset-restarts-at-origin", f"the second reset() returned {again}")


def check_determinism(robot: Robot, first: Views) -> None:
    """A simulator's reset restores its world: the first observation after a reset equals
    ``first``, the one after the first reset. (A real robot is not where it started:
    skip this check for one.)"""
    robot.reset()
    again = robot.observe()
    _rule(again == first, "same-reset-same-observation",
          "the first observation after a reset differs from the one after the first reset "
          f"({_difference(first, again)}); a simulator must be deterministic given its seed")


def _difference(a: Views, b: Views) -> str:
    if a.pose != b.pose:
        return f"pose {a.pose} vs {b.pose}"
    for va, vb in zip(a.views, b.views, strict=False):
        for name in ("detections", "free", "rgb_png", "yaw"):
            if getattr(va, name) != getattr(vb, name):
                return f"the {va.direction.value} view's {name}"
    return "turns used" if a.turns_used != b.turns_used else "the views"


def check_context_manager(robot: Robot) -> None:
    """``with robot:`` returns the robot and closes it; ``close()`` is idempotent."""
    entered = robot.__enter__()
    _rule(entered is robot, "context-manager-returns-robot",
          f"__enter__ returned {type(entered).__name__}, not the robot")
    robot.__exit__(None, None, None)
    try:
        robot.close()
    except Exception as exc:
        raise RobotCheckError("close-is-idempotent",
                              f"a second close() raised {type(exc).__name__}: {exc}") from exc


def check_robot(
    robot: Robot,
    *,
    distance_tolerance: float | None = None,
    angle_tolerance_deg: float = 3.0,
    origin_tolerance: float | None = None,
    deterministic: bool = True,
    close: bool = True,
) -> CheckReport:
    """Check ``robot`` against the Robot contract, composing the checks above; raise
    RobotCheckError on the first broken rule. ``distance_tolerance`` defaults to 10 % of
    ``step_m``; poses are compared in the robot's own odometry frame.
    ``deterministic=False`` skips the determinism check (real robots); ``close=False``
    leaves the robot open."""
    step = check_protocol(robot)
    dist_tol = 0.1 * step if distance_tolerance is None else distance_tolerance
    tol = Tolerances(distance=dist_tol,
                     origin=dist_tol if origin_tolerance is None else origin_tolerance,
                     angle=math.radians(angle_tolerance_deg))
    check_reset(robot, tol)
    views = check_observe(robot, tol)
    forward, along = check_forward(robot, step, tol)
    notes = [] if forward.status is OutcomeStatus.MOVED else \
        ["MoveForward was blocked: the step length was not measured"]
    turns = check_turns(robot, tol)
    check_stop(robot, tol)
    check_restart(robot, tol)
    if deterministic:
        check_determinism(robot, views)
    if close:
        check_context_manager(robot)
    return CheckReport(step_m=step, forward_status=forward.status.value,
                       forward_m=along, turn_left_deg=turns[Action.TURN_LEFT],
                       turn_right_deg=turns[Action.TURN_RIGHT],
                       view_turns=views.turns_used, notes=notes)
