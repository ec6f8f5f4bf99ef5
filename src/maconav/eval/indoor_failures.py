"""Why an indoor episode failed, from the judge's side: a failure breakdown.

The agents' record says which subtask was focused at each step; replaying the episode's
actions in a fresh environment says which cell the robot faced or stood on when each
subtask was left (the agents believed it done). Against the episode's key points that
gives, for the first key point the judge never saw reached, one cause:

- ``parse``: the plan has another number of subtasks, or the subtask names another
  category than the key point's object;
- ``wrong room``: the agents stopped at an object of the key point's category in another
  room (a look-alike the room qualifier rules out);
- ``look-alike``: an object of that category in the right room (colour, state or relation
  ruled it out);
- ``other object``: something of another category, or nothing at all;
- ``place skipped``: a room, region or doorway key point passed without entering it;
- ``timeout`` / ``stuck``: the episode ended without the agents believing every subtask
  done (the step budget, or nothing left to explore).
"""

from __future__ import annotations

import json
import re
from collections import Counter
from collections.abc import Sequence
from pathlib import Path

from maconav.agents.planner import InstructionError, RuleBasedPlanner
from maconav.eval.runner import EpisodeResult
from maconav.scenes.layout import SceneMap
from maconav.types import Action, EpisodeRecord

CAUSES = ("parse", "wrong room", "look-alike", "other object", "place skipped", "timeout",
          "stuck", "order")


def failure_cause(suite_name: str, seed: int, record: EpisodeRecord) -> str | None:
    """The cause of a failed episode (one of :data:`CAUSES`), None if it succeeded. The
    episode's actions are replayed on a fresh robot of the suite, whose judge says which
    key points were reached."""
    plan = record.plan.subtasks if record.plan is not None else []
    return cause(suite_name, seed, [s.action for s in record.steps],
                 [s.subtask for s in record.steps], [s.landmark.label for s in plan],
                 record.final_phase, record.reason)


def result_cause(suite_name: str, result: EpisodeResult, trace: Path) -> str | None:
    """:func:`failure_cause` from a run directory: the focused subtask of each action is
    the ``[sK]`` of the perception event before it in the trace; the plan is the
    rule-based planner's reading of the instruction."""
    focus: list[int | None] = []
    current: int | None = None
    for line in trace.read_text(encoding="utf-8").splitlines():
        event = json.loads(line)
        if event.get("phase") == "PERCEPTION":
            match = re.match(r"\[s(\d+)\]", event.get("summary", ""))
            current = int(match.group(1)) if match else current
        elif event.get("phase") == "ACTION":
            focus.append(current)
    actions = [Action(a) for a in result.actions]
    try:
        labels = [s.landmark.label for s in
                  RuleBasedPlanner().decompose(result.instruction, []).subtasks]
    except InstructionError:
        labels = []
    return cause(suite_name, result.seed, actions, focus[:len(actions)], labels,
                 result.final_phase, result.reason)


def cause(suite_name: str, seed: int, actions: Sequence[Action],
          focus: Sequence[int | None], labels: Sequence[str | None], final_phase: str,
          reason: str) -> str | None:
    """The cause of a failure from the actions, the focused subtask per action and the
    plan's categories (module doc); None if the replayed episode succeeded."""
    from maconav.tasks.suites import get_suite

    robot = get_suite(suite_name).make_robot(seed)
    robot.reset()
    env = robot.env
    episode = env.episode  # type: ignore[attr-defined]
    scene_map = SceneMap(episode.scene)
    key_points = episode.key_points
    left: dict[int, tuple[int, int]] = {}
    for i, action in enumerate(actions):
        robot.execute(action)
        front = (int(env.front_pos[0]), int(env.front_pos[1]))
        now = focus[i] if i < len(focus) else None
        nxt = focus[i + 1] if i + 1 < len(focus) else None
        if now is not None and nxt != now:
            left[now] = front
    report = robot.judge.report()
    robot.close()
    if report.success:
        return None
    missed = next((k for k, t in enumerate(report.reached_at) if t is None), None)
    if missed is None:
        return "order"  # every key point reached, but no Stop after the last one
    if final_phase != "DONE":
        return "timeout" if "budget" in reason or "step" in reason else "stuck"
    if len(labels) != len(key_points):
        return "parse"
    kp = key_points[missed]
    if kp.kind == "region":
        return "place skipped"
    target = scene_map.objects[kp.ref]
    if labels[missed] != target.category:
        return "parse"
    if missed not in left:
        return "other object"
    faced = scene_map.object_at.get(left[missed])
    if faced is None or scene_map.objects[faced].category != target.category:
        return "other object"
    if scene_map.room_of(faced) != scene_map.room_of(kp.ref):
        return "wrong room"
    return "look-alike"


def run_causes(suite_name: str, results: Sequence[EpisodeResult], traces: Path
               ) -> dict[str, int]:
    """The breakdown of a run directory's failed episodes (``traces/episode-NNNNN.jsonl``)."""
    causes = []
    for r in results:
        trace = traces / f"episode-{r.index:05d}.jsonl"
        if not r.metrics.success and trace.exists():
            found = result_cause(suite_name, r, trace)
            if found is not None:
                causes.append(found)
    return breakdown(causes)


def breakdown(causes: list[str]) -> dict[str, int]:
    """Counts per cause, in :data:`CAUSES` order (zeros left out)."""
    counts = Counter(causes)
    return {c: counts[c] for c in CAUSES if counts[c]}
