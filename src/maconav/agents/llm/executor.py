"""The LLM executor: a_t = π(s_current, D_t, M_t, H_t) with the model choosing where to go.

A :class:`~maconav.agents.executor.MapExecutor` keeps the map and plans every
path (over (vertex, heading) states, turns and risk penalties included). The
model is shown the map summarised as vertex ids: the options (vertices next to
a mapped target, the nearest frontiers), the landmarks on the map, the risk
alerts memory raised (``note_risk`` and the retrievals logged in H, as the
paper's proactive risk alerts) and the recent history. It picks one offered
vertex with a reason; the ids are an enum of the offered ones, so any other id
is an invalid answer and is re-asked. The map executor then plans the first
action towards the chosen vertex. Its own choice is always offered first, and
choosing it returns its proposal unchanged.

An answer must be grounded: when the subtask's target is on the map (a target stand is
offered), a frontier does not bring the robot closer and is rejected (re-asked, then
the map executor answers). The offered vertices exclude the robot's own (a zero-cost
move is Stop), so a choice always moves it. A reason that copies the prompt's example
explains nothing: the vertex is kept, the reason is not passed on (the call record
notes it).

A progress guard watches where accepted choices lead. A step driven by the model's
choice (not the map executor's own) that reaches no new vertex and brings no target
stand closer is idle; after ``guard_steps`` idle steps on one subtask the model is
asked again with that evidence (the vertices it went through), and after as many more
the subtask is handed to the map executor (booked as ``guarded``). New ground can be
bought dearly too (a model that sends the robot to far frontiers one after the other):
each accepted choice is charged what its way costs beyond the map executor's own, and
``guard_steps`` extra actions on one subtask warn, twice as many hand it over. Either
way a weak model costs a few steps, not the step budget.

``alternative`` (after a veto), ``choose``, ``note_risk`` and ``on_mismatch``
are the map executor's.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

from pydantic import Field, create_model

from maconav.agents.executor import MapExecutor
from maconav.agents.llm.asking import BENCH_AFTER, Asker
from maconav.agents.llm.grounding import COPIED, own_text
from maconav.agents.llm.prompts import bullets, heading, load_prompt, point, step_line, subtask_text
from maconav.agents.llm.schedule import Schedule
from maconav.agents.llm.schemas import Answer, Short, one_of
from maconav.agents.planner import front_point
from maconav.llm.accounting import CallLedger
from maconav.llm.backend import LLMBackend
from maconav.llm.types import Decoding, Message
from maconav.map import GeoTopoMap
from maconav.types import (
    ActionOutcome,
    ActionProposal,
    Pose,
    SceneDescription,
    StepRecord,
    Subtask,
)

State = tuple[int, int]  # (vertex, heading index), as the map executor plans
_FRONTIERS = 5
_LANDMARKS = 6
_HISTORY = 5
_ALERTS = 6


class MoveAnswer(Answer):
    reason: Short
    vertex: int


@lru_cache(maxsize=256)
def move_answer_model(vertices: tuple[int, ...]) -> type[MoveAnswer]:
    """The answer schema when ``vertices`` are offered."""
    return create_model("MoveAnswer", __base__=MoveAnswer,
                        vertex=(one_of(vertices), Field(description="an offered vertex id")))


@dataclass(frozen=True)
class Option:
    """A vertex the robot may head for: the cheapest state there and its cost in actions."""

    vertex: int
    kind: str  # "target" (next to a mapped target, facing it) or "frontier"
    goal: State
    actions: float  # with risk priced in, as the map executor counts


class _Routes:
    """The map executor's routes from one pose, as options a model can choose among."""

    def __init__(self, executor: MapExecutor, subtask: Subtask, pose: Pose) -> None:
        self.executor = executor
        self.routes = executor.routes(subtask, pose)
        self.start = self.routes.start
        self.dist = self.routes.cost
        self.goals = self.routes.goals

    def options(self) -> dict[int, Option]:
        """Every reachable option, by vertex: target stands first, then frontiers, each
        cheapest first. The robot's own vertex is a frontier of nothing (as for the map
        executor) and a zero-cost state is no option: planning to it would be Stop."""
        found: dict[int, Option] = {}
        targets = sorted((self.dist[g], g) for g in self.goals
                         if g in self.dist and g != self.start)
        here = self.start[0]
        frontiers = set(self.executor.map.frontiers()) - {here}
        states = sorted((d, s) for s, d in self.dist.items() if s[0] in frontiers)
        for kind, ranked in (("target", targets), ("frontier", states)):
            for cost, state in ranked:
                if state[0] not in found:
                    found[state[0]] = Option(state[0], kind, state, cost)
        return found

    def proposal(self, option: Option, why: str) -> ActionProposal:
        return self.executor.first_step(self.routes, option.goal, why)


