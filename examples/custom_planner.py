"""Replace one agent with your own class and run a suite with it.

The planner below satisfies ``maconav.agents.Planner`` without inheriting from
anything: it decomposes with the rule-based parser, but visits interchangeable
targets ("go to A and go to B") strictly in the order the instruction names
them, and verifies with a stricter threshold. Swap in an LLM call, a learned
model, or anything else with the same two methods.

    python examples/custom_planner.py [suite] [episodes]
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from maconav.agents import (
    MapExecutor,
    MemoryAgent,
    Planner,
    RuleBasedLocalReflector,
    RuleBasedPlanner,
    SemanticObserver,
)
from maconav.eval.metrics import episode_metrics, format_table, suite_metrics
from maconav.master import Master
from maconav.tasks.oracle import shortest_plan
from maconav.tasks.suites import get_suite
from maconav.types import Experience, Plan, SceneDescription, StepRecord, Subtask, Verification


class InOrderPlanner:
    """Every subtask gets its own group, so the Master pursues them in written order."""

    def __init__(self) -> None:
        self.rules = RuleBasedPlanner(tau=0.99)

    def decompose(self, instruction: str, hints: list[tuple[Experience, float]]) -> Plan:
        plan = self.rules.decompose(instruction, hints)
        subtasks = [s.model_copy(update={"group": i}) for i, s in enumerate(plan.subtasks)]
        return Plan(instruction=instruction, subtasks=subtasks)

    def verify(self, subtask: Subtask, description: SceneDescription,
               history: Sequence[StepRecord]) -> Verification:
        return self.rules.verify(subtask, description, history)


def main(suite_name: str = "babyai-gotoseq", episodes: int = 10) -> None:
    planner = InOrderPlanner()
    assert isinstance(planner, Planner)  # the protocol is runtime-checkable
    suite = get_suite(suite_name)
    results = []
    for seed in suite.seeds(episodes):
        master = Master(planner=planner, observer=SemanticObserver(), executor=MapExecutor(),
                        memory=MemoryAgent(), local=RuleBasedLocalReflector())
        with suite.make_robot(seed) as robot:
            robot.reset()
            robot.judge.oracle_actions = len(shortest_plan(robot.judge))
            master.run_episode(robot, robot.env.mission)
            results.append(episode_metrics(robot.judge.report()))
    print(format_table({f"{suite_name} (in-order planner)": suite_metrics(results)}))


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "babyai-gotoseq",
         int(sys.argv[2]) if len(sys.argv) > 2 else 10)
