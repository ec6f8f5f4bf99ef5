"""A Robot over MiniGrid 3.2.0, plus its privileged judge.

The robot side exposes only what a real robot has: an odometry pose (origin at
the start cell, θ = 0 along the start heading, counter-clockwise), four views
captured in place without consuming a step, and the outcome of each action.
MiniGrid's grid has y growing downward and headings 0=E, 1=S, 2=W, 3=N; the
conversion happens here and nowhere else.

Door rule: MoveForward into a closed, unlocked door opens it and moves through
(two simulator steps, one action). A locked door blocks.

The judge side (``robot.judge``) sees the simulator: BabyAI's verifier, the
object positions and the trajectory. It is for ``eval/`` only.

>>> import gymnasium as gym
>>> robot = MiniGridRobot(gym.make("BabyAI-GoToLocal-v0").unwrapped, seed=1)
>>> robot.reset()
Pose(x=0.0, y=0.0, theta=0.0)
>>> len(robot.observe().views)
4
"""

from __future__ import annotations

import contextlib
import io
import math
from collections.abc import Iterator

import numpy as np
from minigrid.core.world_object import Door, WorldObj
from minigrid.envs.babyai.core.verifier import (
    ActionInstr,
    AfterInstr,
    AndInstr,
    BeforeInstr,
    GoToInstr,
    Instr,
)
from minigrid.minigrid_env import MiniGridEnv
from PIL import Image

from maconav.robots.base import RobotBase, RobotError
from maconav.robots.perception import PerceptionNoise, default_percept
from maconav.tasks.judge import JudgeReport, KeyPoint, OrderedProgress
from maconav.types import (
    Action,
    ActionOutcome,
    Detection,
    Direction,
    OutcomeStatus,
    Pose,
    View,
    Views,
)

#: MiniGrid direction index (0=E, 1=S, 2=W, 3=N) → unit vector in grid coordinates (y down).
DIR_VEC = [(1, 0), (0, 1), (-1, 0), (0, -1)]
_HEADINGS = [0.0, math.pi / 2, math.pi, -math.pi / 2]
_DIRECTIONS = [Direction.FRONT, Direction.RIGHT, Direction.BACK, Direction.LEFT]


class UnsupportedMissionError(ValueError):
    """The mission needs something the navigation action space cannot do."""


class OrderedInstr(Instr):
    """A strict ordered chain of go-to instructions, verified like nested ``BeforeInstr``.

    BabyAI's ``BeforeInstr`` only takes two action clauses; chains of three or more
    targets need this. It is non-strict like BabyAI: out-of-order visits do not count.
    """

    def __init__(self, instrs: list[GoToInstr], surface: str) -> None:
        super().__init__()
        self.instrs = instrs
        self._surface = surface
        self._next = 0

    def surface(self, env: MiniGridEnv) -> str:
        return self._surface

    def reset_verifier(self, env: MiniGridEnv) -> None:
        super().reset_verifier(env)
        for instr in self.instrs:
            instr.reset_verifier(env)
        self._next = 0

    def verify(self, action: int) -> str:
        while self._next < len(self.instrs) and self.instrs[self._next].verify(action) == "success":
            self._next += 1
        return "success" if self._next == len(self.instrs) else "continue"


def visible_cells(env: MiniGridEnv) -> Iterator[tuple[WorldObj | None, int, int,
                                                      tuple[int, int]]]:
    """What the agent's view shows in its current heading, by MiniGrid's visibility rule
    (walls and closed doors block): (object or None, cells ahead, cells to the left,
    grid cell) for each visible cell."""
    grid, vis = env.gen_obs_grid()
    half = grid.width // 2
    dx, dy = (int(v) for v in DIR_VEC[int(env.agent_dir)])
    ax, ay = (int(v) for v in env.agent_pos)
    for j in range(grid.height):
        for i in range(grid.width):
            if vis[i, j]:
                ahead, aside = grid.height - 1 - j, half - i
                yield (grid.get(i, j), ahead, aside,
                       (ax + ahead * dx + aside * dy, ay + ahead * dy - aside * dx))


