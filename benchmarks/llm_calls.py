"""LLM calls per step under the ``paper`` and ``economy`` schedules.

Every role (planner, observer, executor, global reflector) is LLM-driven, and
the model is the mirror (``MirrorBackend``: it answers as the rule-based agents
would), so trajectories are the rule-based ones and the counts are what a real
model would be asked. A step is one action (Stop included); calls are the
ledger's (re-asks count, skipped calls recorded as ``cached`` do not).

    python benchmarks/llm_calls.py --suite chain-3 --episodes 5
"""

from __future__ import annotations

import argparse
import json
from typing import Any

from maconav.agents.llm import LLM_ROLES, MirrorBackend, Schedule, install_llm_agents
from maconav.config import RunConfig
from maconav.eval.ablation_rows import get_ablation
from maconav.llm.accounting import CallLedger
from maconav.llm.backend import LLMBackend
from maconav.tasks.judge import JudgeReport
from maconav.tasks.suites import get_suite
from maconav.types import EpisodeRecord


def run_episode(suite_name: str, seed: int, backend: LLMBackend, ledger: CallLedger,
                schedule: Schedule | str) -> tuple[EpisodeRecord, JudgeReport]:
    """One episode of the full ablation's stack with every LLM role on ``backend``."""
    suite = get_suite(suite_name)
    master = get_ablation("full").build(RunConfig(suite=suite_name), suite.cell_size)
    install_llm_agents(master, dict.fromkeys(LLM_ROLES, backend), ledger, schedule=schedule)
    with suite.make_robot(seed) as robot:
        robot.reset()
        record = master.run_episode(robot, robot.env.mission)
        return record, robot.judge.report()


def calls_per_step(suite_name: str, seeds: list[int], schedule: Schedule | str
                   ) -> dict[str, Any]:
    """Calls, steps and successes summed over ``seeds``; calls per step, overall and by role."""
    ledger = CallLedger()
    steps = successes = 0
    for seed in seeds:
        record, report = run_episode(suite_name, seed, MirrorBackend(), ledger, schedule)
        steps += record.num_actions
        successes += report.success
    totals = ledger.totals()
    return {
        "schedule": Schedule(schedule).value, "episodes": len(seeds), "steps": steps,
        "successes": successes, "calls": totals.calls, "skipped": totals.cached,
        "calls_per_step": round(totals.calls / steps, 3),
        "by_role": {role: round(t.calls / steps, 3) for role, t in ledger.by_role().items()},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--suite", default="chain-3")
    parser.add_argument("--episodes", type=int, default=5)
    parser.add_argument("--seed-offset", type=int, default=0)
    args = parser.parse_args()
    seeds = get_suite(args.suite).seeds(args.episodes, args.seed_offset)
    rows = [calls_per_step(args.suite, seeds, schedule) for schedule in Schedule]
    for row in rows:
        print(json.dumps(row))
    paper, economy = (row["calls_per_step"] for row in rows)
    print(f"{args.suite}, {args.episodes} episodes: {paper:.2f} LLM calls per step (paper), "
          f"{economy:.2f} (economy), economy/paper = {economy / paper:.2f}")


if __name__ == "__main__":
    main()
