"""examples/scenes/my_flat.toml: a hand-written flat whose tasks use English the generator
does not write (synonyms, "opposite" / "facing", "the sink there", "come back to"), a
glass door among plain doors and two look-alike sofas. The rule-based stack must do every
task: all key points, in order, then Stop (at d660508 it did one task of four)."""

from __future__ import annotations

from pathlib import Path

import pytest

from maconav.config import RunConfig
from maconav.eval.runner import run_episode

FLAT = Path(__file__).resolve().parents[2] / "examples" / "scenes" / "my_flat.toml"


@pytest.mark.parametrize("task", range(4))
def test_every_hand_written_task_of_the_flat_succeeds(task: int) -> None:
    result = run_episode(RunConfig(suite=f"scene:{FLAT}"), task)
    assert result.metrics.key_points_reached == result.metrics.key_points == 4, result.plan
    assert result.metrics.success, result.reason