def goto_groups(instr: Instr) -> list[list[GoToInstr]]:
    """Flatten a go-only BabyAI instruction tree into ordered groups of go-to clauses."""
    if isinstance(instr, GoToInstr):
        return [[instr]]
    if isinstance(instr, OrderedInstr):
        return [[i] for i in instr.instrs]
    if isinstance(instr, AndInstr):
        return [[g for part in (instr.instr_a, instr.instr_b) for grp in goto_groups(part)
                 for g in grp]]
    if isinstance(instr, BeforeInstr):
        return goto_groups(instr.instr_a) + goto_groups(instr.instr_b)
    if isinstance(instr, AfterInstr):
        return goto_groups(instr.instr_b) + goto_groups(instr.instr_a)
    if isinstance(instr, ActionInstr):
        verb = type(instr).__name__.removesuffix("Instr").lower()
        raise UnsupportedMissionError(
            f"the mission needs '{verb}', but maconav's action space is "
            "{MoveForward, TurnLeft, TurnRight, Stop}: only go-to missions are supported"
        )
    raise UnsupportedMissionError(f"unknown instruction type {type(instr).__name__}")


def check_navigable(env: MiniGridEnv) -> None:
    """Refuse a mission only when it needs a key: a go-to target that can be faced from
    no cell reachable without passing a locked door. A locked door off the route is a
    wall, and going to a locked door needs no key."""
    instrs = getattr(env, "instrs", None)  # a BabyAI mission; scenes have no locks
    if instrs is None or not any(isinstance(obj, Door) and obj.is_locked
                                 for obj in env.grid.grid):
        return
    reached = _reachable(env)
    for group in goto_groups(instrs):
        for instr in group:
            faced_from = {(x + dx, y + dy) for x, y in instr.desc.obj_poss
                          for dx, dy in DIR_VEC}
            if not faced_from & reached:
                raise UnsupportedMissionError(
                    f"'{instr.surface(env)}' is behind a locked door, which needs a key "
                    "(pickup/toggle): maconav's action space only navigates")


def _reachable(env: MiniGridEnv) -> set[tuple[int, int]]:
    """The cells the agent can walk to from its start without keys (closed, unlocked
    doors open as it walks through)."""
    start = (int(env.agent_pos[0]), int(env.agent_pos[1]))
    seen, todo = {start}, [start]
    while todo:
        x, y = todo.pop()
        for dx, dy in DIR_VEC:
            cell = (x + dx, y + dy)
            if cell in seen or not (0 <= cell[0] < env.grid.width
                                    and 0 <= cell[1] < env.grid.height):
                continue
            obj = env.grid.get(*cell)
            if obj is None or obj.can_overlap() or (isinstance(obj, Door)
                                                    and not obj.is_locked):
                seen.add(cell)
                todo.append(cell)
    return seen


def mission_instr(env: MiniGridEnv) -> Instr:
    """The BabyAI instruction tree of ``env`` (``env.instrs``: every BabyAI level and scene
    sets it in ``gen_mission``, though MiniGrid's base class does not declare it)."""
    instrs = getattr(env, "instrs", None)
    if not isinstance(instrs, Instr):
        raise UnsupportedMissionError(
            f"{type(env).__name__} has no BabyAI instruction tree (env.instrs)")
    return instrs