@dataclass(frozen=True)
class _Commitment:
    """A vertex the model chose, for the economy schedule to keep following."""

    subtask: int
    vertex: int
    targets: frozenset[int]


class _Guard:
    """Where the model's accepted choices lead, per subtask (see the module docstring)."""

    def __init__(self) -> None:
        self.visited: set[int] = set()
        self.handed: set[int] = set()
        self.driven = False  # was the last step the model's choice, not the map executor's?
        self._subtask = -1
        self._idle = 0
        self._warned = False
        self._best = math.inf
        self._trail: list[int] = []
        self._excess = 0.0  # actions the model's choices cost beyond the map executor's
        self._costly = False

    @property
    def costly(self) -> bool:
        """Did the excess, not idleness, raise the last alarm?"""
        return self._costly

    def charge(self, extra: float) -> None:
        """The model's accepted choice costs ``extra`` actions more than the map
        executor's own way (nothing when it costs less)."""
        self._excess += max(0.0, extra)

    def observe(self, subtask: int, here: int, nearest: float, steps: int) -> str:
        """Book the step that led here: "" (carry on), "warn" or "hand over"."""
        if subtask != self._subtask:
            self._subtask, self._idle, self._warned, self._best = subtask, 0, False, math.inf
            self._trail, self._excess = [], 0.0
        progress = here not in self.visited or nearest < self._best
        self.visited.add(here)
        self._best = min(self._best, nearest)
        self._trail = [*self._trail, here][-steps:]
        self._costly = self._excess >= steps * (2 if self._warned else 1)
        if not self._costly:
            if progress or not self.driven:
                self._idle = 0 if progress else self._idle
                return ""
            self._idle += 1
            if self._idle < steps:
                return ""
        self._idle = 0
        if self._warned:
            return "hand over"
        self._warned = True
        return "warn"

    def hand_over(self, subtask: int) -> None:
        self.handed.add(subtask)

    def evidence(self) -> str:
        if self._costly:
            return (f"your choices cost {self._excess:.0f} actions more than the nearest "
                    f"ways to new ground or the target")
        trail = " → ".join(f"v{v}" for v in self._trail)
        return (f"{len(self._trail)} steps reached no new vertex and no closer target "
                f"stand ({trail})")


def _move_problem(answer: MoveAnswer, options: dict[int, Option],
                  targets: frozenset[int]) -> str | None:
    """A frontier while a target stand is offered makes no progress."""
    option = options.get(answer.vertex)
    if option is not None and option.kind == "frontier" and targets:
        best = min(targets, key=lambda v: options[v].actions)
        return (f"the target is on the map and v{best} is next to it "
                f"({options[best].actions:.3g} actions); v{answer.vertex} is a frontier, "
                "which does not bring the robot closer")
    return None


