"""MapGPT-style single agent (Chen et al., 2024): a topological map in the prompt and a
multi-step plan in the answer, one model call per plan.

The agent keeps a :class:`~maconav.map.GeoTopoMap` of what it has seen. The prompt
shows the map as nodes: the landmarks (object nodes: choosing one takes the robot up to
it, facing it; a door, open ground, is stepped onto, passing the cell that faces it) and
the nearest cell of each nearby frontier region (free cells next to unexplored space),
each with its position and its distance in steps, plus the nodes
visited (the trajectory), the instruction split into numbered parts, and the progress
and plan of the model's previous answer. The model answers a thought, a plan for the
rest of the instruction, the parts done so far, and the next node (null = Stop). The
agent walks the shortest known path there with the discrete actions, and asks again
when it arrives, when the way is blocked, or after ``replan_every`` actions. An answer
naming no node, a node with no known way there, or the robot's own place is re-asked.

The rule counterpart answers the same questions: the node of the current target when
the map has it, else the nearest frontier; Stop after the last target.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import Field

from maconav.agents.baselines.base import EpisodeLog
from maconav.agents.baselines.common import (
    Candidate,
    Goal,
    Leg,
    MapBaseline,
    Move,
    ThoughtAnswer,
    front_text,
    landmark_phrase,
)
from maconav.agents.llm.prompts import bullets, heading, load_prompt, point
from maconav.llm.types import Message
from maconav.map import CellStatus
from maconav.types import Pose, SceneDescription

_TRAJECTORY = 20


class MapAnswer(ThoughtAnswer):
    plan: Annotated[str, Field(max_length=400, description="the plan for the rest")]
    progress: list[int] = Field(description="the numbers of the parts done so far")
    next_node: int | None = Field(description="the node to go to next; null to stop")


class MapGPT(MapBaseline):
    """The MapGPT-style agent; its rule counterpart without a backend."""

    role = "mapgpt"
    #: actions a plan may take before the model is asked again
    replan_every = 8

    def reset(self, pose: Pose) -> None:
        super().reset(pose)
        self.last: MapAnswer | None = None

    def choose(self, description: SceneDescription, log: EpisodeLog) -> Leg | Move:
        pose = description.pose
        candidates = self.memory.candidates(pose)
        answer, agent = self.brain.ask(
            lambda: self.messages(description, candidates), MapAnswer,
            self.rules(candidates, pose), check=lambda a: self.check(a, pose))
        self.decided(log, answer, agent)
        self.last = answer
        if answer.next_node is None:
            return self.stop(answer.thought, agent)
        goal = self.goal(answer.next_node, pose)
        assert isinstance(goal, Goal), "the answer was checked"
        return Leg(f"to v{answer.next_node}: {answer.plan}", goal, agent, self.replan_every)

    def goal(self, node: int, pose: Pose) -> Goal | str:
        """Where going to ``node`` leads (onto an open cell; up to an object, facing it),
        or why it cannot be gone to."""
        m = self.map
        if not 0 <= node < len(m.cells()):
            return f"there is no node v{node} on the map"
        if m.status(node) in (CellStatus.FREE, CellStatus.PASSABLE):
            goal: Goal | None = Goal(node)
        elif m.landmarks_at(node):
            goal = self.memory.approach(node, self.memory.distances(pose))
        else:
            return f"v{node} is {m.status(node).value}: no place to go"
        if goal is not None and goal.arrived(m, pose):
            return f"the robot is at v{node} already"
        if goal is None or goal.next_action(m, pose) is None:
            return f"no known way to v{node} yet"
        return goal

    def check(self, answer: MapAnswer, pose: Pose) -> str | None:
        parts = len(self.targets.subtasks)
        wrong = [i for i in answer.progress if not 0 <= i < parts]
        if wrong:
            return f"progress {wrong}: the parts are numbered 0 to {parts - 1}"
        if answer.next_node is None:
            return None
        goal = self.goal(answer.next_node, pose)
        return goal if isinstance(goal, str) else None

    def rules(self, candidates: list[Candidate], pose: Pose) -> MapAnswer:
        done = self.targets.done
        spec = self.targets.current
        if spec is None:
            return MapAnswer(thought="every part of the instruction is done", plan="stop",
                             progress=done, next_node=None)
        chosen = next((c for c in self.memory.ranked(candidates, spec)
                       if isinstance(self.goal(c.vertex, pose), Goal)), None)
        if chosen is None:
            return MapAnswer(thought=f"nothing left to explore and no {spec.phrase()} found",
                             plan="give up", progress=done, next_node=None)
        if chosen.kind == "landmark":
            return MapAnswer(thought=f"the {spec.phrase()} is on the map at v{chosen.vertex}",
                             plan=f"go to v{chosen.vertex}, then on to the next part",
                             progress=done, next_node=chosen.vertex)
        return MapAnswer(thought=f"no {spec.phrase()} on the map yet",
                         plan=f"explore from the nearest frontier, v{chosen.vertex}",
                         progress=done, next_node=chosen.vertex)

    # -- the prompt -------------------------------------------------------------------------

    def messages(self, description: SceneDescription,
                 candidates: list[Candidate]) -> list[Message]:
        """The planning prompt (public so that tests and tools can read it)."""
        pose = description.pose
        return load_prompt("baseline_mapgpt").render(
            instruction=self.targets.instruction,
            parts=bullets(f"{s.index}: {s.text}" for s in self.targets.subtasks),
            progress=self._progress(), here=self.memory.here(pose),
            position=point(pose.x, pose.y), heading=heading(pose),
            front=front_text(description, self.step), why=self.why(),
            replan=self.replan_every, trajectory=self._trajectory(),
            nodes=bullets(self._nodes(candidates, pose), empty="none known"),
            scene=description.to_text())

    def why(self) -> str:
        """Why a new plan is needed, for a prompt."""
        if not self.legs:
            return "the episode starts"
        last = self.legs[-1]
        return f"the last plan ({last.text}) ended: {last.outcome}"

    def _progress(self) -> str:
        if self.last is None:
            return "nothing done yet; no plan yet"
        return f"parts done {self.last.progress}; plan: {self.last.plan}"

    def _trajectory(self) -> str:
        m = self.map
        visited: list[int] = []
        for p in m.poses:
            v = m.vertex_at(p.x, p.y)
            if not visited or visited[-1] != v:
                visited.append(v)
        return " ".join(f"v{v}" for v in visited[-_TRAJECTORY:])

    def _nodes(self, candidates: list[Candidate], pose: Pose) -> list[str]:
        """One line per node offered: object nodes, frontiers, and open cells holding a
        landmark (doors), each with the steps it takes."""
        m = self.map
        distances = self.memory.distances(pose)
        frontiers = {c.vertex for c in candidates if c.kind == "frontier"}
        lines = {}
        for c in candidates:
            goal = self.goal(c.vertex, pose)
            if c.vertex in lines or isinstance(goal, str):
                continue
            what = ", ".join(landmark_phrase(s) for s in m.landmarks_at(c.vertex))
            hops = distances[goal.vertex]
            if goal.face is not None:
                kind = f"object node, {what}: {hops} steps to go up to it, facing it"
            else:
                kind = ", ".join(w for w in (what, "frontier" if c.vertex in frontiers
                                             else "") if w)
                kind += f": {hops} steps to step onto it"
            lines[c.vertex] = f"v{c.vertex} {point(*m.position(c.vertex))}: {kind}"
        return list(lines.values())


#: The registry's entry point, ``build(step, backend=None, ledger=None, max_reasks=2,
#: decoding=None, budget=None)``: the MapGPT baseline on ``backend``; without one, its rule
#: counterpart.
build = MapGPT
