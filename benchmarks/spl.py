"""SPL and time per step of the stack, BabyAI's bot and the oracle, on the same seeds.

Three rows in one run, so their ratios are measured rather than recalled:

- ``full``: the rule-based MA-CoNav stack (no privileged information);
- ``babyai-bot``: BabyAI's expert bot (PRIVILEGED: it reads the full grid and the
  instruction's ground truth; BabyAI object suites only);
- ``oracle``: the shortest plan of ``maconav.tasks.oracle`` executed through the robot
  (PRIVILEGED; its SPL is 1 by definition, its time is the BFS that plans it).

Each row is scored by the same judge. ``agent ms/step`` is the mean decision time per
action (the agents' wall time, the bot's, or the oracle's search; one warm-up episode
is run first and not counted) and ``env ms/step`` the robot's (observe + execute).

    python benchmarks/spl.py --suite babyai-gotoseq --episodes 50
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

from maconav.config import RunConfig
from maconav.eval.metrics import episode_metrics
from maconav.eval.runner import run_episode
from maconav.tasks.oracle import shortest_plan
from maconav.tasks.suites import get_suite

ROWS = ("full", "babyai-bot")


def _row(name: str, spl: list[float], success: list[bool], actions: int, agents_s: float,
         env_s: float) -> dict[str, Any]:
    n = len(spl)
    return {"row": name, "episodes": n, "SR": round(sum(success) / n, 3),
            "SPL": round(sum(spl) / n, 3), "NL": round(actions / n, 1),
            "agent_ms_per_step": round(1000 * agents_s / actions, 3),
            "env_ms_per_step": round(1000 * env_s / actions, 3)}


def _oracle_episode(suite_name: str, seed: int) -> tuple[float, bool, int, float, float]:
    """Plan the oracle's shortest episode and execute it through the robot."""
    with get_suite(suite_name).make_robot(seed) as robot:
        robot.reset()
        judge = robot.judge
        started = time.perf_counter()
        plan = shortest_plan(judge)
        planned = time.perf_counter() - started
        judge.oracle_actions = len(plan)
        started = time.perf_counter()
        for action in plan:
            robot.execute(action)
        executed = time.perf_counter() - started
        metrics = episode_metrics(judge.report())
    assert metrics.spl is not None
    return metrics.spl, metrics.success, metrics.NL, planned, executed


def measure(suite_name: str, episodes: int, seed_offset: int) -> list[dict[str, Any]]:
    out = []
    for name in ROWS:
        config = RunConfig(suite=suite_name, ablation=name, seed_offset=seed_offset)
        spl, success, actions, agents_s, env_s = [], [], 0, 0.0, 0.0
        run_episode(config, 0)  # warm-up (lazy imports, caches), not counted
        for index in range(episodes):
            result = run_episode(config, index)
            spl.append(result.metrics.spl or 0.0)
            success.append(result.metrics.success)
            actions += result.metrics.NL
            agents_s += result.timing.agents_s
            env_s += result.timing.env_s
        out.append(_row(name, spl, success, actions, agents_s, env_s))
    spl, success, actions, agents_s, env_s = [], [], 0, 0.0, 0.0
    for seed in range(seed_offset, seed_offset + episodes):
        s, ok, n, planned, executed = _oracle_episode(suite_name, seed)
        spl.append(s)
        success.append(ok)
        actions += n
        agents_s += planned
        env_s += executed
    out.append(_row("oracle", spl, success, actions, agents_s, env_s))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suite", default="babyai-gotoseq")
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--seed-offset", type=int, default=0)
    args = parser.parse_args()
    rows = measure(args.suite, args.episodes, args.seed_offset)
    stack = rows[0]
    print(f"{args.suite}, seeds {args.seed_offset}..{args.seed_offset + args.episodes - 1}")
    print(f"{'row':>12} {'SR':>6} {'SPL':>6} {'NL':>7} {'agent ms/step':>14} "
          f"{'env ms/step':>12} {'SPL vs full':>12} {'time vs full':>13}")
    for row in rows:
        print(f"{row['row']:>12} {row['SR']:6.3f} {row['SPL']:6.3f} {row['NL']:7.1f} "
              f"{row['agent_ms_per_step']:14.3f} {row['env_ms_per_step']:12.3f} "
              f"{row['SPL'] / stack['SPL']:12.3f} "
              f"{row['agent_ms_per_step'] / stack['agent_ms_per_step']:13.3f}")
    print(json.dumps(rows))


if __name__ == "__main__":
    main()
