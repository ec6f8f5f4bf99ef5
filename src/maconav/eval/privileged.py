"""Reference rows that read the simulator's ground truth. They live in ``eval/``, which
may; an agent under ``agents/`` never could.

:class:`BabyAIBotNavigator` runs BabyAI's expert bot (``minigrid.utils.baby_ai_bot``),
which plans on the full grid with the instruction's ground-truth object tree. It is an
upper reference, not a competitor: its row is marked privileged wherever it appears.
Its actions go through the robot like anyone's, so the judge scores it the same way.

>>> from maconav.tasks.suites import get_suite
>>> with get_suite("chain-3").make_robot(0) as robot:
...     _ = robot.reset()
...     record = BabyAIBotNavigator().run_episode(robot, robot.env.mission)
...     robot.judge.report().success
True
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial

from minigrid.envs.babyai.core.verifier import GoToInstr, Instr, ObjDesc
from minigrid.minigrid_env import MiniGridEnv
from minigrid.utils.baby_ai_bot import BabyAIBot

from maconav.agents.baselines.base import EpisodeLog
from maconav.robots.base import Robot
from maconav.robots.minigrid import MiniGridRobot, OrderedInstr, mission_instr
from maconav.types import (
    Action,
    EpisodeRecord,
    OutcomeStatus,
    Phase,
    SceneDescription,
    TraceEvent,
)


class PrivilegedError(RuntimeError):
    """The bot cannot run here (not a MiniGrid robot, or an instruction it cannot parse)."""


def _bot(env: MiniGridEnv, instrs: Instr) -> BabyAIBot:
    """The bot for ``instrs``. BabyAI's own trees (Before/After/And of go-to) it parses
    itself; an ordered chain is stacked the way the bot stacks ``BeforeInstr``: the
    last clause first, each earlier one on top."""
    if not isinstance(instrs, OrderedInstr):
        return BabyAIBot(env)
    clauses = instrs.instrs
    if not all(isinstance(c, GoToInstr) and isinstance(c.desc, ObjDesc) for c in clauses):
        raise PrivilegedError("the BabyAI bot only follows go-to clauses on BabyAI object "
                              "descriptions; this suite has others (hazard targets, regions)")
    # the bot reads the mission from env.instrs, which MiniGrid's types do not declare
    env.instrs = clauses[-1]  # type: ignore[attr-defined]
    try:
        bot = BabyAIBot(env)
    finally:
        env.instrs = instrs  # type: ignore[attr-defined]
    for clause in reversed(clauses[:-1]):
        bot._process_instr(clause)  # noqa: SLF001 - how the bot stacks BeforeInstr
    return bot


class BabyAIBotNavigator:
    """BabyAI's expert bot behind the Navigator interface (privileged)."""

    def __init__(self, budget: int = 1000) -> None:
        self.budget = budget

    def run_episode(self, robot: Robot, instruction: str,
                    on_event: Callable[[TraceEvent], None] | None = None) -> EpisodeRecord:
        if not isinstance(robot, MiniGridRobot):
            raise PrivilegedError("the BabyAI bot needs a MiniGrid robot (it reads the grid)")
        env = robot.env
        try:
            bot = _bot(env, mission_instr(env))
        except AssertionError as exc:  # the bot's parser: "unknown instruction type"
            raise PrivilegedError(f"the BabyAI bot cannot follow this instruction: {exc}") \
                from None
        log = EpisodeLog(instruction, on_event)
        actions = env.actions
        ours = {actions.left: Action.TURN_LEFT, actions.right: Action.TURN_RIGHT,
                actions.forward: Action.MOVE_FORWARD, actions.toggle: Action.MOVE_FORWARD,
                actions.done: Action.STOP}
        taken = None
        while len(log.steps) < self.budget:
            try:
                suggested = bot.replan(taken)
            except AssertionError:  # the bot's own planner found no way (glass, noise)
                return log.finish(Phase.FAILED, "the BabyAI bot's planner found no path")
            action = ours.get(suggested)
            if action is None:  # it would move a blocker out of the way: not ours to do
                return log.finish(Phase.FAILED, f"the bot wants {actions(suggested).name}, which "
                                            f"the go-to action space does not have")
            pose = robot.pose()
            outcome = log.timed(partial(robot.execute, action))
            log.step(SceneDescription(pose=pose, summary="privileged: full grid"), action,
                     f"bot: {actions(suggested).name}", outcome, agent="babyai-bot")
            # our MoveForward into a closed door opens it and steps in; the bot asked only
            # to open it, so it is told what was really done
            taken = None if suggested == actions.toggle else suggested
            if outcome.status in (OutcomeStatus.STOPPED, OutcomeStatus.EPISODE_OVER):
                return log.finish(Phase.DONE, "the bot said done")
        return log.finish(Phase.FAILED, f"budget of {self.budget} actions spent")
