"""Rule-based local reflection R_local(a_t, O_t, M_t, s_current).

Before an action: flag a MoveForward into a direction the description reports
as blocked, and any memory risk alert. After it: flag an outcome that differs
from the expectation (no motion when motion was expected).

>>> from maconav.types import Action, ActionProposal, OutcomeStatus, ActionOutcome, Pose
>>> p = ActionProposal(action=Action.MOVE_FORWARD, expected=OutcomeStatus.MOVED, reason="")
>>> o = ActionOutcome(action=Action.MOVE_FORWARD, status=OutcomeStatus.BLOCKED,
...                   pose=Pose(x=0, y=0, theta=0))
>>> RuleBasedLocalReflector().post_check(p, o, t=0).flagged
True
"""

from __future__ import annotations

from maconav.types import (
    Action,
    ActionOutcome,
    ActionProposal,
    Direction,
    OutcomeStatus,
    ReflectionEvent,
    RiskAlert,
    SceneDescription,
    Subtask,
)


class RuleBasedLocalReflector:
    """Consistency checks between the proposal, the description, memory and the outcome."""

    def pre_check(
        self,
        proposal: ActionProposal,
        description: SceneDescription,
        subtask: Subtask,
        risk: RiskAlert | None,
        t: int,
    ) -> ReflectionEvent:
        if (proposal.action is Action.MOVE_FORWARD and proposal.expected is OutcomeStatus.MOVED
                and not description.traversable.get(Direction.FRONT, True)):
            return ReflectionEvent(t=t, kind="pre_check", flagged=True, action=proposal.action,
                                   detail="MoveForward into a direction reported as blocked")
        if risk is not None:
            return ReflectionEvent(t=t, kind="pre_check", flagged=True, action=proposal.action,
                                   detail=f"risk {risk.similarity:.2f} ({risk.experience_id}): "
                                          f"{risk.advice}")
        return ReflectionEvent(t=t, kind="pre_check", flagged=False, action=proposal.action,
                               detail="consistent with the description")

    def post_check(self, proposal: ActionProposal, outcome: ActionOutcome,
                   t: int) -> ReflectionEvent:
        flagged = outcome.status is not proposal.expected
        detail = (f"expected {proposal.expected.value}, got {outcome.status.value}"
                  if flagged else f"{outcome.status.value} as expected")
        return ReflectionEvent(t=t, kind="post_check", flagged=flagged, action=proposal.action,
                               detail=detail)
