"""Custom MiniGrid levels built on MiniGrid's own room grid.

``ChainLevel``: a strict ordered chain of K uniquely described targets spread
over a 3×3 room grid (the paper's "three or more target objects"), phrased in
several English patterns so the planner meets more than one grammar.

>>> env = ChainLevel(num_targets=3)
>>> _ = env.reset(seed=0)
>>> env.mission.count("the ") >= 3
True
"""

from __future__ import annotations

from typing import Any

from minigrid.core.constants import COLOR_NAMES
from minigrid.envs.babyai.core.roomgrid_level import RoomGridLevel
from minigrid.envs.babyai.core.verifier import GoToInstr, ObjDesc

from maconav.robots.minigrid import OrderedInstr

TARGET_TYPES = ("ball", "box", "key")

#: Sentence patterns for a chain of phrases p[0..K-1]; each is (first, middle, last).
PATTERNS: tuple[tuple[str, str, str], ...] = (
    ("go to {}", ", then go to {}", ", then go to {}"),
    ("first go to {}", ", then go to {}", ", and finally go to {}"),
    ("go to {}", ", after that go to {}", ", and then go to {}"),
    ("walk to {}", ", then head to {}", ", and finish at {}"),
)


class ChainLevel(RoomGridLevel):
    """Go to K uniquely described objects in a fixed order."""

    def __init__(
        self,
        num_targets: int = 3,
        room_size: int = 7,
        num_rows: int = 3,
        num_cols: int = 3,
        num_dists: int = 10,
        **kwargs: Any,
    ) -> None:
        if not 2 <= num_targets <= len(TARGET_TYPES) * len(COLOR_NAMES):
            raise ValueError(f"num_targets must be in 2..18, got {num_targets}")
        self.num_targets = num_targets
        self.num_dists = num_dists
        super().__init__(room_size=room_size, num_rows=num_rows, num_cols=num_cols, **kwargs)

    def gen_mission(self) -> None:
        self.connect_all()
        targets = self.place_objects()
        self.place_agent()
        self.check_objs_reachable()
        self.instrs = self.chain_mission(targets)

    def place_objects(self) -> list[tuple[str, str]]:
        """K uniquely described targets, consecutive ones in different rooms, and
        distractors that share no description with them; returns the targets."""
        combos = [(t, c) for t in TARGET_TYPES for c in COLOR_NAMES]
        order = list(range(len(combos)))
        self.np_random.shuffle(order)
        targets = [combos[i] for i in order[: self.num_targets]]
        others = [combos[i] for i in order[self.num_targets:]]
        last_room: tuple[int, int] | None = None
        self.target_rooms: list[tuple[int, int]] = []
        for kind, color in targets:
            while True:  # consecutive targets in different rooms: long horizons
                room = (self._rand_int(0, self.num_cols), self._rand_int(0, self.num_rows))
                if room != last_room:
                    break
            self.add_object(room[0], room[1], kind, color)
            self.target_rooms.append(room)
            last_room = room
        for _ in range(self.num_dists):
            kind, color = self._rand_elem(others)
            self.add_object(self._rand_int(0, self.num_cols), self._rand_int(0, self.num_rows),
                            kind, color)
        return targets

    def chain_mission(self, targets: list[tuple[str, str]]) -> OrderedInstr:
        """The ordered go-to chain, phrased with one of ``PATTERNS``."""
        instrs = [GoToInstr(ObjDesc(kind, color)) for kind, color in targets]
        phrases = [f"the {color} {kind}" for kind, color in targets]
        first, middle, last = self._rand_elem(PATTERNS)
        text = first.format(phrases[0])
        text += "".join(middle.format(p) for p in phrases[1:-1]) + last.format(phrases[-1])
        return OrderedInstr(instrs, text)

    def validate_instrs(self, instr: Any) -> None:
        if isinstance(instr, OrderedInstr):
            for part in instr.instrs:
                super().validate_instrs(part)
            return
        super().validate_instrs(instr)

    def num_navs_needed(self, instr: Any) -> int:
        if isinstance(instr, OrderedInstr):
            return len(instr.instrs)
        return super().num_navs_needed(instr)
