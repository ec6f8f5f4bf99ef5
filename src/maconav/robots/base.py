"""The Robot contract every adapter implements (MiniGrid, Limo, rosbridge, yours).

A robot exposes only what a real one has: its own odometry pose, four views
captured in place, and the outcome of its own actions. Optional extras: the front
view alone (``observe_front``, :class:`FrontViewRobot`) for the on-demand view
policy, and ``panorama_turns``, the in-place turns a four-view capture costs (absent
means 0, a free capture). Ground truth, if an
adapter has any, lives on a separate judge object that agents never see.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Protocol, TypeVar, runtime_checkable

from maconav.types import Action, ActionOutcome, Pose, Views


class RobotError(RuntimeError):
    """The robot cannot do what was asked (not reset, disconnected, unsupported)."""


@runtime_checkable
class Robot(Protocol):
    """Reset, sense, act, close. Use as a context manager so ``close()`` always runs."""

    step_m: float
    """δ: the distance one MoveForward covers, metres."""

    def reset(self) -> Pose: ...

    def pose(self) -> Pose: ...

    def observe(self) -> Views: ...

    def execute(self, action: Action) -> ActionOutcome: ...

    def close(self) -> None: ...

    def __enter__(self) -> Robot: ...

    def __exit__(self, *exc: object) -> None: ...


@runtime_checkable
class FrontViewRobot(Robot, Protocol):
    """A robot that can also capture the front view alone, without turning: what the
    on-demand view policy needs (every built-in adapter is one)."""

    def observe_front(self) -> Views: ...


_R = TypeVar("_R", bound="RobotBase")


class RobotBase(ABC):
    """The Robot protocol's boilerplate: ``step_m``, an idempotent ``close()``, the context
    manager. Subclasses implement ``reset``, ``pose``, ``observe``, ``execute`` and, if
    they hold anything (a link, a simulator), ``_shutdown`` (called once, by the first
    ``close()``; a real robot must be left stopped).

    >>> class Still(RobotBase):
    ...     def reset(self): return Pose(x=0, y=0, theta=0)
    ...     def pose(self): return Pose(x=0, y=0, theta=0)
    ...     def observe(self): raise RobotError("no camera")
    ...     def execute(self, action): raise RobotError("no wheels")
    >>> with Still(step_m=0.25) as robot:
    ...     robot.closed
    False
    >>> robot.closed, isinstance(robot, Robot)
    (True, True)
    """

    def __init__(self, step_m: float) -> None:
        self.step_m = step_m
        self._closed = False

    @abstractmethod
    def reset(self) -> Pose:
        """Start an episode; the present pose becomes the odometry origin (0, 0, 0)."""

    @abstractmethod
    def pose(self) -> Pose:
        """The odometry pose now."""

    @abstractmethod
    def observe(self) -> Views:
        """Four cardinal views captured in place (no navigation step consumed)."""

    @abstractmethod
    def execute(self, action: Action) -> ActionOutcome:
        """Do one discrete action and say what happened."""

    @property
    def closed(self) -> bool:
        return self._closed

    def close(self) -> None:
        """Release the robot; idempotent."""
        if self._closed:
            return
        self._closed = True
        self._shutdown()

    def _shutdown(self) -> None:  # noqa: B027 - optional hook, deliberately a no-op
        """What the first ``close()`` releases; nothing by default."""

    def __enter__(self: _R) -> _R:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
