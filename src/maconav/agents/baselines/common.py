"""What the three baselines share: the instruction's targets, the episode loop with its
rule-based fall-back, and, for the two that keep a map, the semantic map, goals on it and
walking there with the discrete actions.

Every baseline perceives through :class:`~maconav.agents.observer.SemanticObserver`
(the shared observation interface: four views in, a scene description out), acts with
the four discrete actions, and books its model calls under its own role name. Without a
backend the same loop runs on its rule brain alone.

>>> targets = Targets("go to the red ball, then go to the blue key")
>>> [s.landmark.phrase() for s in targets.subtasks], targets.current.phrase()
(['red ball', 'blue key'], 'red ball')
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from typing import Annotated, Literal, TypeVar

from pydantic import BaseModel, Field

from maconav.agents.baselines.base import EpisodeLog
from maconav.agents.llm.asking import Asker, Check
from maconav.agents.llm.schemas import Answer
from maconav.agents.observer import SemanticObserver
from maconav.agents.planner import front_point, split_instruction
from maconav.llm.accounting import CallLedger
from maconav.llm.backend import LLMBackend
from maconav.llm.types import Decoding, Message
from maconav.map import HEADINGS, CellStatus, GeoTopoMap, LandmarkSighting, turn_towards
from maconav.master import MasterConfig
from maconav.robots.base import Robot
from maconav.types import (
    Action,
    ActionOutcome,
    Direction,
    EpisodeRecord,
    Landmark,
    LandmarkSpec,
    OutcomeStatus,
    Phase,
    Plan,
    Pose,
    SceneDescription,
    Subtask,
    TraceEvent,
)

T = TypeVar("T", bound=BaseModel)

#: How many frontier regions a prompt offers (the nearest ones).
FRONTIER_OPTIONS = 6

Thought = Annotated[str, Field(max_length=400,
                                description="your reasoning, in at most 400 characters")]


class ThoughtAnswer(Answer):
    """Every baseline's answer starts with the model's reasoning."""

    thought: Thought


# --------------------------------------------------------------------------- targets


def landmark_phrase(lm: Landmark | LandmarkSighting) -> str:
    """E.g. ``closed red door`` or ``grey box``."""
    return " ".join(w for w in (lm.state, lm.color, lm.label) if w)


def matching(spec: LandmarkSpec, landmarks: Sequence[Landmark]) -> list[Landmark]:
    return [lm for lm in landmarks if spec.accepts(lm.label, lm.color, lm.x, lm.y, lm.state)]


def in_front(description: SceneDescription, step: float) -> list[Landmark]:
    """The landmarks in the cell directly in front of the robot (adjacent, faced)."""
    fx, fy = front_point(description.pose, step)
    return [lm for lm in description.landmarks if math.hypot(lm.x - fx, lm.y - fy) < step / 2]


def front_text(description: SceneDescription, step: float) -> str:
    """What the cell directly in front holds, for a prompt."""
    ahead = in_front(description, step)
    if ahead:
        return ", ".join(landmark_phrase(lm) for lm in ahead) + " (adjacent, faced)"
    return "open floor" if description.traversable.get(Direction.FRONT) else \
        "a wall or an obstacle"


class Targets:
    """The instruction's targets in order (groups flattened) and which one is current.

    A target is reached when a matching landmark is in the cell in front of the robot,
    adjacent and faced (the judge's rule). Rooms and regions are not observable to these
    rules: they count as reached on the way to the next target.
    """

    def __init__(self, instruction: str) -> None:
        self.instruction = instruction
        flat = [(g, text, verb, spec) for g, group in enumerate(split_instruction(instruction))
                for text, verb, spec in group]
        self.subtasks = [Subtask(index=i, text=text, verb=verb, landmark=spec, group=g)
                         for i, (g, text, verb, spec) in enumerate(flat)]
        self.index = 0
        self._skip_unobservable()

    @property
    def plan(self) -> Plan:
        return Plan(instruction=self.instruction, subtasks=self.subtasks)

    @property
    def current(self) -> LandmarkSpec | None:
        return None if self.finished else self.subtasks[self.index].landmark

    @property
    def finished(self) -> bool:
        return self.index >= len(self.subtasks)

    @property
    def done(self) -> list[int]:
        return list(range(self.index))

    def update(self, description: SceneDescription, step: float) -> None:
        """Advance past every target that is now in the cell in front."""
        while (spec := self.current) is not None and matching(spec, in_front(description, step)):
            self.index += 1
            self._skip_unobservable()

    def _skip_unobservable(self) -> None:
        while (spec := self.current) is not None and spec.place is not None \
                and spec.label is None:
            self.index += 1


# --------------------------------------------------------------------------- the loop


@dataclass(frozen=True)
class Move:
    """One action and who chose it; a Stop says whether the agent believes it is done."""

    action: Action
    reason: str
    agent: str
    done: bool = False


class Brain:
    """The model behind a baseline, if any. It is asked under ``role`` and every attempt
    is booked in the ledger; without a backend, or when the model gives no usable answer
    (the Asker books the fall-back), the rule brain's answer stands."""

    def __init__(self, role: str, backend: LLMBackend | None, ledger: CallLedger | None,
                 max_reasks: int, decoding: Decoding | None) -> None:
        self.role = role
        self.rule_agent = f"{role}-rules"
        self.ledger = ledger if ledger is not None else CallLedger()
        self.asker = None if backend is None else Asker(backend, self.ledger, role,
                                                        max_reasks, decoding)

    def ask(self, messages: Callable[[], list[Message]], output: type[T], rules: T,
            check: Check[T] | None = None) -> tuple[T, str]:
        """The model's answer and its role, or ``rules`` and the rule brain's name."""
        if self.asker is None:
            return rules, self.rule_agent
        answer = self.asker.ask(messages(), output, check)
        return (rules, self.rule_agent) if answer is None else (answer, self.role)


class Baseline(ABC):
    """The episode loop the three share: observe, describe, track the targets, decide one
    action, execute it, log it. The budget is the Master's: a base plus so many actions
    per target. A Stop the agent believes in ends the episode DONE; anything else that
    ends it is FAILED, with the reason."""

    role = ""

    def __init__(self, step: float, backend: LLMBackend | None = None,
                 ledger: CallLedger | None = None, max_reasks: int = 2,
                 decoding: Decoding | None = None, budget: MasterConfig | None = None
                 ) -> None:
        """``budget``: the run's step budget (the Master's base and per-target actions)."""
        self.step = step
        self.budget = budget or MasterConfig()
        self.observer = SemanticObserver(step=step)
        self.brain = Brain(self.role, backend, ledger, max_reasks, decoding)
        self.targets = Targets("")

    @abstractmethod
    def reset(self, pose: Pose) -> None:
        """Forget the last episode; the robot starts at ``pose``."""

    @abstractmethod
    def decide(self, description: SceneDescription, log: EpisodeLog) -> Move:
        """The next action (``self.targets`` is up to date with ``description``)."""

    @abstractmethod
    def after(self, move: Move, outcome: ActionOutcome) -> None:
        """Learn from an action's outcome."""

    @property
    def map(self) -> GeoTopoMap | None:
        """The map the agent keeps, if any (its statistics go into every step record)."""
        return None

    def stop(self, reason: str, agent: str) -> Move:
        """Stop. The model stops when it believes it is done; the rules when they are."""
        return Move(Action.STOP, reason, agent,
                    done=agent == self.role or self.targets.finished)

    def run_episode(self, robot: Robot, instruction: str,
                    on_event: Callable[[TraceEvent], None] | None = None) -> EpisodeRecord:
        log = EpisodeLog(instruction, on_event)
        ledger = self.brain.ledger
        first = len(ledger.records)
        self.targets = Targets(instruction)
        log.plan = self.targets.plan if self.targets.subtasks else None
        phase, reason = self._loop(robot, log)
        ledger.step = len(log.steps)
        log.event(Phase.ACTION, phase, self.role, reason)
        log.calls = ledger.records[first:]
        return log.finish(phase, reason, ledger.totals(log.calls))

    def _loop(self, robot: Robot, log: EpisodeLog) -> tuple[Phase, str]:
        if not self.targets.subtasks:
            return Phase.FAILED, "no navigable clause in the instruction"
        self.reset(robot.pose())
        budget = self.budget.max_steps_base + self.budget.max_steps_per_subtask * len(
            self.targets.subtasks)
        while len(log.steps) < budget:
            self.brain.ledger.step = len(log.steps)
            description = self.observer.describe(log.observe(robot), None)
            self.targets.update(description, self.step)
            move = self.decide(description, log)
            outcome = log.timed(partial(robot.execute, move.action))
            log.step(description, move.action, move.reason, outcome, agent=move.agent,
                     map_=self.map)
            self.after(move, outcome)
            if move.action is Action.STOP:
                if move.done:
                    return Phase.DONE, move.reason
                return Phase.FAILED, f"stopped without finishing: {move.reason}"
            if outcome.status is OutcomeStatus.EPISODE_OVER:
                return Phase.FAILED, "the robot reported the episode over"
        return Phase.FAILED, f"step budget of {budget} actions used up"


# --------------------------------------------------------------------------- the map


@dataclass(frozen=True)
class Goal:
    """Where to stand, and which way to face there (towards a landmark) if it matters."""

    vertex: int
    face: int | None = None

    def arrived(self, map_: GeoTopoMap, pose: Pose) -> bool:
        return map_.vertex_at(pose.x, pose.y) == self.vertex and \
            self.face in (None, pose.heading_index())

    def next_action(self, map_: GeoTopoMap, pose: Pose) -> Action | None:
        """The first action of the shortest known way there, the last turn included; None
        once there, or when the map knows no way there."""
        here, heading = map_.vertex_at(pose.x, pose.y), pose.heading_index()
        if here == self.vertex:
            return None if self.face in (None, heading) else turn_towards(heading, self.face)
        path = map_.shortest_path(here, self.vertex)
        if path is None:
            return None
        (i, j), (k, m) = map_.lattice(here), map_.lattice(path[1])
        return turn_towards(heading, HEADINGS.index((k - i, m - j)))


@dataclass(frozen=True)
class Candidate:
    """A place a plan can lead to: up to a landmark (facing it), or a frontier region's
    nearest cell; ``hops`` are the steps of the shortest known way there."""

    kind: Literal["landmark", "frontier"]
    vertex: int
    goal: Goal
    hops: int
    sighting: LandmarkSighting | None = None


class MapMemory:
    """The semantic map of the map-keeping baselines: the poses walked, the cells seen free,
    passable (closed doors) or occupied, and each landmark where it was last seen (a cell
    seen without it forgets it)."""

    def __init__(self, step: float) -> None:
        self.step = step
        self.map = GeoTopoMap(step)

    def record(self, description: SceneDescription, t: int) -> None:
        m, pose = self.map, description.pose
        m.add_pose(pose)
        m.register_candidates(pose)
        observed = []
        for points, status in ((description.free_space, CellStatus.FREE),
                               (description.passable, CellStatus.PASSABLE),
                               (description.obstacles, CellStatus.OCCUPIED)):
            observed += [m.mark(x, y, status) for x, y in points]
        seen = {(m.vertex_at(lm.x, lm.y), lm.label, lm.color) for lm in description.landmarks}
        for v in observed:
            for s in m.landmarks_at(v):
                if (v, s.label, s.color) not in seen:
                    m.remove_landmark(v, s.label, s.color)
        for lm in description.landmarks:
            m.add_landmark(lm.x, lm.y, lm.label, lm.color, lm.state, t)

    def block_ahead(self, pose: Pose) -> None:
        """A MoveForward from ``pose`` was blocked: whatever stopped it fills the cell ahead,
        so no side of that cell can be entered."""
        m = self.map
        i, j = m.lattice(m.vertex_at(pose.x, pose.y))
        di, dj = HEADINGS[pose.heading_index()]
        ahead = m.vertex_at((i + di) * self.step, (j + dj) * self.step)
        ai, aj = m.lattice(ahead)
        for di, dj in HEADINGS:
            m.block(ahead, m.vertex_at((ai + di) * self.step, (aj + dj) * self.step))

    def here(self, pose: Pose) -> int:
        return self.map.vertex_at(pose.x, pose.y)

    def distances(self, pose: Pose) -> dict[int, int]:
        """Steps from the robot to every vertex it knows a way to."""
        return self.map.distances_from(self.here(pose))

    def approach(self, vertex: int, distances: dict[int, int]) -> Goal | None:
        """Going up to the cell ``vertex`` and facing it: from its nearest reachable open
        neighbour (``distances`` from :meth:`distances`); None when none is reachable."""
        m = self.map
        i, j = m.lattice(vertex)
        stands = []
        for h, (di, dj) in enumerate(HEADINGS):
            stand = m.find_vertex((i - di) * self.step, (j - dj) * self.step)
            if stand is not None and stand in distances:
                stands.append((distances[stand], stand, h))
        if not stands:
            return None
        _, stand, h = min(stands)
        return Goal(stand, face=h)

    def candidates(self, pose: Pose) -> list[Candidate]:
        """Every landmark the robot can go up to and is not facing yet, nearest first, then
        the nearest cell of each of the nearest frontier regions (4-connected frontier
        cells; the robot's own cell is none)."""
        m, here = self.map, self.here(pose)
        distances = m.distances_from(here)
        out = []
        for s in m.landmarks():
            goal = self.approach(s.vertex, distances)
            if goal is not None and not goal.arrived(m, pose):
                out.append(Candidate("landmark", s.vertex, goal, distances[goal.vertex], s))
        out.sort(key=lambda c: (c.hops, c.vertex))
        frontier = {m.lattice(v): v for v in m.frontiers() if v != here}
        grouped: set[int] = set()
        nearest = []
        for start in sorted(frontier.values()):
            if start in grouped:
                continue
            region, queue = {start}, [start]
            while queue:
                i, j = m.lattice(queue.pop())
                for di, dj in HEADINGS:
                    u = frontier.get((i + di, j + dj))
                    if u is not None and u not in region:
                        region.add(u)
                        queue.append(u)
            grouped |= region
            reachable = sorted((distances[v], v) for v in region if v in distances)
            if reachable:
                nearest.append(reachable[0])
        out += [Candidate("frontier", v, Goal(v), hops)
                for hops, v in sorted(nearest)[:FRONTIER_OPTIONS]]
        return out

    def ranked(self, candidates: Sequence[Candidate], spec: LandmarkSpec) -> list[Candidate]:
        """The rule's preferences: the landmarks that fit ``spec``, then the frontiers,
        nearest first."""
        fits = [c for c in candidates if c.sighting is not None and spec.accepts(
            c.sighting.label, c.sighting.color, *self.map.position(c.vertex), c.sighting.state)]
        return fits + [c for c in candidates if c.kind == "frontier"]


@dataclass
class Leg:
    """One high-level plan being carried out: walking to ``goal``, for at most ``limit``
    actions; an exploring leg is over once its goal borders nothing unknown."""

    text: str
    goal: Goal
    agent: str
    limit: int
    explore: bool = False
    taken: int = 0
    outcome: str | None = None

    def next_action(self, map_: GeoTopoMap, pose: Pose) -> Action | None:
        """The leg's next action, or None once it is over (``outcome`` says how)."""
        if self.outcome is None:
            if self.taken >= self.limit:
                self.outcome = f"interrupted after {self.taken} actions"
            elif self.explore and self.goal.vertex not in map_.frontiers():
                self.outcome = "explored"
            elif (action := self.goal.next_action(map_, pose)) is not None:
                self.taken += 1
                return action
            else:
                self.outcome = "arrived" if self.goal.arrived(map_, pose) else \
                    "failed: no known way there"
        return None


class MapBaseline(Baseline):
    """A baseline that keeps the semantic map and carries out high-level plans: it chooses
    one (one model call) whenever the last one is over, and walks it with the discrete
    actions; a blocked step marks the map and ends the plan."""

    def reset(self, pose: Pose) -> None:
        self.memory = MapMemory(self.step)
        self.legs: list[Leg] = []

    @property
    def map(self) -> GeoTopoMap:
        return self.memory.map

    @abstractmethod
    def choose(self, description: SceneDescription, log: EpisodeLog) -> Leg | Move:
        """The next plan (one with a first action), or a Stop."""

    def decide(self, description: SceneDescription, log: EpisodeLog) -> Move:
        self.memory.record(description, len(log.steps))
        pose = description.pose
        action = self.legs[-1].next_action(self.map, pose) if self.legs else None
        if action is None:
            chosen = self.choose(description, log)
            if isinstance(chosen, Move):
                return chosen
            self.legs.append(chosen)
            action = chosen.next_action(self.map, pose)
            assert action is not None, "only plans with a first action are chosen"
        return Move(action, self.legs[-1].text, self.legs[-1].agent)

    def after(self, move: Move, outcome: ActionOutcome) -> None:
        if move.action is Action.MOVE_FORWARD and outcome.status is OutcomeStatus.BLOCKED:
            self.memory.block_ahead(outcome.pose)
            if self.legs and self.legs[-1].outcome is None:
                self.legs[-1].outcome = "failed: blocked"

    def decided(self, log: EpisodeLog, answer: BaseModel, agent: str) -> None:
        """Trace a plan decision: the answer as JSON, and who gave it."""
        log.event(Phase.PLANNING, Phase.ACTION, agent, answer.model_dump_json())
