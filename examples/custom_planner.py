"""Replace one agent with your own class and run a suite with it, through the harness.

The planner below satisfies ``maconav.agents.Planner`` without inheriting from
anything: it decomposes with the rule-based parser, but visits interchangeable
targets ("go to A and go to B") strictly in the order the instruction names
them, and verifies with a stricter threshold. Swap in an LLM call, a learned
model, or anything else with the same two methods.

``build`` is what ``--agents`` names: it takes the run config and returns the roles it
replaces; every other role keeps the configured stack. The run gets everything a
built-in stack gets (run directory, traces, resume, workers, report, compare):

    python examples/custom_planner.py [suite] [episodes] [out]
    cd examples && maconav eval --suite babyai-gotoseq --episodes 10 --agents custom_planner:build
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path

from maconav.agents import RuleBasedPlanner
from maconav.config import RunConfig
from maconav.eval.metrics import format_table
from maconav.eval.runner import run_suite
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


def build(config: RunConfig) -> dict[str, object]:
    """Role → agent for one episode (``--agents custom_planner:build``)."""
    return {"planner": InOrderPlanner()}


def main(suite: str = "babyai-gotoseq", episodes: int = 10, out: Path | None = None) -> None:
    module = Path(__file__).stem  # importable by name: the script's folder is on sys.path
    config = RunConfig(suite=suite, episodes=episodes, agents=f"{module}:build")
    metrics, _ = run_suite(config, out=out)
    print(format_table({f"{suite} (in-order planner)": metrics}))


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "babyai-gotoseq",
         int(sys.argv[2]) if len(sys.argv) > 2 else 10,
         Path(sys.argv[3]) if len(sys.argv) > 3 else None)
