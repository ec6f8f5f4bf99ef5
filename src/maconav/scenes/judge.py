"""The judge of scene episodes: key points that are objects or regions, in order.

- An **object** key point is reached when the cell in front of the robot is one of
  the object's cells (beside it and facing it), as in BabyAI.
- A **region** key point (a room, an aisle, a doorway) is reached when the robot
  stands on one of the region's cells.

Progress is tested after every simulator step (turns and door toggles included) and
follows :class:`maconav.tasks.judge.OrderedProgress`: strictly in order, and a key
point completed by a step lets the next one be tested on the same step. Success needs
Stop after the last key point (``stop_required``). :class:`SceneOracle` is
``tasks.oracle.Oracle`` with the same rule (``make_oracle``, used by
``tasks.oracle.shortest_plan``), so its plan length is L* under this judge.

>>> from maconav.scenes.suites import scenario_suite
>>> from maconav.tasks.oracle import shortest_plan
>>> robot = scenario_suite("office").make_robot(0)
>>> _ = robot.reset()
>>> plan = shortest_plan(robot.judge)
>>> for action in plan:
...     _ = robot.execute(action)
>>> robot.judge.report().success
True
"""

from __future__ import annotations

from typing import Literal

from maconav.robots.minigrid import MiniGridJudge
from maconav.tasks.judge import Cell, KeyPoint, OrderedProgress
from maconav.tasks.oracle import Oracle


class SceneKeyPoint(KeyPoint):
    """A key point that knows whether it is faced (object) or entered (region)."""

    kind: Literal["object", "region"] = "object"
    ref: str = ""


class SceneProgress(OrderedProgress):
    """``OrderedProgress`` where region key points test the robot's own cell."""

    def __init__(self, key_points: list[KeyPoint]) -> None:
        super().__init__(key_points)
        self._inside = [getattr(k, "kind", "object") == "region" for k in key_points]

    def update(self, front: Cell, t: int, here: Cell | None = None) -> None:
        while not self.complete:
            group = self.groups[self._group]
            pending = [i for i, k in enumerate(self.key_points)
                       if k.group == group and self.reached_at[i] is None]
            for i in pending:
                probe = here if self._inside[i] else front
                if probe is not None and probe in self._cells[i]:
                    self.reached_at[i] = t
            if any(self.reached_at[i] is None for i in pending):
                return
            self._group += 1


class SceneJudge(MiniGridJudge):
    """``MiniGridJudge`` with the scene's key points (ground truth from the episode)."""

    def __init__(self, env: object, cell_size: float, stop_required: bool) -> None:
        super().__init__(env, cell_size, stop_required)  # type: ignore[arg-type]
        episode = env.episode  # type: ignore[attr-defined]
        self.episode = episode
        self.key_points = [
            SceneKeyPoint(phrase=k.phrase, group=g, kind=k.kind, ref=k.ref,
                          cells=[self._metres(c) for c in k.cells])
            for g, k in enumerate(episode.key_points)
        ]
        self.progress = SceneProgress(self.key_points)

    def after_env_step(self, verifier_status: str) -> None:
        t = len(self.actions) + 1
        self.progress.update(self._metres(self.env.front_pos), t,  # type: ignore[call-arg]
                             here=self._metres(self.env.agent_pos))
        if verifier_status == "success" and self.verifier_completed_at is None:
            self.verifier_completed_at = t

    def make_oracle(self) -> SceneOracle:
        return SceneOracle(self)


class SceneOracle(Oracle):
    """BFS over (cell, heading, progress) with the scene judge's region rule."""

    def __init__(self, judge: MiniGridJudge) -> None:
        super().__init__(judge)
        self.inside = [getattr(k, "kind", "object") == "region" for k in judge.key_points]
