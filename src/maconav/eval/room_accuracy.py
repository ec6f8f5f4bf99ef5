"""How well the agents named the rooms they walked through (judge side).

The agents' record carries, for every cell the robot stood on, the room label their own
map gives it at the end of the episode (``record.extra["rooms"]``, odometry frame; see
:func:`maconav.agents.rooms.visited_labels`). Against the scene's rooms, a label is
right when it is the room's name, its type, or the last words of its name ("office" for
"main office"); ``unknown`` is wrong. Cells in no room (doorways, doors) are not counted.
``room_accuracy`` is right cells / counted cells, None when the suite has no rooms.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any


def label_fits(label: str, name: str, type_: str) -> bool:
    """Does the agents' label name this room?

    >>> label_fits("office", "lab office", "office"), label_fits("kitchen", "study", "office")
    (True, False)
    """
    return label in (name, type_) or name.endswith(" " + label)


def room_accuracy(judge: Any, labels: Sequence[Sequence[Any]] | None) -> tuple[int, int] | None:
    """(right, counted) visited cells of a scene episode, None for a suite without rooms
    or a record without labels."""
    episode = getattr(judge, "episode", None)
    if episode is None or labels is None:
        return None
    rooms = {c: (room.name, room.type) for room in episode.scene.rooms for c in room.cells()}
    right = counted = 0
    for x, y, label in labels:
        room = rooms.get(judge.grid_cell(x, y))
        if room is not None:
            counted += 1
            right += label_fits(str(label), *room)
    return right, counted
