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

from collections import Counter

from maconav.scenes.layout import SceneMap
from maconav.types import EpisodeRecord

CAUSES = ("parse", "wrong room", "look-alike", "other object", "place skipped", "timeout",
          "stuck", "order")


def failure_cause(suite_name: str, seed: int, record: EpisodeRecord) -> str | None:
    """The cause of a failed episode (one of :data:`CAUSES`), None if it succeeded. The
    episode's actions are replayed on a fresh robot of the suite, whose judge says which
    key points were reached."""
    from maconav.tasks.suites import get_suite

    robot = get_suite(suite_name).make_robot(seed)
    robot.reset()
    env = robot.env
    episode = env.episode  # type: ignore[attr-defined]
    scene_map = SceneMap(episode.scene)
    key_points = episode.key_points
    plan = record.plan.subtasks if record.plan is not None else []
    left: dict[int, tuple[tuple[int, int], tuple[int, int]]] = {}
    for i, step in enumerate(record.steps):
        robot.execute(step.action)
        here = (int(env.agent_pos[0]), int(env.agent_pos[1]))
        front = (int(env.front_pos[0]), int(env.front_pos[1]))
        nxt = record.steps[i + 1].subtask if i + 1 < len(record.steps) else None
        if step.subtask is not None and nxt != step.subtask:
            left[step.subtask] = (here, front)
    report = robot.judge.report()
    robot.close()
    if report.success:
        return None
    reached = report.reached_at
    missed = next((k for k, t in enumerate(reached) if t is None), None)
    if missed is None:
        return "order"  # every key point reached, but no Stop after the last one
    if record.final_phase != "DONE":
        return "timeout" if "budget" in record.reason or "step" in record.reason else "stuck"
    if len(plan) != len(key_points):
        return "parse"
    kp = key_points[missed]
    subtask = plan[missed]
    if kp.kind == "region":
        return "place skipped"
    target = scene_map.objects[kp.ref]
    if subtask.landmark.label != target.category:
        return "parse"
    if missed not in left:
        return "other object"
    _, front = left[missed]
    faced = scene_map.object_at.get(front)
    if faced is None or scene_map.objects[faced].category != target.category:
        return "other object"
    if scene_map.room_of(faced) != scene_map.room_of(kp.ref):
        return "wrong room"
    return "look-alike"


def breakdown(causes: list[str]) -> dict[str, int]:
    """Counts per cause, in :data:`CAUSES` order (zeros left out)."""
    counts = Counter(causes)
    return {c: counts[c] for c in CAUSES if counts[c]}
