"""Run one MA-CoNav episode from Python and print the Master's trace.

    python examples/run_episode.py [suite] [seed]
"""

from __future__ import annotations

import sys

from maconav.agents import (
    MapExecutor,
    MemoryAgent,
    RuleBasedLocalReflector,
    RuleBasedPlanner,
    SemanticObserver,
)
from maconav.eval.metrics import episode_metrics
from maconav.master import Master
from maconav.tasks.oracle import shortest_plan
from maconav.tasks.suites import get_suite


def main(suite_name: str = "chain-3", seed: int = 0) -> None:
    suite = get_suite(suite_name)
    master = Master(
        planner=RuleBasedPlanner(),
        observer=SemanticObserver(),
        executor=MapExecutor(),
        memory=MemoryAgent(),
        local=RuleBasedLocalReflector(),
    )
    with suite.make_robot(seed) as robot:
        robot.reset()
        judge = robot.judge  # ground truth: for scoring only, never shown to the agents
        judge.oracle_actions = len(shortest_plan(judge))
        instruction = robot.env.mission
        print(f"instruction: {instruction}")
        record = master.run_episode(robot, instruction, on_event=lambda event: print(
            f"t={event.t:3d} {event.phase:>10} → {event.next_phase:<10} "
            f"[{event.agent}] {event.summary}"))
        metrics = episode_metrics(judge.report())
    print(f"{record.final_phase}: {record.reason}")
    print(f"NL={metrics.NL} L*={judge.oracle_actions} SR={metrics.success:d} "
          f"SPL={metrics.spl:.3f} KPA={metrics.key_points_reached}/{metrics.key_points}")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "chain-3",
         int(sys.argv[2]) if len(sys.argv) > 2 else 0)
