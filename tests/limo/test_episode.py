"""A whole chain-3-style episode: the rule-based stack drives the serial adapter unchanged."""

from __future__ import annotations

import math

from maconav.config import RunConfig
from maconav.eval.ablation_rows import get_ablation
from maconav.master import Phase
from maconav.robots.limo.emulator import LimoEmulator
from maconav.robots.views import SyntheticViewSource, demo_world
from maconav.types import Action

from .conftest import FAST_BASE, make_robot

INSTRUCTION = "go to the red chair, then go to the blue box, then go to the green plant"


def test_chain_episode_against_the_emulator() -> None:
    world = demo_world()
    with LimoEmulator(world=world, **FAST_BASE) as emu:
        with make_robot(emu, view_source=SyntheticViewSource(world)) as robot:
            robot.reset()
            master = get_ablation("full").build(RunConfig(), step=0.25)
            record = master.run_episode(robot, INSTRUCTION)
            actions = [s.action for s in record.steps]
            print(f"\nepisode: {record.final_phase} ({record.reason}) after {len(actions)} "
                  f"actions: {' '.join(a.value for a in actions)}")
            assert record.final_phase in (Phase.DONE.value, Phase.FAILED.value)
            assert record.final_phase == Phase.DONE.value, record.reason
            assert record.subtasks_done == [0, 1, 2]
            # the judge's view (ground truth, test side only): facing the plant, adjacent
            x, y, yaw = emu.ground_truth()
            plant = next(o for o in world.objects if o.label == "plant")
            fx, fy = x + 0.25 * math.cos(yaw), y + 0.25 * math.sin(yaw)
            assert math.hypot(fx - plant.i * 0.25, fy - plant.j * 0.25) < 0.05
            assert robot.execute(Action.MOVE_FORWARD).status.value == "episode_over"
