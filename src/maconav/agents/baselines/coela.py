"""CoELA-style modular agent (Zhang et al., 2024): perception, memory, planning over an
enumerated list of high-level plans, execution.

- Perception: the shared :class:`~maconav.agents.observer.SemanticObserver`.
- Memory: the semantic map (landmarks where they were seen, explored cells and
  frontiers: :class:`~maconav.agents.baselines.common.MapMemory`), the task progress
  (the targets reached so far, in order, as perception saw them) and the plans carried
  out, with how each ended.
- Communication: omitted. CoELA's communication module drafts messages to the other
  agents; here there is one robot and no one to talk to.
- Planning: the module lists every plan the memory allows ("go to the <landmark> at
  (x, y)" for each landmark on the map the robot can go up to, "explore the frontier at
  (x, y)" for the nearest frontier regions, "stop") and the model picks ONE by its
  index: one call per plan. An index out of range is re-asked.
- Execution: turns the chosen plan into discrete actions over the map (the shortest
  known path, then a turn to face the landmark) until it completes (arrived; the
  frontier explored) or fails (blocked; no known way; ``max_plan_steps`` spent).

The rule counterpart picks the plan for the current target when there is one, else the
nearest frontier; it stops after the last target.
"""

from __future__ import annotations

from dataclasses import dataclass

from pydantic import Field

from maconav.agents.baselines.base import EpisodeLog
from maconav.agents.baselines.common import (
    Candidate,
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

_PREVIOUS = 5


class ChoiceAnswer(ThoughtAnswer):
    choice: int = Field(description="the number of the plan to carry out")


@dataclass(frozen=True)
class Option:
    """One high-level plan: a candidate to go to, or (``candidate`` None) stop."""

    text: str
    candidate: Candidate | None = None


class CoELA(MapBaseline):
    """The CoELA-style agent; its rule counterpart without a backend."""

    role = "coela"
    #: actions a high-level plan may take before it counts as failed
    max_plan_steps = 40

    def options(self, pose: Pose) -> list[Option]:
        """The plans the memory allows now, nearest first; "stop" last."""
        out = []
        for c in self.memory.candidates(pose):
            x, y = self.map.position(c.vertex)
            if c.sighting is not None:
                out.append(Option(f"go to the {landmark_phrase(c.sighting)} at {point(x, y)}", c))
            else:
                out.append(Option(f"explore the frontier at {point(x, y)}", c))
        return [*out, Option("stop")]

    def choose(self, description: SceneDescription, log: EpisodeLog) -> Leg | Move:
        options = self.options(description.pose)
        answer, agent = self.brain.ask(
            lambda: self.messages(description, options), ChoiceAnswer, self.rules(options),
            check=lambda a: None if 0 <= a.choice < len(options) else
            f"choice {a.choice} is not offered: choose 0 to {len(options) - 1}")
        self.decided(log, answer, agent)
        option = options[answer.choice]
        if option.candidate is None:
            return self.stop(answer.thought, agent)
        c = option.candidate
        return Leg(option.text, c.goal, agent, self.max_plan_steps,
                   explore=c.kind == "frontier")

    def rules(self, options: list[Option]) -> ChoiceAnswer:
        spec = self.targets.current
        stop = len(options) - 1
        if spec is None:
            return ChoiceAnswer(thought="every target is reached", choice=stop)
        ranked = self.memory.ranked([o.candidate for o in options[:stop]
                                     if o.candidate is not None], spec)
        if not ranked:
            return ChoiceAnswer(thought=f"nothing left to explore and no {spec.phrase()} found",
                                choice=stop)
        chosen = next(i for i, o in enumerate(options) if o.candidate == ranked[0])
        found = "on the map" if ranked[0].kind == "landmark" else "not on the map yet"
        return ChoiceAnswer(thought=f"the {spec.phrase()} is {found}", choice=chosen)

    # -- the prompt -------------------------------------------------------------------------

    def messages(self, description: SceneDescription, options: list[Option]) -> list[Message]:
        """The planning prompt (public so that tests and tools can read it)."""
        pose = description.pose
        stats = self.map.stats()
        explored = sum(status is not CellStatus.UNKNOWN for _, status in self.map.cells())
        return load_prompt("baseline_coela").render(
            instruction=self.targets.instruction, progress=self._progress(),
            position=point(pose.x, pose.y), heading=heading(pose),
            front=front_text(description, self.step),
            map=f"{explored} cells explored, {stats.frontiers} frontier cells, "
                f"{stats.landmarks} landmarks",
            previous=bullets((f"{leg.text} → {leg.outcome}" for leg in self.legs[-_PREVIOUS:]),
                             empty="none yet"),
            scene=description.to_text(),
            options="\n".join(f"{i}. {o.text}" for i, o in enumerate(options)))

    def _progress(self) -> str:
        t = self.targets
        reached = "; ".join(s.text for s in t.subtasks[:t.index]) or "none"
        left = f"next: {t.subtasks[t.index].text}" if not t.finished else "all reached"
        return f"reached {t.index} of {len(t.subtasks)} targets ({reached}); {left}"


#: The registry's entry point, ``build(step, backend=None, ledger=None, max_reasks=2,
#: decoding=None, budget=None)``: the CoELA baseline on ``backend``; without one, its rule
#: counterpart.
build = CoELA
