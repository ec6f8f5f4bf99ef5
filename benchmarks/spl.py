"""SPL and time per step of the stack, BabyAI's bot, the layout-aware searchers and the
oracle, on the same seeds.

The rows of one run, so their ratios are measured rather than recalled:

- ``full``: the rule-based MA-CoNav stack (no privileged information);
- ``babyai-bot``: BabyAI's expert bot (PRIVILEGED: it reads the full grid and the
  instruction's ground truth; BabyAI object suites only);
- ``layout-nearest`` and ``layout-expected``: the searchers of ``maconav.tasks.ceiling``
  (PRIVILEGED floor plan, no knowledge of where the objects are): the SPL an agent would
  reach if it knew the rooms and only had to find the targets;
- ``oracle``: the shortest plan of ``maconav.tasks.oracle`` executed through the robot
  (PRIVILEGED; its SPL is 1 by definition, its time is the BFS that plans it).

Each row is scored by the same judge: planned rows are executed through the robot.
``agent ms/step`` is the mean decision time per action (the agents' wall time, the
bot's, or the planner's; one warm-up episode is run first and not counted) and
``env ms/step`` the robot's (observe + execute).

    python benchmarks/spl.py --suite babyai-gotoseq --episodes 50
    python benchmarks/spl.py --suite chain-3 --episodes 200 --rows full layout-expected
    python benchmarks/spl.py --suite chain-3 --episodes 200 --rows layout-soonest --slack 40
"""

from __future__ import annotations

import argparse
import json
import math
import time
from collections.abc import Callable
from typing import Any

from maconav.config import RunConfig
from maconav.eval.metrics import EpisodeMetrics, episode_metrics
from maconav.eval.runner import run_episode
from maconav.eval.stats import bootstrap_intervals
from maconav.robots.minigrid import MiniGridJudge
from maconav.tasks.ceiling import ORDERS, FloorPlan, SoonestFound, layout_search_plan
from maconav.tasks.oracle import shortest_plan
from maconav.tasks.suites import get_suite
from maconav.types import Action

AGENT_ROWS = ("full", "babyai-bot")
PLANNED_ROWS = (*ORDERS, "oracle")


def _planner(name: str, slack: float) -> Callable[[MiniGridJudge], list[Action]]:
    if name == "oracle":
        return shortest_plan
    order = SoonestFound(slack) if name == SoonestFound.name else ORDERS[name]
    return lambda judge: layout_search_plan(judge, order)


def _row(name: str, metrics: list[EpisodeMetrics], agents_s: float,
         env_s: float) -> dict[str, Any]:
    n, actions = len(metrics), sum(m.NL for m in metrics)
    spl = [m.spl or 0.0 for m in metrics]  # every row knows L*: no term is None
    low, high = bootstrap_intervals(metrics)["SPL"] or (math.nan, math.nan)
    return {"row": name, "episodes": n, "SR": round(sum(m.success for m in metrics) / n, 3),
            "SPL": round(sum(spl) / n, 3), "SPL_95": [round(low, 3), round(high, 3)],
            "NL": round(actions / n, 1),
            "agent_ms_per_step": round(1000 * agents_s / actions, 3),
            "env_ms_per_step": round(1000 * env_s / actions, 3), "spl_per_episode": spl}


def _planned_episode(suite_name: str, seed: int, planner: Callable[[MiniGridJudge],
                     list[Action]]) -> tuple[EpisodeMetrics, float, float]:
    """Plan a privileged episode and execute it through the robot."""
    with get_suite(suite_name).make_robot(seed) as robot:
        robot.reset()
        judge = robot.judge
        judge.oracle_actions = len(shortest_plan(judge))
        started = time.perf_counter()
        plan = planner(judge)
        planned = time.perf_counter() - started
        started = time.perf_counter()
        for action in plan:
            robot.execute(action)
        executed = time.perf_counter() - started
        metrics = episode_metrics(judge.report())
    return metrics, planned, executed


def measure(suite_name: str, episodes: int, seed_offset: int, rows: list[str],
            slack: float = SoonestFound().slack) -> list[dict[str, Any]]:
    if any(r in ORDERS for r in rows):  # refuse a level without rooms before any run
        with get_suite(suite_name).make_robot(seed_offset) as robot:
            robot.reset()
            FloorPlan.from_judge(robot.judge)
    out = []
    for name in (r for r in rows if r in AGENT_ROWS):
        config = RunConfig(suite=suite_name, ablation=name, seed_offset=seed_offset)
        metrics, agents_s, env_s = [], 0.0, 0.0
        run_episode(config, 0)  # warm-up (lazy imports, caches), not counted
        for index in range(episodes):
            result = run_episode(config, index)
            metrics.append(result.metrics)
            agents_s += result.timing.agents_s
            env_s += result.timing.env_s
        out.append(_row(name, metrics, agents_s, env_s))
    for name in (r for r in rows if r in PLANNED_ROWS):
        metrics, agents_s, env_s = [], 0.0, 0.0
        for seed in range(seed_offset, seed_offset + episodes):
            episode, planned, executed = _planned_episode(suite_name, seed,
                                                          _planner(name, slack))
            metrics.append(episode)
            agents_s += planned
            env_s += executed
        out.append(_row(name, metrics, agents_s, env_s))
    return sorted(out, key=lambda row: rows.index(row["row"]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suite", default="babyai-gotoseq")
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--seed-offset", type=int, default=0)
    parser.add_argument("--rows", nargs="+", default=[*AGENT_ROWS, *PLANNED_ROWS],
                        choices=[*AGENT_ROWS, *PLANNED_ROWS],
                        help="the rows to run, the first one the reference (default: all)")
    parser.add_argument("--slack", type=float, default=SoonestFound().slack,
                        help="the layout-soonest row's slack (see maconav.tasks.ceiling)")
    parser.add_argument("--json-out", help="write the rows with every episode's SPL here")
    args = parser.parse_args()
    try:
        rows = measure(args.suite, args.episodes, args.seed_offset, args.rows, args.slack)
    except ValueError as exc:  # e.g. a layout row on a level without a room grid
        parser.error(str(exc))
    stack = rows[0]
    print(f"{args.suite}, seeds {args.seed_offset}..{args.seed_offset + args.episodes - 1}")
    print(f"{'row':>16} {'SR':>6} {'SPL':>6} {'SPL 95 %':>13} {'NL':>7} {'agent ms/step':>14} "
          f"{'env ms/step':>12} {'SPL vs ' + stack['row']:>22} {'time vs ' + stack['row']:>23}")
    for row in rows:
        low, high = row["SPL_95"]
        print(f"{row['row']:>16} {row['SR']:6.3f} {row['SPL']:6.3f} {low:6.3f}–{high:<6.3f} "
              f"{row['NL']:7.1f} {row['agent_ms_per_step']:14.3f} {row['env_ms_per_step']:12.3f} "
              f"{row['SPL'] / stack['SPL']:22.3f} "
              f"{row['agent_ms_per_step'] / stack['agent_ms_per_step']:23.3f}")
    print(json.dumps([{k: v for k, v in row.items() if k != "spl_per_episode"} for row in rows]))
    if args.json_out:
        with open(args.json_out, "w", encoding="utf-8") as f:
            json.dump({"suite": args.suite, "seed_offset": args.seed_offset, "rows": rows}, f)


if __name__ == "__main__":
    main()