class LLMExecutor:
    """Executor protocol over a model; ``fallback`` keeps the map and plans the paths."""

    def __init__(self, backend: LLMBackend, ledger: CallLedger,
                 fallback: MapExecutor | None = None, *, max_reasks: int = 2,
                 schedule: Schedule | str = Schedule.PAPER,
                 decoding: Decoding | None = None, guard_steps: int = 8) -> None:
        if guard_steps < 1:
            raise ValueError(f"guard_steps must be >= 1, got {guard_steps}")
        self.fallback = fallback or MapExecutor()
        self.schedule = Schedule(schedule)
        self.asker = Asker(backend, ledger, "executor", max_reasks, decoding,
                           bench_after=BENCH_AFTER)
        self.guard_steps = guard_steps
        self._reset_state()

    @property
    def map(self) -> GeoTopoMap:
        return self.fallback.map

    def map_view(self) -> GeoTopoMap:
        return self.fallback.map

    def _reset_state(self) -> None:
        self._alerts: dict[int, str] = {}
        self._seen = 0  # history entries already scanned for risk retrievals
        self._commitment: _Commitment | None = None
        self._guard = _Guard()

    # -- delegated to the map executor --------------------------------------------------------

    def reset(self, pose: Pose) -> None:
        self.fallback.reset(pose)
        self._reset_state()

    def update_map(self, pose: Pose, description: SceneDescription, t: int) -> None:
        self.fallback.update_map(pose, description, t)

    def choose(self, subtasks: Sequence[Subtask], history: Sequence[StepRecord]) -> Subtask:
        return self.fallback.choose(subtasks, history)

    def alternative(self, subtask: Subtask, description: SceneDescription,
                    history: Sequence[StepRecord], vetoed: ActionProposal) -> ActionProposal:
        self._commitment = None  # the way there was vetoed: decide afresh next step
        return self.fallback.alternative(subtask, description, history, vetoed)

    def note_risk(self, x: float, y: float, probability: float = 1.0) -> None:
        self._alerts.setdefault(self.map.vertex_at(x, y),
                                f"resembles past failures (p = {probability:.2f})")
        self.fallback.note_risk(x, y, probability)

    def on_mismatch(self, proposal: ActionProposal, outcome: ActionOutcome) -> str:
        self._commitment = None
        return self.fallback.on_mismatch(proposal, outcome)

    # -- deciding -----------------------------------------------------------------------------

    def decide(self, subtask: Subtask, description: SceneDescription,
               history: Sequence[StepRecord]) -> ActionProposal:
        self._scan(history)
        base = self.fallback.decide(subtask, description, history)
        routes = _Routes(self.fallback, subtask, description.pose)
        options = routes.options()
        offered = self._offered(base, options)
        targets = frozenset(v for v, o in options.items() if o.kind == "target")
        guard = self._guard
        here = self.map.vertex_at(description.pose.x, description.pose.y)
        nearest = min((options[v].actions for v in targets), default=math.inf)
        warning = guard.observe(subtask.index, here, nearest, self.guard_steps)
        if subtask.index in guard.handed:
            return base
        if warning == "hand over":
            guard.hand_over(subtask.index)
            self._commitment = None
            self.asker.guarded(f"s{subtask.index}: {guard.evidence()}; the map executor "
                               "takes this subtask")
            return base
        kept = None if warning else self._commitment
        following = None
        if self.schedule is Schedule.ECONOMY and kept is not None and kept.vertex in offered \
                and (kept.subtask, kept.targets) == (subtask.index, targets):
            following = kept.vertex
        if not offered or following is not None or (self.schedule is Schedule.ECONOMY
                                                     and len(offered) == 1):
            # nothing to choose (the map executor looks again or gives up), one option
            # only, or economy while still on the way to the vertex the model chose
            self.asker.cached()
            guard.driven = following is not None and following != base.target_vertex
            return self._go(base, routes, options, following, "")
        messages = self.messages(subtask, description, history, base, options)
        if warning:
            verdict = "were dear" if guard.costly else "led nowhere"
            messages.append(Message.user(
                f"Your recent choices {verdict}: {guard.evidence()}. Choose a vertex that "
                "reaches new ground or brings the robot closer to the target."))
        answer = self.asker.ask(messages, move_answer_model(tuple(offered)),
                                ground=lambda a: _move_problem(a, options, targets))
        self._commitment = None if answer is None else _Commitment(subtask.index,
                                                                    answer.vertex, targets)
        guard.driven = answer is not None and answer.vertex != base.target_vertex
        if answer is None:
            return base
        if guard.driven and answer.vertex in options and base.target_vertex in options:
            guard.charge(options[answer.vertex].actions - options[base.target_vertex].actions)
        reason = own_text("executor", answer, "reason")
        if reason is None:
            self.asker.annotate("the reason copies the prompt's example; the vertex is kept")
        return self._go(base, routes, options, answer.vertex, reason or COPIED)

    @staticmethod
    def _offered(base: ActionProposal, options: dict[int, Option]) -> list[int]:
        """The vertex ids the model may choose: the map executor's own first, then the
        target stands and the nearest frontiers."""
        frontiers = [v for v, o in options.items() if o.kind == "frontier"][:_FRONTIERS]
        targets = [v for v, o in options.items() if o.kind == "target"]
        first = [] if base.target_vertex is None else [base.target_vertex]
        return list(dict.fromkeys(first + targets + frontiers))

    @staticmethod
    def _go(base: ActionProposal, routes: _Routes, options: dict[int, Option],
            vertex: int | None, reason: str) -> ActionProposal:
        if vertex is None or vertex == base.target_vertex:
            # the map executor's own choice; its reason comes first (reflection reads it)
            return base.model_copy(update={"reason": f"{base.reason}; {reason}"}) \
                if reason else base
        option = options[vertex]
        return routes.proposal(option, f"{option.kind} chosen by the model: {reason or 'kept'}")

    # -- the prompt ---------------------------------------------------------------------------

    def messages(self, subtask: Subtask, description: SceneDescription,
                 history: Sequence[StepRecord], base: ActionProposal,
                 options: dict[int, Option]) -> list[Message]:
        """The decision prompt (public so that tests and tools can read it)."""
        pose = description.pose
        stats = self.map.stats()
        return load_prompt("executor").render(
            subtask=subtask_text(subtask), here=self.map.vertex_at(pose.x, pose.y),
            position=point(pose.x, pose.y), heading=heading(pose),
            scene=description.to_text(),
            map=f"{stats.vertices} vertices, {stats.frontiers} frontiers, "
                f"{stats.landmarks} landmarks, {stats.blocked_edges} blocked edges",
            landmarks=bullets(self._landmarks(subtask, pose)),
            risks=bullets(f"v{v} at {point(*self.map.position(v))}: {text}"
                          for v, text in list(self._alerts.items())[-_ALERTS:]),
            history=bullets(step_line(s) for s in history[-_HISTORY:]),
            options=bullets(self._option_line(v, options.get(v), subtask, base)
                            for v in self._offered(base, options)))

    def _option_line(self, vertex: int, option: Option | None, subtask: Subtask,
                     base: ActionProposal) -> str:
        where = point(*self.map.position(vertex))
        if option is None:  # only the map executor's "facing it already, press on"
            what = f"here, facing the {subtask.landmark.phrase()}"
        elif option.kind == "target":
            what = f"next to the {subtask.landmark.phrase()}, {option.actions:.3g} actions"
        else:
            what = f"frontier, {option.actions:.3g} actions"
        mine = " (the path planner's choice)" if vertex == base.target_vertex else ""
        return f"v{vertex} {where}: {what}{mine}"

    def _landmarks(self, subtask: Subtask, pose: Pose) -> list[str]:
        """Map sightings, those matching the subtask first, then by distance."""
        spec = subtask.landmark
        rows = []
        for s in self.map.landmarks():
            x, y = self.map.position(s.vertex)
            rows.append((not spec.accepts(s.label, s.color, x, y),
                         math.hypot(x - pose.x, y - pose.y), s))
        rows.sort(key=lambda row: row[:2])
        return [f"{s.phrase()} at v{s.vertex} {point(*self.map.position(s.vertex))}"
                + ("" if other else " (matches the subtask)")
                for other, _, s in rows[:_LANDMARKS]]

    def _scan(self, history: Sequence[StepRecord]) -> None:
        """Collect the risk retrievals logged in H since the last decision, by cell."""
        step = self.map.step
        for record in history[self._seen:]:
            for event in record.reflections:
                if event.kind != "retrieval" or not event.flagged:
                    continue
                # a pre-check retrieval is about the cell ahead of that step's pose
                x, y = event.at or front_point(record.pose, step)
                self._alerts[self.map.vertex_at(x, y)] = event.detail
        self._seen = len(history)
