"""NavGPT-style single agent (Zhou et al., 2023): one model call per step, no map.

Each step the model reads the instruction, the current observation in words (what each
of the four views shows: landmarks with distance and bearing, whether the way is open,
what is directly in front) and the history of earlier steps (observation summary,
thought, action and its outcome; the last ``history`` of them). It answers a thought
and one action. There is no map and no planner: progress lives in the thoughts.

The rule counterpart is one monolithic reactive policy, on what is in view and the
history of poses, with no map. It keeps the instruction's targets in order; a target in
view is approached (turn towards it, step forward) and, once next to it, faced; when it
is in the cell in front the next target becomes current, and after the last one it
stops. With no target in view it heads through the door in view it has passed least
often, or, with no door in view, the least visited way. Every step goes to the open
neighbouring cell that minimises the distance to where it is heading plus the times the
robot stood there (so a dead end is left, not revisited for ever); ties go straight on
first, and a turn is never undone at once.

>>> from maconav.types import Pose
>>> offset(Pose(x=0, y=0, theta=math.pi / 2), 1.0, 2.0, 1.0)  # 1 ahead, 2 to the right
(1, -2)
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

from maconav.agents.baselines.base import EpisodeLog
from maconav.agents.baselines.common import (
    Baseline,
    Move,
    ThoughtAnswer,
    front_text,
    landmark_phrase,
    matching,
)
from maconav.agents.llm.prompts import bullets, heading, load_prompt, point
from maconav.llm.types import Message
from maconav.map import HEADINGS, snap, turn_towards
from maconav.types import (
    Action,
    ActionOutcome,
    Direction,
    Landmark,
    Pose,
    SceneDescription,
    StepRecord,
)
from maconav.vocabulary import is_door

#: The order views are described in, and ties broken in when exploring.
_VIEWS = (Direction.FRONT, Direction.LEFT, Direction.RIGHT, Direction.BACK)
_TURN = {Direction.LEFT: Action.TURN_LEFT, Direction.RIGHT: Action.TURN_RIGHT}
_UNDO = {Action.TURN_LEFT: Action.TURN_RIGHT, Action.TURN_RIGHT: Action.TURN_LEFT}
_PER_VIEW = 6
_IN_SUMMARY = 4


class StepAnswer(ThoughtAnswer):
    action: Literal["MoveForward", "TurnLeft", "TurnRight", "Stop"]


@dataclass
class Entry:
    """One step of the history, as the prompt shows it."""

    t: int
    where: str
    seen: str
    thought: str
    action: Action
    outcome: str = ""

    def line(self) -> str:
        return (f"t={self.t} at {self.where}: saw {self.seen}; thought: {self.thought}; "
                f"action: {self.action.value} → {self.outcome}")


def offset(pose: Pose, step: float, x: float, y: float) -> tuple[int, int]:
    """(ahead, to the left) of the point (x, y) from ``pose``, in whole steps."""
    dx, dy = (x - pose.x) / step, (y - pose.y) / step
    c, s = math.cos(pose.theta), math.sin(pose.theta)
    return round(dx * c + dy * s) + 0, round(-dx * s + dy * c) + 0


def sector(bearing: float) -> Direction:
    """The view a bearing (radians, counter-clockwise from the heading) falls in."""
    degrees = math.degrees(bearing)
    if abs(degrees) <= 45:
        return Direction.FRONT
    if 45 < degrees <= 135:
        return Direction.LEFT
    if -135 <= degrees < -45:
        return Direction.RIGHT
    return Direction.BACK


def _seen(lm: Landmark) -> str:
    return f"{landmark_phrase(lm)} {lm.distance:.1f} m at {math.degrees(lm.bearing):+.0f}°"


def observation_text(description: SceneDescription, step: float) -> str:
    """The four views in words, and what is directly in front."""
    by_view: dict[Direction, list[str]] = {d: [] for d in _VIEWS}
    for lm in sorted(description.landmarks, key=lambda lm: (lm.distance, lm.x, lm.y)):
        by_view[sector(lm.bearing)].append(_seen(lm))
    lines = [f"{d.value}: {'open' if description.traversable.get(d) else 'blocked'}; "
             f"sees {', '.join(by_view[d][:_PER_VIEW]) or 'no landmarks'}" for d in _VIEWS]
    return bullets([*lines, f"directly in front: {front_text(description, step)}"])


def observation_summary(description: SceneDescription) -> str:
    """A short form of the observation for the history."""
    ways = ", ".join(d.value for d in _VIEWS if description.traversable.get(d)) or "none"
    near = sorted(description.landmarks, key=lambda lm: (lm.distance, lm.x, lm.y))
    seen = ", ".join(f"{landmark_phrase(lm)} ({sector(lm.bearing).value} {lm.distance:.1f} m)"
                     for lm in near[:_IN_SUMMARY]) or "no landmarks"
    return f"{seen}; open: {ways}"


class NavGPT(Baseline):
    """The NavGPT-style agent; its rule counterpart without a backend."""

    role = "navgpt"
    #: how many earlier steps the prompt shows
    history = 12
    entries: list[Entry]

    def reset(self, pose: Pose) -> None:
        self.entries = []

    def decide(self, description: SceneDescription, log: EpisodeLog) -> Move:
        t = len(log.steps)
        rules = self.rules(description, log.steps)
        answer, agent = self.brain.ask(lambda: self.messages(description, t), StepAnswer, rules)
        action = Action(answer.action)
        pose = description.pose
        self.entries.append(Entry(t, f"{point(pose.x, pose.y)} facing {heading(pose)}",
                                  observation_summary(description), answer.thought, action))
        if action is Action.STOP:
            return self.stop(answer.thought, agent)
        return Move(action, answer.thought, agent)

    def after(self, move: Move, outcome: ActionOutcome) -> None:
        self.entries[-1].outcome = outcome.status.value

    def messages(self, description: SceneDescription, t: int) -> list[Message]:
        """The step's prompt (public so that tests and tools can read it)."""
        pose = description.pose
        return load_prompt("baseline_navgpt").render(
            instruction=self.targets.instruction, t=t,
            history=bullets((e.line() for e in self.entries[-self.history:]),
                            empty="none: this is the first step"),
            position=point(pose.x, pose.y), heading=heading(pose),
            observation=observation_text(description, self.step))

    # -- the rule counterpart ------------------------------------------------------------

    def rules(self, description: SceneDescription, steps: Sequence[StepRecord]) -> StepAnswer:
        spec = self.targets.current
        if spec is None:
            return StepAnswer(thought="every target of the instruction is reached",
                              action=Action.STOP.value)
        visits = Counter(snap(s.pose.x, s.pose.y, self.step) for s in steps)
        last = steps[-1].action if steps else None
        seen = matching(spec, description.landmarks)
        if seen:
            target = min(seen, key=lambda lm: (lm.distance, lm.x, lm.y))
            return StepAnswer(thought=f"the {spec.phrase()} is in view, "
                                      f"{target.distance:.1f} m away: heading for it",
                              action=self._towards(description, visits, last, target).value)
        here = snap(description.pose.x, description.pose.y, self.step)
        doors = [lm for lm in description.landmarks
                 if is_door(lm.label) and snap(lm.x, lm.y, self.step) != here]
        if doors:
            door = min(doors, key=lambda lm: (visits[snap(lm.x, lm.y, self.step)],
                                              lm.distance, lm.x, lm.y))
            passed = visits[snap(door.x, door.y, self.step)]
            return StepAnswer(thought=f"no {spec.phrase()} in view: through the "
                                      f"{landmark_phrase(door)} (steps in it so far: {passed})",
                              action=self._towards(description, visits, last, door).value)
        return StepAnswer(thought=f"no {spec.phrase()} in view: the least visited open way",
                          action=self._towards(description, visits, last, None).value)

    def _towards(self, description: SceneDescription, visits: Counter[tuple[int, int]],
                 last: Action | None, goal: Landmark | None) -> Action:
        """Face ``goal`` when it is next to the robot (unless it is a door, which is
        entered); else step, or turn, to the open neighbouring cell that minimises its
        distance to the goal (in steps) plus the times the robot stood there. Ties go
        straight on first; the last turn is never undone at once."""
        pose = description.pose
        i, j = snap(pose.x, pose.y, self.step)
        cell = None if goal is None else snap(goal.x, goal.y, self.step)
        if goal is not None and cell is not None and not is_door(goal.label) \
                and abs(cell[0] - i) + abs(cell[1] - j) == 1:
            return turn_towards(pose.heading_index(), HEADINGS.index((cell[0] - i,
                                                                      cell[1] - j)))
        options = []
        for order, d in enumerate(_VIEWS):
            if description.traversable.get(d):
                yaw = pose.theta + d.yaw_offset
                near = snap(pose.x + self.step * math.cos(yaw),
                            pose.y + self.step * math.sin(yaw), self.step)
                gap = abs(cell[0] - near[0]) + abs(cell[1] - near[1]) if cell else 0
                options.append((gap + visits[near], order, d))
        chosen = min(options)[2] if options else Direction.BACK
        if chosen is Direction.FRONT:
            return Action.MOVE_FORWARD
        action = _TURN.get(chosen) or self._turn_round(last)
        if _UNDO.get(action) == last:
            return Action.MOVE_FORWARD if description.traversable.get(Direction.FRONT) \
                else self._turn_round(last)
        return action

    @staticmethod
    def _turn_round(last: Action | None) -> Action:
        """Keep turning the way the last turn went (left if it was no turn)."""
        return Action.TURN_RIGHT if last is Action.TURN_RIGHT else Action.TURN_LEFT


#: The registry's entry point, ``build(step, backend=None, ledger=None, max_reasks=2,
#: decoding=None, budget=None)``: the NavGPT baseline on ``backend``; without one, its rule
#: counterpart.
build = NavGPT
