"""The rule-based stack and the oracle on the indoor suites: SR, SPL, KPA, OSR, NL, L*.

    python benchmarks/indoor_eval.py [--episodes 50] [--oracle 200] [--suite indoor-office ...]

For each suite: ``--oracle`` episodes replay the oracle's shortest plan through the real
environment (how many succeed), then ``--episodes`` episodes run the rule-based stack
(``full`` ablation, default budget) and are judged by the scene judge with L* from the
scene oracle. "parsed" is the mean number of subtasks the rule-based planner made of an
instruction against the mean number of key points.
"""

from __future__ import annotations

import argparse
import time

from maconav.config import RunConfig
from maconav.eval.metrics import suite_metrics
from maconav.eval.runner import run_episode
from maconav.tasks.oracle import shortest_plan
from maconav.tasks.suites import get_suite

SUITES = ["indoor-office", "indoor-lab", "indoor-home", "indoor-gym", "indoor-mixed"]


def oracle_successes(name: str, episodes: int) -> int:
    suite = get_suite(name)
    ok = 0
    for seed in range(episodes):
        robot = suite.make_robot(seed)
        robot.reset()
        for action in shortest_plan(robot.judge):
            robot.execute(action)
        ok += robot.judge.report().success
    return ok


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--oracle", type=int, default=200)
    parser.add_argument("--suite", action="append", choices=SUITES)
    args = parser.parse_args()
    print(f"{'suite':15} {'oracle':>9} {'SR':>6} {'SPL':>6} {'KPA':>6} {'OSR':>6} {'NL':>6} "
          f"{'L*':>6} {'parsed':>9} {'s/ep':>5}")
    for name in args.suite or SUITES:
        ok = oracle_successes(name, args.oracle) if args.oracle else 0
        started = time.perf_counter()
        results = [run_episode(RunConfig(suite=name), i) for i in range(args.episodes)]
        seconds = (time.perf_counter() - started) / max(1, args.episodes)
        m = suite_metrics([r.metrics for r in results])
        plan = sum(len(r.plan) for r in results) / len(results)
        kps = sum(r.metrics.key_points for r in results) / len(results)
        lstar = sum(r.oracle_actions for r in results) / len(results)
        print(f"{name:15} {ok:>4}/{args.oracle:<4} {m.SR:6.1%} {m.SPL:6.3f} {m.KPA:6.1%} "
              f"{m.OSR:6.1%} {m.NL:6.1f} {lstar:6.1f} {plan:4.1f}/{kps:<4.1f} {seconds:5.2f}")


if __name__ == "__main__":
    main()
