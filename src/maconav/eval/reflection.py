"""Reflection tallies of one episode, from the logged events and the judge's ground truth.

- A step is **flagged** when local reflection raised a flag on it: a vetoing
  pre-check, or a post-check mismatch.
- A flag is **real** when the problem exists in the simulator:
  - a mismatch is real by definition, because the action did fail;
  - a vetoed MoveForward is real when, on the true grid, it would not have moved
    (glass, wall, object) or would have raised the oracle's distance-to-go.
- A subtask is **triggered** when a flag fell while it was in focus. It is
  **completed after the trigger** when the judge saw its key point reached after
  the first flag.
- A **retrieval** is a risk query whose top-1 experience cleared τ_risk (the
  memory agent returned it as a risk alert): one for a proposed MoveForward, or
  one for a floor cue seen on the map (``at``). It is **relevant** when that
  experience's cause names the hazard that is truly there: a transparent
  obstacle when the cell checked is glass, a dead end when the robot stands in
  one.

These counts feed EDR, RA, RSR, MRA and the hit rate (``eval.metrics``).
"""

from __future__ import annotations

from maconav.agents.reflection import DEAD_END, TRANSPARENT
from maconav.eval.metrics import ReflectionCounts
from maconav.robots.minigrid import DIR_VEC, MiniGridJudge
from maconav.tasks.oracle import Oracle, oracle_for
from maconav.types import Action, EpisodeRecord, StepRecord


def _flagged(step: StepRecord) -> bool:
    return any(e.flagged and e.kind in ("pre_check", "post_check") for e in step.reflections)


def _real(step: StepRecord, t: int, judge: MiniGridJudge, oracle: Oracle) -> bool:
    if any(e.flagged and e.kind == "post_check" for e in step.reflections):
        return True  # the action really did not do what was expected
    vetoed = next((e.action for e in step.reflections if e.kind == "veto"), None)
    if vetoed is None:
        return False
    x, y, d = judge.states[t]
    before = oracle.distance_to_go((x, y, d), t)
    nx, ny, nd, *_ = oracle.step((x, y, d, *oracle.progress_at(t)), vetoed)
    if vetoed is Action.MOVE_FORWARD and (nx, ny) == (x, y):
        return True
    return oracle.distance_to_go((nx, ny, nd), t) > before


def _true_hazard(t: int, judge: MiniGridJudge) -> str | None:
    x, y, d = judge.states[t]
    ahead = (x + DIR_VEC[d][0], y + DIR_VEC[d][1])
    if ahead in getattr(judge.env, "glass_cells", ()):
        return TRANSPARENT
    if (x, y) in getattr(judge.env, "dead_end_cells", ()):
        return DEAD_END
    return None


def reflection_counts(record: EpisodeRecord, judge: MiniGridJudge) -> ReflectionCounts:
    """Tally one episode's reflection events against ground truth."""
    oracle = oracle_for(judge)
    flagged = real = retrievals = relevant = cleared = 0
    first_trigger: dict[int, int] = {}
    for t, step in enumerate(record.steps):
        if _flagged(step):
            flagged += 1
            real += _real(step, t, judge, oracle)
            if step.subtask is not None:
                first_trigger.setdefault(step.subtask, t + 1)
        for event in step.reflections:
            if event.kind != "retrieval":
                continue
            retrievals += 1
            cleared += event.flagged
            hazard = _true_hazard(t, judge) if event.at is None else (
                TRANSPARENT if judge.grid_cell(*event.at) in getattr(judge.env, "glass_cells", ())
                else None)
            relevant += hazard is not None and (event.cause or "").startswith(hazard)
    reached = judge.progress.reached_at
    completed = sum(1 for k, t in first_trigger.items()
                    if (at := reached[k] if k < len(reached) else None) is not None and at >= t)
    return ReflectionCounts(
        flagged_steps=flagged, real_flags=real, triggered_subtasks=len(first_trigger),
        triggered_subtasks_completed=completed, retrievals=retrievals,
        relevant_retrievals=relevant, cleared_retrievals=cleared,
    )
