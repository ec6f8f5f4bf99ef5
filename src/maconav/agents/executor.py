"""The map-based executor: keeps the GeoTopoMap, plans by BFS, explores frontiers.

Planning runs a breadth-first search over (vertex, heading) states of the
map, so a plan's length counts every action (turns included), exactly as the
robot pays for it. With a localised target it heads for the nearest free
vertex next to the target, facing it; otherwise for the cheapest frontier.

>>> from maconav.types import Pose
>>> executor = MapExecutor()
>>> executor.reset(Pose(x=0, y=0, theta=0))
>>> executor.map.stats().vertices
1
"""

from __future__ import annotations

import heapq
import math
from collections import deque
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

from maconav.agents.qualifiers import Evidence
from maconav.agents.relations import Surroundings
from maconav.agents.search import LevelSearch, State
from maconav.map import HEADINGS, CellStatus, GeoTopoMap
from maconav.types import (
    Action,
    ActionOutcome,
    ActionProposal,
    LandmarkSpec,
    OutcomeStatus,
    Pose,
    SceneDescription,
    StepRecord,
    Subtask,
)
from maconav.vocabulary import NOUNS

#: Lattice step per odometry heading index (0 = +x, 1 = +y, 2 = −x, 3 = −y).
_OPEN = (CellStatus.FREE, CellStatus.PASSABLE)
_MAX_EVIDENCE = 3
#: Blocked MoveForwards at one candidate before the executor takes the verifier's silence
#: as a no (the verifier wants two captures in front; one may come too early).
_PRESSES = 2
_MAX_RISK = 0.95  # a vetoed edge, when it must be crossed, costs like this probability


def probe_cost(p_blocked: float, reached_after: float) -> float:
    """Expected extra actions of trying an edge that is blocked with ``p_blocked``,
    reached after ``reached_after`` actions: if it is blocked, the way there and back is
    wasted (and the detour is paid either way). Against a detour ``d_safe``, the try is
    worth it iff ``d_risky + 2·p/(1−p)·reached_after < d_safe``, the break-even of
    ``(1−p)·d_risky + p·(2·reached_after + d_safe)`` against ``d_safe``.

    >>> probe_cost(0.5, 3), probe_cost(0.0, 3)
    (6.0, 0.0)
    """
    p = min(p_blocked, _MAX_RISK)
    return 2 * p / (1 - p) * max(reached_after, 1.0)


@dataclass(frozen=True)
class Routes:
    """Cheapest action sequences from ``start`` over (vertex, heading) states."""

    start: State
    cost: dict[State, float]
    parent: dict[State, tuple[State, Action]]
    goals: set[State] = field(default_factory=set)


