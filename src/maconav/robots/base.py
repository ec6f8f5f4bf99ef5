"""The Robot contract every adapter implements (MiniGrid, Limo, rosbridge, yours).

A robot exposes only what a real one has: its own odometry pose, four views
captured in place, and the outcome of its own actions. Optional extras: the front
view alone (``observe_front``, :class:`FrontViewRobot`) for the on-demand view
policy, and ``panorama_turns``, the in-place turns a four-view capture costs (absent
means 0, a free capture). Ground truth, if an
adapter has any, lives on a separate judge object that agents never see.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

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
