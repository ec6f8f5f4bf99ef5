"""The "simplest direct logic" that replaces a removed part in the ablations (paper §4.3).

Each class is the rule-based agent with one of its parts taken out, and nothing smarter
put in its place:

- :class:`UnorderedPlanner` (no hierarchical decomposition): the instruction's landmarks
  as one unordered group, so the robot takes them in whatever order it meets them;
- :class:`FrontCameraObserver` (no observation agent): the front camera's detections
  passed on, no fusion of the four views;
- :class:`ReactiveExecutor` (no control execution agent): no map and no path planning:
  turn towards a target in view and step forward, otherwise go straight until blocked
  and turn left;
- :class:`LocalMapExecutor` (no geometric map): nothing seen is kept once it is out of
  view; only the path walked stays;
- :class:`GreedyExecutor` (no topological map): no graph search: the goal is the
  nearest one as the crow flies, and each action is the single step that brings the
  robot closest to it;
- :class:`RawLogReflector` (no structured refinement): the post-mortem stores the raw
  steps that went wrong, not distilled (situation, error, cause, correction) tuples.

>>> from maconav.types import Subtask, LandmarkSpec
>>> plan = UnorderedPlanner().decompose("go to the red ball, then go to the blue key", [])
>>> [s.group for s in plan.subtasks]
[0, 0]
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Sequence

from maconav.agents.executor import MapExecutor
from maconav.agents.observer import SemanticObserver
from maconav.agents.planner import RuleBasedPlanner, front_point
from maconav.agents.protocols import Retrieved
from maconav.map import HEADINGS, CellStatus, turn_towards
from maconav.types import (
    Action,
    ActionProposal,
    Direction,
    Experience,
    OutcomeStatus,
    Plan,
    Pose,
    SceneDescription,
    StepRecord,
    Subtask,
    Views,
)

_OPEN = (CellStatus.FREE, CellStatus.PASSABLE)


def _proposal(action: Action, reason: str) -> ActionProposal:
    expected = OutcomeStatus.MOVED if action is Action.MOVE_FORWARD else OutcomeStatus.TURNED
    return ActionProposal(action=action, expected=expected, reason=reason)


class UnorderedPlanner(RuleBasedPlanner):
    """Every subtask in one group: done in any order (verification unchanged)."""

    def decompose(self, instruction: str, hints: Retrieved) -> Plan:
        plan = super().decompose(instruction, hints)
        for subtask in plan.subtasks:
            subtask.group = 0
        return plan


class FrontCameraObserver(SemanticObserver):
    """The front view only: what the other three cameras see is dropped."""

    def describe(self, views: Views, subtask: Subtask | None) -> SceneDescription:
        front = [v for v in views.views if v.direction is Direction.FRONT]
        return super().describe(views.model_copy(update={"views": front}), subtask)


class ReactiveExecutor(MapExecutor):
    """A reactive controller; the map the Master feeds it is never consulted."""

    def choose(self, subtasks: Sequence[Subtask], history: Sequence[StepRecord]) -> Subtask:
        return subtasks[0]

    def decide(self, subtask: Subtask, description: SceneDescription,
               history: Sequence[StepRecord]) -> ActionProposal:
        return self._react(subtask, description, forbidden=None)

    def alternative(self, subtask: Subtask, description: SceneDescription,
                    history: Sequence[StepRecord], vetoed: ActionProposal) -> ActionProposal:
        return self._react(subtask, description, forbidden=vetoed.action)

    def _react(self, subtask: Subtask, description: SceneDescription,
               forbidden: Action | None) -> ActionProposal:
        spec, pose = subtask.landmark, description.pose
        targets = [lm for lm in description.landmarks
                   if spec.accepts(lm.label, lm.color, lm.x, lm.y, lm.state)]
        free_ahead = description.traversable.get(Direction.FRONT, False)
        if targets:
            target = min(targets, key=lambda lm: (lm.distance, lm.x, lm.y))
            fx, fy = front_point(pose, self.step)
            if math.hypot(target.x - fx, target.y - fy) < self.step / 2:
                action = Action.MOVE_FORWARD  # facing it: press on, the verifier sees it
            elif abs(target.bearing) <= math.pi / 4 and free_ahead:
                action = Action.MOVE_FORWARD
            else:
                action = Action.TURN_LEFT if target.bearing > 0 else Action.TURN_RIGHT
            reason = f"the {target.phrase()} is in view; heading for it"
        else:
            action = Action.MOVE_FORWARD if free_ahead else Action.TURN_LEFT
            reason = "no target in view; straight on until blocked, then left"
        if action is forbidden:
            action = Action.TURN_LEFT if forbidden is not Action.TURN_LEFT else Action.TURN_RIGHT
        return _proposal(action, reason)


class LocalMapExecutor(MapExecutor):
    """The map is the path walked plus the current view: the geometry of everything seen
    before (free space, obstacles, landmarks, risks) is forgotten at every step."""

    def reset(self, pose: Pose) -> None:
        super().reset(pose)
        self._walked = self.map.copy()  # the path alone, grown one pose a step

    def update_map(self, pose: Pose, description: SceneDescription, t: int) -> None:
        self._walked.add_pose(pose)
        self.map = self._walked.copy()
        self._risky = {}
        self._evidence = {}
        self._explore_goal = None
        super().update_map(pose, description, t)


class GreedyExecutor(MapExecutor):
    """The geometric map without its graph: no search over connectivity."""

    def choose(self, subtasks: Sequence[Subtask], history: Sequence[StepRecord]) -> Subtask:
        return subtasks[0]

    def _plan_once(self, subtask: Subtask, pose: Pose, forbidden: Action | None
                   ) -> ActionProposal:
        here, heading = self._state(pose)
        hx, hy = self.map.position(here)
        goals = self._goal_states(subtask)
        if (here, heading) in goals and forbidden is not Action.MOVE_FORWARD:
            return ActionProposal(action=Action.MOVE_FORWARD, expected=OutcomeStatus.BLOCKED,
                                  reason=f"facing the {subtask.landmark.phrase()}; press on")
        cells = [self.map.position(v) for v, _ in goals if v != here] or \
            [self.map.position(v) for v in self.map.frontiers() if v != here]
        if not cells:
            return ActionProposal(action=Action.STOP, expected=OutcomeStatus.STOPPED,
                                  reason="nothing left to explore")
        gx, gy = min(cells, key=lambda c: (math.hypot(c[0] - hx, c[1] - hy), c))
        i, j = self.map.lattice(here)
        steps = []
        for h, (di, dj) in enumerate(HEADINGS):
            v = self.map.find_vertex((i + di) * self.step, (j + dj) * self.step)
            if v is None or self.map.status(v) not in _OPEN or self.map.is_blocked(here, v):
                continue
            x, y = self.map.position(v)
            steps.append((math.hypot(gx - x, gy - y), (h - heading) % 4, h))
        if not steps:
            return _proposal(Action.TURN_LEFT, "walled in; turning")
        _, _, wanted = min(steps)
        action = turn_towards(heading, wanted)
        if action is forbidden:
            action = Action.TURN_LEFT if forbidden is not Action.TURN_LEFT else Action.TURN_RIGHT
        return _proposal(action, f"the step closest to ({gx:g}, {gy:g}) as the crow flies")


class RawLogReflector:
    """Stores each step that went wrong (a blocked move) as it was logged: the whole
    scene description as the situation, no cause, no correction."""

    def review(self, history: Sequence[StepRecord], instruction: str,
               outcome: str) -> list[Experience]:
        out = []
        for step in history:
            if step.action is not Action.MOVE_FORWARD or \
                    step.outcome.status is not OutcomeStatus.BLOCKED:
                continue
            text = step.observation.to_text()
            digest = hashlib.blake2b(f"{instruction}|{step.t}|{text}".encode(),
                                     digest_size=8).hexdigest()
            out.append(Experience(
                id=f"log-{digest}", features=text, f_err=f"{step.action.value} blocked",
                a_err=step.action.value, cause="unrefined log entry", a_corr="",
                trajectory=[(step.pose.x, step.pose.y, step.action.value)]))
        return out
