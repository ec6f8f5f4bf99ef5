"""Scene → MiniGrid environment.

:class:`SceneEnv` is a ``MiniGridEnv`` whose grid is built from a scene: walls, windows
(see-through, solid), doors and glass doors (opened by moving into them, the
MiniGrid robot's door rule), and one :class:`~maconav.scenes.objects.SceneThing` per
object footprint cell. Its ``mission`` is the episode's instruction and its ``instrs``
an ordered chain of go-to clauses shaped like BabyAI's, so ``MiniGridRobot`` drives it
unchanged; ``perceive_cell`` makes the detector report ``label = category``, the colour
and the state (windows as ``window``); ``make_judge`` builds the scene judge (regions are
reached by standing in them, objects by facing them).

Episodes come from a source called with the reset seed, so one environment serves a
whole suite: ``SceneEnv(lambda seed: some_episode(seed))``.

>>> from maconav.scenes.generators import generate_episode
>>> env = SceneEnv(lambda seed: generate_episode("home", seed))
>>> _ = env.reset(seed=3)
>>> env.mission == env.episode.instruction
True
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from minigrid.core.grid import Grid
from minigrid.core.mission import MissionSpace
from minigrid.core.world_object import Wall
from minigrid.envs.babyai.core.verifier import GoToInstr, Instr
from minigrid.minigrid_env import MiniGridEnv

from maconav.robots.minigrid import OrderedInstr
from maconav.robots.perception import Percept
from maconav.scenes.episode import Episode, KeyPointSpec
from maconav.scenes.format import Scene, read_scene
from maconav.scenes.layout import SceneMap
from maconav.scenes.objects import SceneDoor, SceneThing, VoidCell, Window
from maconav.scenes.validate import validate

EpisodeSource = Callable[[int], Episode]


def load_scene(path: str | Path) -> Scene:
    """Read and validate a scene file; ``SceneError`` names the first problem in one line."""
    return validate(read_scene(path), str(path))


def build_grid(scene: Scene) -> Grid:
    """The MiniGrid grid of a (validated) scene."""
    grid = Grid(scene.width, scene.height)
    overrides = {d.at: d for d in scene.doors}
    for y, row in enumerate(scene.plan):
        for x, ch in enumerate(row):
            if ch == "#":
                grid.set(x, y, Wall())
            elif ch == " ":
                grid.set(x, y, VoidCell())
            elif ch == "W":
                grid.set(x, y, Window())
            elif ch in "DG":
                spec = overrides.get((x, y))
                glass = ch == "G"
                color = spec.color if spec is not None and spec.color else \
                    ("grey" if glass else "brown")
                grid.set(x, y, SceneDoor(glass=glass, color=color,
                                         is_open=spec.open if spec is not None else False))
    for obj in scene.objects:
        for cell in obj.cells():
            thing = SceneThing(obj.category, obj.color, obj.material, obj.state, obj.id)
            thing.init_pos = thing.cur_pos = cell
            grid.set(*cell, thing)
    return grid


class _TargetDesc:
    """What ``MiniGridJudge`` reads from a go-to clause: the target cells and a phrase."""

    def __init__(self, key_point: KeyPointSpec) -> None:
        self.obj_poss = [np.array(c) for c in key_point.cells]
        self.obj_set: list[Any] = []
        self.phrase = key_point.phrase

    def surface(self, env: MiniGridEnv) -> str:
        return self.phrase


class SceneGoal(GoToInstr):
    """One key point as a BabyAI go-to clause: success when the robot faces a cell of the
    object, or (regions) stands on a cell of the region."""

    def __init__(self, key_point: KeyPointSpec) -> None:
        Instr.__init__(self)
        self.lastStepMatch = False
        self.desc = _TargetDesc(key_point)
        self.inside = key_point.kind == "region"
        self.cells = {tuple(c) for c in key_point.cells}

    def surface(self, env: MiniGridEnv) -> str:
        return self.desc.surface(env)

    def reset_verifier(self, env: MiniGridEnv) -> None:
        self.env = env

    # minigrid declares ActionInstr.verify_action() without the action that its own
    # verify() passes (and GoToInstr takes): the third-party signature is wrong
    def verify_action(self, action: int) -> str:  # type: ignore[override]
        cell = self.env.agent_pos if self.inside else self.env.front_pos
        return "success" if (int(cell[0]), int(cell[1])) in self.cells else "continue"


class SceneEnv(MiniGridEnv):
    """A MiniGrid environment over scene episodes (one episode per reset seed)."""

    def __init__(self, source: EpisodeSource | Episode, agent_view_size: int = 7,
                 max_steps: int = 10_000, **kwargs: Any) -> None:
        self.source: EpisodeSource = source if callable(source) else (lambda seed: source)
        self.episode: Episode | None = None
        self.scene_map: SceneMap | None = None
        super().__init__(mission_space=MissionSpace(mission_func=lambda: "navigate the scene"),
                         width=3, height=3, max_steps=max_steps,
                         agent_view_size=agent_view_size, **kwargs)

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        self.episode = self.source(0 if seed is None else seed)
        self.scene_map = SceneMap(self.episode.scene)
        self.width, self.height = self.episode.scene.width, self.episode.scene.height
        return super().reset(seed=seed, options=options)

    def _gen_grid(self, width: int, height: int) -> None:
        episode = self.episode
        assert episode is not None, "reset() builds the episode first"
        self.grid = build_grid(episode.scene)
        self.agent_pos = episode.start.at
        self.agent_dir = episode.start.direction
        self.mission = episode.instruction
        self.instrs = OrderedInstr([SceneGoal(k) for k in episode.key_points],
                                   episode.instruction)
        self.instrs.reset_verifier(self)

    # MiniGridEnv subclasses the unparameterised gym.Env, so its step takes the bare type
    # variable ActType; MiniGrid's actions are ints
    def step(self, action: int) -> tuple[Any, float, bool, bool, dict[str, Any]]:  # type: ignore[override]
        obs, reward, terminated, truncated, info = super().step(action)
        if self.instrs.verify(action) == "success":
            terminated, reward = True, self._reward()
        return obs, float(reward), terminated, truncated, info

    # -- the robot's hooks ------------------------------------------------------------------

    def perceive_cell(self, cell: tuple[int, int], percept: Percept,
                      rng: np.random.Generator) -> Percept:
        """The detector's report: category, colour and state for scene objects; a glass
        door is a "glass door" (a detector class of its own, as a see-through door looks
        nothing like a wooden one)."""
        obj = self.grid.get(*cell) if 0 <= cell[0] < self.width and \
            0 <= cell[1] < self.height else None
        if isinstance(obj, SceneThing):
            return Percept(obj.type, obj.color, obj.state)
        if isinstance(obj, SceneDoor) and obj.glass and percept.label == "door":
            return Percept("glass door", percept.color, percept.state)
        if isinstance(obj, Window):
            return Percept("window", None)
        return percept

    def make_judge(self, cell_size: float, stop_required: bool) -> Any:
        """The scene judge for this episode (``MiniGridRobot`` may call this hook)."""
        from maconav.scenes.judge import SceneJudge

        return SceneJudge(self, cell_size, stop_required)