class MiniGridJudge:
    """Privileged view of one MiniGrid episode: progress, success, positions."""

    def __init__(self, env: MiniGridEnv, cell_size: float, stop_required: bool) -> None:
        self.env = env
        self.cell_size = cell_size
        self.stop_required = stop_required
        groups = goto_groups(mission_instr(env))
        self.key_points = [
            KeyPoint(phrase=instr.surface(env), group=g,
                     cells=[self._metres(p) for p in instr.desc.obj_poss])
            for g, group in enumerate(groups) for instr in group
        ]
        self.progress = OrderedProgress(self.key_points)
        self.start_pos = (int(env.agent_pos[0]), int(env.agent_pos[1]))
        self.start_dir = int(env.agent_dir)
        self.positions = [self._metres(env.agent_pos)]
        #: grid cell and MiniGrid heading before action t+1 (index t), and after the last
        self.states: list[tuple[int, int, int]] = [(*self.start_pos, self.start_dir)]
        self.actions: list[str] = []
        self.stopped = False
        self.verifier_completed_at: int | None = None
        self.oracle_actions: int | None = None
        #: (actions taken so far, grid cell, error kind) for every injected perception error
        self.noise_events: list[tuple[int, tuple[int, int], str]] = []

    def _metres(self, cell: tuple[int, int] | np.ndarray) -> tuple[float, float]:
        return (float(cell[0]) * self.cell_size, float(cell[1]) * self.cell_size)

    def after_env_step(self, verifier_status: str) -> None:
        """Called after every simulator step (turns and door toggles included)."""
        t = len(self.actions) + 1
        self.progress.update(self._metres(self.env.front_pos), t)
        if verifier_status == "success" and self.verifier_completed_at is None:
            self.verifier_completed_at = t

    def after_action(self, action: Action) -> None:
        self.actions.append(action.value)
        self.positions.append(self._metres(self.env.agent_pos))
        self.states.append((int(self.env.agent_pos[0]), int(self.env.agent_pos[1]),
                            int(self.env.agent_dir)))
        if action is Action.STOP:
            self.stopped = True

    def grid_cell(self, x: float, y: float) -> tuple[int, int]:
        """The grid cell of an odometry-frame point (the inverse of the robot's pose map)."""
        phi = self.start_dir * math.pi / 2
        x, y = x / self.cell_size, y / self.cell_size
        dx = x * math.cos(phi) + y * math.sin(phi)
        dy = -x * math.sin(phi) + y * math.cos(phi)
        return self.start_pos[0] + round(dx), self.start_pos[1] - round(dy)

    def object_positions(self) -> list[tuple[str, str, tuple[float, float]]]:
        """(type, colour, position) of every object on the grid."""
        out = []
        for j in range(self.env.grid.height):
            for i in range(self.env.grid.width):
                obj = self.env.grid.get(i, j)
                if obj is not None and obj.type not in ("wall",):
                    out.append((obj.type, obj.color, self._metres((i, j))))
        return out

    def report(self) -> JudgeReport:
        return JudgeReport(
            key_points=self.key_points,
            positions=list(self.positions),
            actions=list(self.actions),
            stopped=self.stopped,
            stop_required=self.stop_required,
            completed_at=self.progress.completed_at,
            reached_at=list(self.progress.reached_at),
            oracle_actions=self.oracle_actions,
            cell_size=self.cell_size,
            verifier_completed_at=self.verifier_completed_at,
        )


