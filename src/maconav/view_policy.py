"""When the Master takes a panorama and when the front view is enough (DESIGN.md, Robot).

A panorama (four cardinal views) is free in simulation but costs four in-place turns on
a robot with one forward camera. A :class:`ViewPolicy` decides, before each perception,
which capture to ask the robot for:

- ``every-step``: a panorama at every step (the simulation default: today's results);
- ``on-demand``: a panorama at the start of a subtask, after a blocked or vetoed
  action, when a candidate for the subtask's landmark has come near, when a
  neighbouring cell of the pose is still unknown to the map (the next plan may need
  a direction no view has shown), and every ``every_k`` actions; otherwise the
  front view only (``robot.observe_front()``, no turn).

``auto`` (``MasterConfig.view_policy``'s default) is on-demand on a robot whose panorama costs turns
(``robot.panorama_turns > 0``) and every-step otherwise.

>>> policy = make_view_policy("every-step")
>>> policy.name
'every-step'
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Literal, Protocol

from maconav.map import CellStatus, GeoTopoMap
from maconav.robots.base import FrontViewRobot, RobotError
from maconav.types import OutcomeStatus, Views

if TYPE_CHECKING:
    from maconav.master import EpisodeState
    from maconav.robots.base import Robot

PolicyName = Literal["every-step", "on-demand"]


#: ``MasterConfig.view_policy``: auto is on-demand where a panorama costs turns
PolicySetting = Literal["auto", "every-step", "on-demand"]


class ViewPolicy(Protocol):
    """Chooses and takes the capture of one perception; counts what it took."""

    name: str
    panoramas: int
    front_views: int

    def capture(self, robot: Robot, state: EpisodeState, world: GeoTopoMap | None) -> Views:
        """The views for this perception (a panorama or the front view); ``world`` is
        the executor's map, None when it keeps none (the map triggers then never fire)."""


class EveryStep:
    """A panorama at every perception."""

    name = "every-step"

    def __init__(self) -> None:
        self.panoramas = 0
        self.front_views = 0

    def capture(self, robot: Robot, state: EpisodeState, world: GeoTopoMap | None) -> Views:
        self.panoramas += 1
        return robot.observe()


class OnDemand:
    """A panorama when one of the triggers fires, else the front view (see the module)."""

    name = "on-demand"

    def __init__(self, every_k: int = 10, near_steps: float = 2.0) -> None:
        self.every_k = every_k
        self.near_steps = near_steps
        self.panoramas = 0
        self.front_views = 0
        #: panoramas taken per trigger
        self.reasons: dict[str, int] = {}
        self._last_t: int | None = None
        self._started: set[int | None] = set()
        self._near_seen: set[tuple[int, int]] = set()

    def trigger(self, state: EpisodeState, world: GeoTopoMap | None) -> str | None:
        """Why this perception needs a panorama, or None when the front view will do."""
        focus = state.focus.index if state.focus is not None else None
        if self._last_t is None or focus not in self._started:
            return "subtask start"
        if state.outcome is not None and state.outcome.status is OutcomeStatus.BLOCKED:
            return "blocked"
        if any(r.kind == "veto" for r in state.reflections):
            return "vetoed"
        if state.actions - self._last_t >= self.every_k:
            return f"every {self.every_k}"
        if world is None:
            return None
        if self._candidate_near(state, world):
            return "candidate near"
        if state.outcome is not None and self._unseen_neighbour(state, world):
            return "unseen direction"
        return None

    def capture(self, robot: Robot, state: EpisodeState, world: GeoTopoMap | None) -> Views:
        reason = self.trigger(state, world)
        self._started.add(state.focus.index if state.focus is not None else None)
        if reason is None:
            self.front_views += 1
            return self._front(robot)
        self.panoramas += 1
        self.reasons[reason] = self.reasons.get(reason, 0) + 1
        self._last_t = state.actions
        return robot.observe()

    @staticmethod
    def _front(robot: Robot) -> Views:
        assert isinstance(robot, FrontViewRobot)  # make_view_policy checked it
        return robot.observe_front()

    def _candidate_near(self, state: EpisodeState, world: GeoTopoMap) -> bool:
        """A landmark fitting the focused subtask within ``near_steps`` δ, not yet seen
        near in a panorama (each candidate cell triggers once)."""
        if state.focus is None or state.description is None:
            return False
        spec = state.focus.landmark
        fresh = False
        for lm in state.description.landmarks:
            if lm.distance <= self.near_steps * world.step + 1e-9 and \
                    spec.matches(lm.label, lm.color, lm.state):
                cell = world.snap(lm.x, lm.y)
                fresh |= cell not in self._near_seen
                self._near_seen.add(cell)
        return fresh

    @staticmethod
    def _unseen_neighbour(state: EpisodeState, world: GeoTopoMap) -> bool:
        """A quadrature neighbour of the present pose that no view has shown yet."""
        assert state.outcome is not None
        for x, y in world.candidates(state.outcome.pose).values():
            v = world.find_vertex(x, y)
            if v is None or world.status(v) is CellStatus.UNKNOWN:
                return True
        return False


def make_view_policy(setting: PolicySetting = "auto", robot: Robot | None = None, *,
                     every_k: int = 10, near_steps: float = 2.0) -> ViewPolicy:
    """A fresh policy (one per episode); ``auto`` asks ``robot`` what a panorama costs
    (``panorama_turns``, 0 when it does not say)."""
    name = setting
    if name == "auto":
        turns = getattr(robot, "panorama_turns", 0) if robot is not None else 0
        name = "on-demand" if turns > 0 else "every-step"
    if name == "every-step":
        return EveryStep()
    if robot is not None and not isinstance(robot, FrontViewRobot):
        raise RobotError(f"the on-demand view policy needs {type(robot).__name__}."
                        "observe_front(); use --view-policy every-step")
    return OnDemand(every_k, near_steps)


__all__ = ["EveryStep", "OnDemand", "PolicyName", "PolicySetting", "ViewPolicy",
           "make_view_policy"]