class MapExecutor:
    """Rule-based control execution over the geometric-topological map."""

    def __init__(
        self,
        step: float = 1.0,
        gain_cap: int = 30,
        gain_weight: float = 0.5,
        commitment: float = 4.0,
        patience: int = 4,
        door_bonus: float = 0.0,
    ) -> None:
        """``gain_*`` weigh a frontier by the unknown region behind it (in actions per cell,
        capped); ``commitment`` is the bonus, in actions, for keeping the last frontier;
        ``patience`` is how many times the robot turns to look again before it gives up;
        ``door_bonus`` is the bonus, in actions, of a closed door on the frontier while
        the target's room or place is not named (door-first exploration: standing in a
        doorway shows the room behind it; 0, the default, turns it off).
        Edges that memory or a veto marked risky cost their expected probe (see
        :func:`probe_cost`)."""
        self.step = step
        self.gain_cap = gain_cap
        self.gain_weight = gain_weight
        self.commitment = commitment
        self.patience = patience
        self.door_bonus = door_bonus
        self._doors_first = False  # the door bonus applies to the subtask being planned
        self._looks = 0
        self._explore_goal: int | None = None
        # (from, into) → P(the cell "into" is blocked); directed, so that leaving a
        # suspect cell costs nothing once the robot is in it
        self._risky: dict[tuple[int, int], float] = {}
        self._evidence: dict[tuple[int, str, str | None], int] = {}
        self._reset_candidates()
        self.map = GeoTopoMap(step)

    def _reset_candidates(self) -> None:
        # (subtask, landmark vertex) faced without the verifier accepting it, and
        # (subtask, lattice cell) of doorways stood on without it; the last press
        self._checked: set[tuple[int, int]] = set()
        self._tried: set[tuple[int, tuple[int, int]]] = set()
        self._pressed: tuple[int, State] | None = None
        self._presses = 0
        self._version = 0  # map updates so far
        self._goal_cache: dict[tuple[int, str], tuple[tuple[int, ...], set[State]]] = {}
        self._seen: tuple[int, Evidence] | None = None  # the map's evidence at a version

    def reset(self, pose: Pose) -> None:
        self.map = GeoTopoMap(self.step)
        self.map.add_pose(pose)
        self._explore_goal = None
        self._risky = {}
        self._evidence = {}
        self._looks = 0
        self._reset_candidates()

    def map_view(self) -> GeoTopoMap:
        """The GeoTopoMap, read by the Master for step records and the episode's map."""
        return self.map

    # -- mapping ---------------------------------------------------------------------------

    def update_map(self, pose: Pose, description: SceneDescription, t: int) -> None:
        """Add the pose and its quadrature candidates, then what the description saw."""
        self._version += 1
        self.map.add_pose(pose)
        self.map.register_candidates(pose)
        for points, status in (
            (description.free_space, CellStatus.FREE),
            (description.passable, CellStatus.PASSABLE),
            (description.obstacles, CellStatus.OCCUPIED),
        ):
            for x, y in points:
                self.map.mark(x, y, status)
        # Landmark evidence: +1 each time seen, −1 each time the cell is seen without it
        # (free, or holding something else); a sighting below zero is forgotten. One
        # missed detection does not erase a target, a one-off hallucination does not last.
        for x, y in description.free_space:
            v = self.map.find_vertex(x, y)
            if v is not None:
                for sighting in self.map.landmarks_at(v):
                    self._contradict(v, sighting.label, sighting.color)
        for lm in description.landmarks:
            v = self.map.vertex_at(lm.x, lm.y)
            for sighting in self.map.landmarks_at(v):
                if (sighting.label, sighting.color) != (lm.label, lm.color):
                    self._contradict(v, sighting.label, sighting.color)
            key = (v, lm.label, lm.color)
            self._evidence[key] = min(max(self._evidence.get(key, 0), 0) + 1, _MAX_EVIDENCE)
            self.map.add_landmark(lm.x, lm.y, lm.label, lm.color, lm.state, t)

    def _contradict(self, vertex: int, label: str, color: str | None) -> None:
        key = (vertex, label, color)
        self._evidence[key] = self._evidence.get(key, 0) - 1
        if self._evidence[key] < 0:
            self.map.remove_landmark(vertex, label, color)
            del self._evidence[key]

    def on_mismatch(self, proposal: ActionProposal, outcome: ActionOutcome) -> str:
        self._version += 1
        if proposal.action is Action.MOVE_FORWARD and outcome.status is OutcomeStatus.BLOCKED:
            here = self.map.vertex_at(outcome.pose.x, outcome.pose.y)
            ahead = self._ahead(here, outcome.pose.heading_index())
            if ahead is not None:
                # whatever stopped the robot fills the cell: no side of it can be entered
                i, j = self.map.lattice(ahead)
                for di, dj in HEADINGS:
                    self.map.block(ahead, self.map.vertex_at((i + di) * self.step,
                                                             (j + dj) * self.step))
                return f"cell v{ahead} marked impassable from every side"
        return "nothing to mark"

    # -- deciding --------------------------------------------------------------------------

    def choose(self, subtasks: Sequence[Subtask], history: Sequence[StepRecord]) -> Subtask:
        """The interchangeable subtask whose known target is cheapest to reach."""
        if len(subtasks) == 1 or not history:
            return subtasks[0]
        goals = [self._goal_states(subtask) for subtask in subtasks]
        search = self._searcher(self._state(history[-1].outcome.pose), None, True)
        search.reach(set().union(*goals))
        dist = search.dist
        best = subtasks[0]
        best_cost = math.inf
        for subtask, targets in zip(subtasks, goals, strict=True):
            costs = [dist[g] for g in targets if g in dist]
            if costs and min(costs) < best_cost:
                best, best_cost = subtask, min(costs)
        return best

    def decide(
        self, subtask: Subtask, description: SceneDescription, history: Sequence[StepRecord]
    ) -> ActionProposal:
        return self._plan(subtask, description.pose, forbidden=None)

    def alternative(
        self,
        subtask: Subtask,
        description: SceneDescription,
        history: Sequence[StepRecord],
        vetoed: ActionProposal,
    ) -> ActionProposal:
        """Micro-planning. A MoveForward vetoed over a risk that memory priced
        (``note_risk``) is re-planned with that price: the same move may come back, now
        with ``risk_accepted``. Any other vetoed MoveForward makes its edge a wall unless
        nothing else is reachable. Either way the plan is made again, the unpriced veto
        without the vetoed action."""
        forbidden: Action | None = vetoed.action
        if vetoed.action is Action.MOVE_FORWARD:
            here, heading = self._state(description.pose)
            ahead = self._ahead(here, heading)
            if ahead is not None:
                edge = (here, ahead)
                if self._risky.get(edge, 1.0) < 1.0:
                    forbidden = None
                else:
                    self._risky[edge] = 1.0
        return self._plan(subtask, description.pose, forbidden=forbidden)

    def note_risk(self, x: float, y: float, probability: float = 1.0) -> None:
        """Memory says the cell at (x, y) is blocked with this probability: every edge
        into it costs the expected probe (:func:`probe_cost`)."""
        v = self.map.vertex_at(x, y)
        i, j = self.map.lattice(v)
        for di, dj in HEADINGS:
            u = self.map.vertex_at((i + di) * self.step, (j + dj) * self.step)
            self._risky[(u, v)] = max(self._risky.get((u, v), 0.0), probability)

    def routes(self, subtask: Subtask, pose: Pose) -> Routes:
        """The cheapest way from ``pose`` to every reachable state (vetoed edges left out),
        and the states that face the subtask's target: what a model may choose among."""
        start = self._state(pose)
        dist, parent = self._search(start, certain=False)
        return Routes(start=start, cost=dist, parent=parent, goals=self._goal_states(subtask))

    def first_step(self, routes: Routes, goal: State, why: str) -> ActionProposal:
        """The first action of the cheapest way to ``goal`` (a state in ``routes.cost``)."""
        return self._first_step(routes.start, goal, routes.parent, why)

    def _plan(self, subtask: Subtask, pose: Pose, forbidden: Action | None) -> ActionProposal:
        proposal = self._plan_once(subtask, pose, forbidden)
        if proposal.action is not Action.STOP:
            self._looks = 0
        elif self._looks < self.patience:
            # perception noise can wall the robot in for a moment: look again first
            self._looks += 1
            action = Action.TURN_RIGHT if forbidden is Action.TURN_LEFT else Action.TURN_LEFT
            return ActionProposal(action=action, expected=OutcomeStatus.TURNED,
                                  reason=f"nothing reachable to explore; looking again "
                                         f"({self._looks}/{self.patience})")
        return proposal

    def _plan_once(self, subtask: Subtask, pose: Pose, forbidden: Action | None
                   ) -> ActionProposal:
        """Vetoed edges are walls unless nothing at all is reachable without them."""
        proposal = self._plan_pass(subtask, pose, forbidden, certain=False)
        if proposal.action is Action.STOP and any(p >= 1 for p in self._risky.values()):
            proposal = self._plan_pass(subtask, pose, forbidden, certain=True)
        return proposal

    def _plan_pass(self, subtask: Subtask, pose: Pose, forbidden: Action | None,
                   certain: bool) -> ActionProposal:
        start = self._state(pose)
        search = self._searcher(start, forbidden, certain)
        dist, parent = search.dist, search.parent
        goals = self._goal_states(subtask)
        phrase = subtask.landmark.phrase()
        if start in goals and subtask.landmark.place is not None:
            # standing in the place: the verifier sees it next; if it did not, try another
            self._tried.add((subtask.index, self.map.lattice(start[0])))
            goals = self._goal_states(subtask) - {s for s in goals if s[0] == start[0]}
        elif start in goals:
            # Facing the target already, but the verifier has not seen an action yet:
            # an action that keeps the facing (a blocked MoveForward) confirms it. A door
            # would open instead, so any other action will do and the plan turns back.
            # Pressed twice already and still not done: the verifier does not take this
            # candidate, so look at the others.
            facing_door = self.map.status(self._ahead(*start) or start[0]) is CellStatus.PASSABLE
            presses = self._presses + 1 if self._pressed == (subtask.index, start) else 1
            if not facing_door and forbidden is not Action.MOVE_FORWARD and \
                    presses <= _PRESSES:
                self._pressed, self._presses = (subtask.index, start), presses
                return ActionProposal(action=Action.MOVE_FORWARD, target_vertex=start[0],
                                      expected=OutcomeStatus.BLOCKED,
                                      reason=f"facing the {phrase}; confirm by pressing on")
            ahead = self._ahead(*start)
            if ahead is not None:
                self._checked.add((subtask.index, ahead))
            goals = {g for g in self._goal_states(subtask) if g[0] != start[0]}
        search.reach(goals)
        reached = [g for g in goals if g in dist and g != start]
        if reached:
            goal = min(reached, key=lambda g: (dist[g], g))
            return self._first_step(start, goal, parent, f"path to the {phrase}")
        if any(p < 1 for p in self._risky.values()):
            # Exploring: where the target is, and so what a detour would cost, is unknown,
            # and probing a suspect doorway is part of finding out. Memory's prices apply
            # on the way to a known target; vetoed edges stay walls.
            search = self._searcher(start, forbidden, certain, priced=False)
            dist, parent = search.dist, search.parent
        frontiers = [v for v in self.map.frontiers() if v != start[0] or forbidden]
        self._doors_first = subtask.landmark.place is None and subtask.landmark.room is None
        gains = self._by_room(subtask.landmark, self._frontier_gains(frontiers))
        self._settle(search, gains)
        options = [(self._option_cost(s, dist, gains), s)
                   for s in dist if s[0] in gains and s != start]
        if not options:
            return ActionProposal(action=Action.STOP, expected=OutcomeStatus.STOPPED,
                                  reason=f"nothing left to explore and no {phrase} found")
        _, goal = min(options)
        self._explore_goal = goal[0]
        return self._first_step(start, goal, parent, f"exploring for the {phrase}")

    def _option_cost(self, state: State, dist: dict[State, float],
                     gains: dict[int, int]) -> float:
        """What exploring towards ``state`` (on a frontier vertex) is worth: its distance,
        less the weighted gain, the commitment bonus and (a closed door) the door bonus."""
        door = self._doors_first and self.map.status(state[0]) is CellStatus.PASSABLE
        return dist[state] - self.gain_weight * gains[state[0]] - (
            self.commitment if state[0] == self._explore_goal else 0.0) - (
            self.door_bonus if door else 0.0)

    def _settle(self, search: LevelSearch, gains: dict[int, int]) -> None:
        """Expand ``search`` until no state it has not found could be a cheaper exploring
        option than one it has: those are at least ``level + 1`` actions away and earn at
        most the largest gain, the commitment bonus and the door bonus."""
        if search.done or not gains:
            return
        bonus = self.gain_weight * max(gains.values()) + self.commitment + (
            self.door_bonus if self._doors_first else 0.0)
        best = min((self._option_cost(s, search.dist, gains) for s in search.dist
                    if s[0] in gains and s != search.start), default=math.inf)
        while not search.done and search.level + 1 - bonus <= best:
            for s in search.expand_level():
                if s[0] in gains:
                    best = min(best, self._option_cost(s, search.dist, gains))

    def _first_step(self, start: State, goal: State, parent: dict[State, tuple[State, Action]],
                    why: str) -> ActionProposal:
        state = goal
        action = Action.STOP
        while state != start:
            state, action = parent[state]
        expected = OutcomeStatus.MOVED if action is Action.MOVE_FORWARD else OutcomeStatus.TURNED
        accepted = False
        if action is Action.MOVE_FORWARD:
            ahead = self._ahead(*start)
            accepted = ahead is not None and (start[0], ahead) in self._risky
        return ActionProposal(action=action, target_vertex=goal[0], expected=expected,
                              reason=f"{why} (vertex v{goal[0]})" + (
                                  "; through a risky cell, no cheaper way" if accepted else ""),
                              risk_accepted=accepted)

    def _frontier_gains(self, frontiers: Iterable[int]) -> dict[int, int]:
        """For each frontier vertex, the size (capped) of the unknown region it opens onto.

        A corner pocket the views missed is worth little; a doorway into an unseen
        room is worth a lot. Regions are flood-filled over unknown lattice points.
        """
        label: dict[tuple[int, int], int] = {}
        sizes: list[int] = []
        gains = {}
        for v in frontiers:
            i, j = self.map.lattice(v)
            best = 0
            for di, dj in HEADINGS:
                cell = (i + di, j + dj)
                if not self._unknown(cell):
                    continue
                if cell not in label:
                    sizes.append(self._flood(cell, len(sizes), label))
                best = max(best, sizes[label[cell]])
            gains[v] = best
        return gains

    def _by_room(self, spec: LandmarkSpec, gains: dict[int, int]) -> dict[int, int]:
        """An indoor target's frontier gains, scaled by what the room each frontier is in
        is worth searching (:meth:`~maconav.agents.rooms.RoomMap.search_worth`): the wardrobe
        is sought past the kitchen, not in it. Other targets' gains are as they were."""
        if spec.room is None and spec.label not in NOUNS:
            return gains
        rooms = self._map_evidence().rooms
        return {v: round(g * rooms.search_worth(self.map.lattice(v), spec.label, spec.room))
                for v, g in gains.items()}

    def _map_evidence(self) -> Evidence:
        """What the map shows, for qualifiers and rooms: built once per map update (the
        rooms segmented when first asked for), shared by goals and exploration."""
        if self._seen is None or self._seen[0] != self._version:
            self._seen = (self._version, Evidence(Surroundings.from_map(self.map)))
        return self._seen[1]

    def _unknown(self, cell: tuple[int, int]) -> bool:
        u = self.map.vertex_of(*cell)
        return u is None or self.map.status(u) is CellStatus.UNKNOWN

    def _flood(self, seed: tuple[int, int], name: int, label: dict[tuple[int, int], int]) -> int:
        label[seed] = name
        queue = deque([seed])
        size = 0
        while queue and size < self.gain_cap:
            i, j = queue.popleft()
            size += 1
            for di, dj in HEADINGS:
                cell = (i + di, j + dj)
                if cell not in label and self._unknown(cell):
                    label[cell] = name
                    queue.append(cell)
        return size

    # -- search ----------------------------------------------------------------------------

    def _state(self, pose: Pose) -> State:
        return self.map.vertex_at(pose.x, pose.y), pose.heading_index()

    def _ahead(self, vertex: int, heading: int) -> int | None:
        return self.map.ahead(vertex, heading)

    def _moves(self, state: State, cost: float = 0.0, certain: bool = True,
               priced: bool = True) -> Iterable[tuple[State, Action, float]]:
        """Successor states; a risky MoveForward reached after ``cost`` actions costs its
        expected probe on top (only vetoed ones unless ``priced``); vetoed (P = 1) edges
        are crossed only when ``certain``."""
        v, h = state
        yield (v, (h + 1) % 4), Action.TURN_LEFT, 1
        yield (v, (h - 1) % 4), Action.TURN_RIGHT, 1
        u = self.map.forward_table()[v][h]
        if u is not None:
            p = self._risky.get((v, u))
            if p is None:
                yield (u, h), Action.MOVE_FORWARD, 1
            elif p < 1 or certain:
                price = probe_cost(p, cost) if priced or p >= 1 else 0.0
                yield (u, h), Action.MOVE_FORWARD, 1 + price

    def _search(
        self, start: State, forbidden: Action | None = None, certain: bool = True,
        priced: bool = True) -> tuple[dict[State, float], dict[State, tuple[State, Action]]]:
        """Cheapest action sequences over (vertex, heading): a BFS, or Dijkstra once risky
        edges carry expected probe costs. ``forbidden`` is excluded as the first action;
        vetoed edges are crossed only when ``certain``; ``priced=False`` ignores memory's
        prices (not the vetoes)."""
        if not self._risky:
            search = LevelSearch(self.map.forward_table(), start, forbidden)
            search.run()
            return search.dist, search.parent
        dist: dict[State, float] = {start: 0}
        parent: dict[State, tuple[State, Action]] = {}
        heap: list[tuple[float, int, State]] = [(0, 0, start)]
        order = 0
        done: set[State] = set()
        while heap:
            cost, _, state = heapq.heappop(heap)
            if state in done:
                continue
            done.add(state)
            for nxt, action, step_cost in self._moves(state, cost, certain, priced):
                if state == start and action is forbidden:
                    continue
                if cost + step_cost < dist.get(nxt, math.inf):
                    dist[nxt] = cost + step_cost
                    parent[nxt] = (state, action)
                    order += 1
                    heapq.heappush(heap, (cost + step_cost, order, nxt))
        return dist, parent

    def _searcher(self, start: State, forbidden: Action | None, certain: bool,
                  priced: bool = True) -> LevelSearch:
        """:meth:`_search` to be expanded on demand: without risky edges a BFS that goes
        only as far as the plan needs; with them the finished Dijkstra."""
        if not self._risky:
            return LevelSearch(self.map.forward_table(), start, forbidden)
        return LevelSearch.settled(start, *self._search(start, forbidden, certain, priced))

    def _goal_states(self, subtask: Subtask) -> set[State]:
        """:meth:`_find_goals`, computed once per map update (and per candidate tried)."""
        key = (self._version, len(self._checked), len(self._tried))
        which = (subtask.index, subtask.landmark.model_dump_json())
        cached = self._goal_cache.get(which)
        if cached is None or cached[0] != key:
            cached = (key, self._find_goals(subtask))
            self._goal_cache[which] = cached
        return set(cached[1])

    def _find_goals(self, subtask: Subtask) -> set[State]:
        """Poses on an open vertex next to a candidate landmark, facing it; for a place,
        poses on its cells (a door to pass through, a doorway, a room or region to enter).

        Candidates match the spec's category, colour and state; their qualifiers (relation,
        room) are checked against the map (:class:`~maconav.agents.qualifiers.Evidence`).
        A contradicted candidate is no goal. Verified candidates come first; while there
        are none, the undecided ones are goals (heading there shows what decides them),
        except those the robot already faced without the verifier accepting them, as long
        as something is left to explore."""
        spec = subtask.landmark
        evidence = self._map_evidence() \
            if spec.relation is not None or spec.room is not None or spec.state is not None \
            else None
        if spec.place is not None:
            return self._place_goals(subtask, evidence)
        verified: list[int] = []
        undecided: list[int] = []
        for sighting in self.map.landmarks(label=spec.label):
            x, y = self.map.position(sighting.vertex)
            if not spec.accepts(sighting.label, sighting.color, x, y, sighting.state):
                continue
            verdict = True if evidence is None else \
                evidence.qualifiers(spec, self.map.lattice(sighting.vertex), sighting.state)
            if verdict is not False:
                (verified if verdict else undecided).append(sighting.vertex)
        unchecked = [v for v in undecided if (subtask.index, v) not in self._checked]
        chosen = verified or unchecked or (undecided if not self.map.frontiers() else [])
        goals: set[State] = set()
        for vertex in chosen:
            i, j = self.map.lattice(vertex)
            for h, (di, dj) in enumerate(HEADINGS):
                stand = self.map.find_vertex((i - di) * self.step, (j - dj) * self.step)
                if stand is not None and self.map.status(stand) in _OPEN:
                    goals.add((stand, h))
        return goals

    def _place_goals(self, subtask: Subtask, evidence: Evidence | None) -> set[State]:
        """Cells of the place, any heading: known ones first, else (doors and doorways)
        the undecided ones not tried yet. A place rules cannot tell (no cells) is a door
        sighting for a door, and nothing (explore) otherwise."""
        spec = subtask.landmark
        evidence = evidence or self._map_evidence()
        cells = evidence.place_cells(spec)
        if cells is None:
            if spec.label is None:
                return set()
            vertices = [s.vertex for s in self.map.landmarks(label=spec.label)
                        if spec.matches(s.label, s.color, s.state)]
        else:
            known, maybe = cells
            unchecked = {c for c in maybe if (subtask.index, c) not in self._tried}
            chosen = known or unchecked or (maybe if not self.map.frontiers() else set())
            vertices = [v for v in (self.map.find_vertex(i * self.step, j * self.step)
                                    for i, j in chosen) if v is not None]
        return {(v, h) for v in vertices if self.map.status(v) in _OPEN
                for h in range(len(HEADINGS))}