class MiniGridRobot(RobotBase):
    """The Robot protocol over a MiniGrid environment (BabyAI levels or our own)."""

    def __init__(
        self,
        env: MiniGridEnv,
        seed: int,
        cell_size: float = 1.0,
        include_rgb: bool = False,
        stop_required: bool = True,
        noise: PerceptionNoise | None = None,
        noise_seed: int = 0,
    ) -> None:
        """``noise_seed`` > 0 draws the perception noise from another seeded stream (the
        repeats of ``maconav eval --repeats``); 0 is the plain run."""
        super().__init__(cell_size)
        self.env = env
        self.noise = noise
        self._noise_key = [seed, 0x6D61] + ([noise_seed] if noise_seed else [])
        self.seed = seed
        self.include_rgb = include_rgb
        self.stop_required = stop_required
        self._judge: MiniGridJudge | None = None
        self._over = False
        self._rng = np.random.default_rng(self._noise_key)

    # -- the robot side -----------------------------------------------------------------

    def reset(self) -> Pose:
        with contextlib.redirect_stdout(io.StringIO()):  # BabyAI prints rejected samples
            self.env.reset(seed=self.seed)
        check_navigable(self.env)
        # The judge flattens the mission; pickup/open/putnext missions raise here.
        # an environment with its own notion of key points (scenes: regions are entered,
        # not faced) brings its own judge
        make_judge = getattr(self.env, "make_judge", None)
        self._judge = (make_judge(self.step_m, self.stop_required) if make_judge is not None
                       else MiniGridJudge(self.env, self.step_m, self.stop_required))
        self._rng = np.random.default_rng(self._noise_key)  # perception noise, seeded
        self._over = False
        return self.pose()

    @property
    def judge(self) -> MiniGridJudge:
        if self._judge is None:
            raise RobotError("reset() the robot before asking for its judge")
        return self._judge

    def pose(self) -> Pose:
        judge = self.judge
        dx = int(self.env.agent_pos[0]) - judge.start_pos[0]
        dy = -(int(self.env.agent_pos[1]) - judge.start_pos[1])  # grid y down → y up
        phi = judge.start_dir * math.pi / 2  # start heading, measured clockwise in y-up terms
        x = dx * math.cos(phi) - dy * math.sin(phi)
        y = dx * math.sin(phi) + dy * math.cos(phi)
        turns = (judge.start_dir - int(self.env.agent_dir)) % 4
        # round(..) + 0.0 keeps -0.0 out of traces
        return Pose(x=round(x * self.step_m, 9) + 0.0, y=round(y * self.step_m, 9) + 0.0,
                    theta=_HEADINGS[turns])

    #: the simulated rig sees all four directions at once
    panorama_turns = 0

    def observe(self) -> Views:
        """Four cardinal views (front, right, back, left) without consuming a step."""
        return self._observe(_DIRECTIONS)

    def observe_front(self) -> Views:
        """The front view alone."""
        return self._observe(_DIRECTIONS[:1])

    def _observe(self, directions: list[Direction]) -> Views:
        pose = self.pose()
        heading = int(self.env.agent_dir)
        views = []
        try:
            for direction in directions:
                self.env.agent_dir = (heading + direction.index) % 4
                views.append(self._capture(direction, pose.theta + direction.yaw_offset))
        finally:
            self.env.agent_dir = heading
        return Views(pose=pose, views=views, turns_used=0)

    def _capture(self, direction: Direction, yaw: float) -> View:
        perceive = getattr(self.env, "perceive_cell", None)
        detections: list[Detection] = []
        free: list[tuple[float, float]] = []
        for thing, ahead, aside, cell in visible_cells(self.env):
            percept = default_percept(thing)
            if perceive is not None:  # hazard levels: glass, glare, …
                percept = perceive(cell, percept, self._rng)
            if self.noise is not None:
                percept, error = self.noise.apply(percept, self._rng)
                if error is not None:
                    self.judge.noise_events.append((len(self.judge.actions), cell, error))
            forward, left = float(ahead * self.step_m), float(aside * self.step_m)
            if percept.label is None:
                free.append((forward, left))
                if percept.state is None:
                    continue
            detections.append(Detection(label=percept.label or "floor", color=percept.color,
                                        state=percept.state, forward=forward, left=left))
        rgb = self._render_png() if self.include_rgb else None
        return View(direction=direction, yaw=math.atan2(math.sin(yaw), math.cos(yaw)),
                    detections=detections, free=free, rgb_png=rgb)

    def _render_png(self) -> bytes:
        frame = self.env.get_pov_render(tile_size=16)
        buffer = io.BytesIO()
        Image.fromarray(frame).save(buffer, format="PNG")
        return buffer.getvalue()

    def execute(self, action: Action) -> ActionOutcome:
        judge = self.judge
        if self._over:
            return ActionOutcome(action=action, status=OutcomeStatus.EPISODE_OVER,
                                 pose=self.pose())
        actions = self.env.actions
        if action is Action.STOP:
            status = OutcomeStatus.STOPPED
            self._over = True
        elif action in (Action.TURN_LEFT, Action.TURN_RIGHT):
            self._step(actions.left if action is Action.TURN_LEFT else actions.right)
            status = OutcomeStatus.TURNED
        else:
            before = tuple(int(v) for v in self.env.agent_pos)
            front = self.env.grid.get(*self.env.front_pos)
            if isinstance(front, Door) and not front.is_open and not front.is_locked:
                self._step(actions.toggle)
            self._step(actions.forward)
            moved = tuple(int(v) for v in self.env.agent_pos) != before
            status = OutcomeStatus.MOVED if moved else OutcomeStatus.BLOCKED
        judge.after_action(action)
        return ActionOutcome(action=action, status=status, pose=self.pose())

    def _step(self, env_action: int) -> None:
        # BabyAI's verifier runs inside env.step; for go-to missions (which cannot fail)
        # terminated=True means it said "success". The reward is no signal: it drops to
        # <= 0 once step_count >= max_steps / 0.9.
        _, _, terminated, _, _ = self.env.step(env_action)
        self.judge.after_env_step("success" if terminated else "continue")

    def _shutdown(self) -> None:
        self.env.close()
