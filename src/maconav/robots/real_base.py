"""The Robot protocol over a real base: a link client plus the closed-loop driver.

The serial and rosbridge adapters differ only in their link (how velocities go
out and odometry comes back); everything the Master sees — reset, pose, views,
the discrete actions, view turns, closing — is here once.
"""

from __future__ import annotations

import atexit
import functools
import weakref
from typing import Any

from maconav.robots.base import RobotBase, RobotError
from maconav.robots.motion import ClosedLoopDriver, wrap_angle
from maconav.types import Action, ActionOutcome, OutcomeStatus, Pose, Views

ACKERMANN_REFUSAL = (
    "the Limo is in Ackermann mode, which cannot turn in place: TurnLeft/TurnRight need "
    "four-wheel differential or mecanum mode (switch the mode on the robot, then reset)")


def _close_at_exit(ref: weakref.ref[DrivenRobot]) -> None:
    robot = ref()
    if robot is not None:
        robot.close()


class DrivenRobot(RobotBase):
    """Reset, sense and act through ``client`` and ``driver``; subclasses open the link.

    ``client`` is the link: a :class:`~maconav.robots.motion.MotionBase` that also has
    ``check_health()``, ``reset_pose()``, ``pose()`` and ``close()``.

    Hooks: ``_check_link`` (before a reset), ``_in_ackermann`` (refuse in-place turns),
    ``_stop_link`` (a last zero before the link closes) and ``NO_VIEWS`` (what to do
    when no view source was given).
    """

    NO_VIEWS = "pass view_source=... (anything with capture(robot) -> Views)"

    def __init__(self, client: Any, driver: ClosedLoopDriver, step_m: float,
                 view_source: Any | None) -> None:
        super().__init__(step_m)
        self.client = client
        self.driver = driver
        self.view_source = view_source
        self._reset = False
        self._over = False
        #: view turns spent by ``rotate_for_view`` (camera captures)
        self.view_turns = 0
        self._atexit = functools.partial(_close_at_exit, weakref.ref(self))
        atexit.register(self._atexit)

    # -- the Robot protocol ---------------------------------------------------------------

    def reset(self) -> Pose:
        """Stop, check the base, and make the present pose the odometry origin."""
        self._require_open()
        self._check_link()
        self.client.check_health()
        self.driver.stop()
        pose = self.client.reset_pose()
        self.driver.reset_heading()
        self._reset, self._over = True, False
        return pose

    def pose(self) -> Pose:
        self._require_reset()
        return self.client.pose()

    def observe(self) -> Views:
        """Four cardinal views from the view source (no navigation step consumed)."""
        self._require_reset()
        if self.view_source is None:
            raise RobotError(f"{type(self).__name__} has no view source: {self.NO_VIEWS}")
        views: Views = self.view_source.capture(self)
        if [v.direction.value for v in views.views] != ["front", "right", "back", "left"]:
            raise RobotError("the view source must return front, right, back, left views")
        return views

    def observe_front(self) -> Views:
        """The front view alone, no turn: the view source's ``capture_front(robot)``."""
        self._require_reset()
        if self.view_source is None:
            raise RobotError(f"{type(self).__name__} has no view source: {self.NO_VIEWS}")
        front = getattr(self.view_source, "capture_front", None)
        if not callable(front):
            raise RobotError(f"the view source {type(self.view_source).__name__} has no "
                             "capture_front(robot); use the every-step view policy")
        views: Views = front(self)
        if [v.direction.value for v in views.views] != ["front"]:
            raise RobotError("the view source's capture_front must return the front view")
        return views

    @property
    def panorama_turns(self) -> int:
        """In-place turns a four-view capture costs (the view source's own figure)."""
        return int(getattr(self.view_source, "panorama_turns", 0))

    def execute(self, action: Action) -> ActionOutcome:
        self._require_reset()
        if self._over:
            return ActionOutcome(action=action, status=OutcomeStatus.EPISODE_OVER,
                                 pose=self.client.pose())
        action = Action(action)
        if action is Action.STOP:
            self.driver.stop()
            self._over = True
            status = OutcomeStatus.STOPPED
        elif action in (Action.TURN_LEFT, Action.TURN_RIGHT):
            self._turn(1 if action is Action.TURN_LEFT else -1)
            status = OutcomeStatus.TURNED
        else:
            self.client.check_health()
            status = self.driver.forward().status
        return ActionOutcome(action=action, status=status, pose=self.client.pose())

    def rotate_for_view(self, direction: int) -> None:
        """Turn 90° in place for a camera capture (not a navigation action)."""
        self._require_reset()
        self._turn(direction)
        self.view_turns += 1

    def _shutdown(self) -> None:
        """Always leaves the base stopped (best effort if the link is gone)."""
        atexit.unregister(self._atexit)
        try:
            self._stop_link()
        finally:
            self.client.close()

    @property
    def heading_error_rad(self) -> float:
        """How far the measured yaw is from the driver's absolute target heading."""
        sample = self.client.odometry()
        target = self.driver.target_yaw
        return 0.0 if target is None else wrap_angle(sample.yaw_rad - target)

    # -- hooks ----------------------------------------------------------------------------

    def _check_link(self) -> None:
        """Raise if the link is down (before a reset)."""

    def _in_ackermann(self) -> bool:
        return False

    def _stop_link(self) -> None:
        """A last zero command before the link closes, where the link needs one."""

    # -- internals ------------------------------------------------------------------------

    def _turn(self, direction: int) -> None:
        self.client.check_health()
        if self._in_ackermann():
            raise RobotError(ACKERMANN_REFUSAL)
        self.driver.turn(direction)

    def _require_open(self) -> None:
        if self._closed:
            raise RobotError("the robot is closed")

    def _require_reset(self) -> None:
        self._require_open()
        if not self._reset:
            raise RobotError("reset() the robot first")
