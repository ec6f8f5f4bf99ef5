"""Hand-written scenes whose tasks use English the generator does not write: the rule-based
stack must do every task (all key points, in order, then Stop).

- ``examples/scenes/my_flat.toml``: synonyms ("couch", "television", "desk chair",
  "coffee maker"), "opposite" / "facing", "the sink there", "come back to", a glass door
  among plain doors, two look-alike sofas (at d660508: 1 task of 4);
- ``examples/scenes/my_office.toml``: "the water cooler by the glass door", "that glass
  door", "the grey one against the wall", "the TV opposite the table" (at d660508: 3 of 5).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from maconav.config import RunConfig
from maconav.eval.runner import run_episode

SCENES = Path(__file__).resolve().parents[2] / "examples" / "scenes"
TASKS = [("my_flat.toml", t) for t in range(4)] + [("my_office.toml", t) for t in range(5)]


@pytest.mark.parametrize(("scene", "task"), TASKS)
def test_every_hand_written_task_succeeds(scene: str, task: int) -> None:
    result = run_episode(RunConfig(suite=f"scene:{SCENES / scene}"), task)
    metrics = result.metrics
    assert metrics.key_points_reached == metrics.key_points, result.plan
    assert metrics.success, result.reason
