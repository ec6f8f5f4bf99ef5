"""Shared test setup: the network guard on, hand-made MiniGrid levels (``hand_level``)."""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from typing import Any

import pytest
from minigrid.core.world_object import Ball, Box, Key
from minigrid.envs.babyai.core.roomgrid_level import RoomGridLevel
from minigrid.envs.babyai.core.verifier import BeforeInstr, GoToInstr, ObjDesc

from maconav.eval import episode
from maconav.llm.testing import guard_network
from maconav.robots.minigrid import OrderedInstr


def pytest_configure(config: pytest.Config) -> None:
    """No test reaches a real server unless it says so (``allow_network``)."""
    guard_network()


_OBJECTS = {"ball": Ball, "box": Box, "key": Key}


class HandLevel(RoomGridLevel):
    """A test-only BabyAI level laid out by hand (one row of ``num_cols`` rooms).

    ``objects``: (kind, colour, x, y) placed exactly. ``door``: (colour, locked) puts a
    door in the east wall of room (0, 0) (needs ``num_cols >= 2``). ``agent``: (x, y,
    MiniGrid dir), or ``"door"`` to stand west of the door facing it. ``targets``: one
    (kind, colour) → a single go-to; two → BabyAI's BeforeInstr; more → OrderedInstr.
    """

    def __init__(
        self,
        agent: tuple[int, int, int] | str = (2, 2, 0),
        objects: Sequence[tuple[str, str, int, int]] = (("ball", "red", 1, 5),),
        targets: Sequence[tuple[str, str | None]] = (("ball", "red"),),
        door: tuple[str, bool] | None = None,
        num_cols: int = 1,
        room_size: int = 7,
        **kwargs: Any,
    ) -> None:
        self.spec = (agent, tuple(objects), tuple(targets), door)
        self.door_pos: tuple[int, int] | None = None
        super().__init__(room_size=room_size, num_rows=1, num_cols=num_cols, **kwargs)

    def gen_mission(self) -> None:
        agent, objects, targets, door = self.spec
        for kind, color, x, y in objects:
            self.put_obj(_OBJECTS[kind](color), x, y)
        if door is not None:
            color, locked = door
            _, pos = self.add_door(0, 0, 0, color=color, locked=locked)
            self.door_pos = (int(pos[0]), int(pos[1]))
        if agent == "door":
            assert self.door_pos is not None
            self.agent_pos = (self.door_pos[0] - 1, self.door_pos[1])
            self.agent_dir = 0
        else:
            assert not isinstance(agent, str)
            self.agent_pos = (agent[0], agent[1])
            self.agent_dir = agent[2]
        instrs = [GoToInstr(ObjDesc(kind, color)) for kind, color in targets]
        if len(instrs) == 1:
            self.instrs = instrs[0]
        elif len(instrs) == 2:
            self.instrs = BeforeInstr(*instrs)
        else:
            self.instrs = OrderedInstr(instrs, ", then ".join(i.surface(self) for i in instrs))

    def validate_instrs(self, instr: Any) -> None:
        if not isinstance(instr, OrderedInstr):
            super().validate_instrs(instr)

    def num_navs_needed(self, instr: Any) -> int:
        if isinstance(instr, OrderedInstr):
            return len(instr.instrs)
        return super().num_navs_needed(instr)


@pytest.fixture
def hand_level() -> Callable[..., HandLevel]:
    """Factory for :class:`HandLevel` environments."""
    return HandLevel


@pytest.fixture
def clean_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    """No MACONAV_* variable of the caller's shell leaks into a test (the suite's own
    network guard stays on)."""
    for key in list(os.environ):
        if key.startswith("MACONAV_") and key != "MACONAV_GUARD_NETWORK":
            monkeypatch.delenv(key)


@pytest.fixture
def counted(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """The episode indices run_episode is asked for (it runs them as usual)."""
    calls: list[int] = []
    real = episode.run_episode

    def counting(config, index, **options):  # type: ignore[no-untyped-def]
        calls.append(index)
        return real(config, index, **options)

    monkeypatch.setattr(episode, "run_episode", counting)
    monkeypatch.setattr("maconav.eval.transfer.run_episode", counting)
    return calls
