"""Factories for ``--agents`` in tests (importable by name, also in worker processes)."""

from __future__ import annotations

from collections.abc import Sequence

from maconav.config import RunConfig
from maconav.types import (
    Action,
    ActionProposal,
    Direction,
    OutcomeStatus,
    Pose,
    SceneDescription,
    StepRecord,
    Subtask,
)


def nothing(config: RunConfig) -> dict[str, object]:
    return {}


def broken_executor(config: RunConfig) -> dict[str, object]:
    return {"executor": object()}


def unknown_role(config: RunConfig) -> dict[str, object]:
    return {"navigator": object()}


class Wanderer:
    """A whole executor in a dozen lines: forward until blocked, then turn left."""

    def reset(self, pose: Pose) -> None:
        self.blocked = False

    def update_map(self, pose: Pose, description: SceneDescription, t: int) -> None:
        self.blocked = not description.traversable.get(Direction.FRONT, True)

    def decide(self, subtask: Subtask, description: SceneDescription,
               history: Sequence[StepRecord]) -> ActionProposal:
        if self.blocked:
            return ActionProposal(action=Action.TURN_LEFT, expected=OutcomeStatus.TURNED,
                                  reason="blocked ahead")
        return ActionProposal(action=Action.MOVE_FORWARD, expected=OutcomeStatus.MOVED,
                              reason="wander")


def wanderer(config: RunConfig) -> dict[str, object]:
    return {"executor": Wanderer()}
