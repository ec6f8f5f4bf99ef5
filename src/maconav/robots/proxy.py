"""What the agents are handed: the Robot protocol of an adapter, and nothing else.

An adapter object carries more than a real robot offers (the MiniGrid one holds the
simulator and the judge); the harness wraps it in a :class:`RobotProxy` before any agent
sees it, so ground truth is out of the agents' reach rather than merely unused.

>>> from maconav.tasks.suites import get_suite
>>> with get_suite("chain-3").make_robot(0) as robot:
...     agents_see = RobotProxy(robot)
...     pose = agents_see.reset()
...     hasattr(agents_see, "judge"), hasattr(agents_see, "env"), agents_see.step_m
(False, False, 1.0)
"""

from __future__ import annotations

from maconav.robots.base import FrontViewRobot, Robot
from maconav.types import Action, ActionOutcome, Pose, Views


class RobotProxy:
    """Forwards the Robot protocol (``step_m``, reset, pose, observe, execute, close) to
    ``robot``; no other attribute of ``robot`` is reachable through it."""

    __slots__ = ("__robot", "panorama_turns", "step_m")

    def __init__(self, robot: Robot) -> None:
        self.__robot = robot
        self.step_m = robot.step_m
        #: in-place turns a panorama costs (what the view policy weighs; 0 if not said)
        self.panorama_turns: int = getattr(robot, "panorama_turns", 0)

    @staticmethod
    def of(robot: Robot) -> RobotProxy:
        """The proxy for ``robot``: with ``observe_front`` when the robot has it."""
        return FrontViewProxy(robot) if isinstance(robot, FrontViewRobot) else RobotProxy(robot)

    def _inner(self) -> Robot:
        return self.__robot

    def reset(self) -> Pose:
        return self.__robot.reset()

    def pose(self) -> Pose:
        return self.__robot.pose()

    def observe(self) -> Views:
        return self.__robot.observe()

    def execute(self, action: Action) -> ActionOutcome:
        return self.__robot.execute(action)

    def close(self) -> None:
        self.__robot.close()

    def __enter__(self) -> RobotProxy:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"RobotProxy({type(self.__robot).__name__})"


class FrontViewProxy(RobotProxy):
    """A proxy that also forwards ``observe_front`` (the on-demand view policy's capture)."""

    __slots__ = ()

    def observe_front(self) -> Views:
        inner = self._inner()
        assert isinstance(inner, FrontViewRobot)
        return inner.observe_front()
