"""Robot adapters. Import the MiniGrid one from ``maconav.robots.minigrid`` (needs ``[sim]``)."""

from maconav.robots.base import Robot, RobotError

__all__ = ["Robot", "RobotError"]
