"""Median time per step spent in the environment and in the agents, separately.

A step is one pass of the loop that executes one action (PERCEPTION → ACTION →
EVALUATION/REFLECTION). Environment time is what the robot's ``observe`` and
``execute`` took, measured by a proxy around the robot; agent time is the rest
of the step (observer, executor with its map and BFS, planner, memory,
reflection, the Master's bookkeeping).

    python benchmarks/step_overhead.py --suite chain-3 --episodes 20 [--clock cpu] [--ablation ROW]

``--clock cpu`` times with the process's CPU time instead of the wall clock: on a
loaded machine a step that waits for a core is not charged for the wait.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from collections.abc import Callable
from typing import Any

from maconav.config import RunConfig
from maconav.eval.ablation_rows import get_ablation
from maconav.tasks.suites import get_suite

CLOCKS: dict[str, Callable[[], float]] = {"wall": time.perf_counter,
                                          "cpu": time.process_time}


class TimedRobot:
    """Forwards to a robot and accumulates the time spent inside it."""

    def __init__(self, robot: Any, clock: Callable[[], float] = time.perf_counter) -> None:
        self.robot = robot
        self.step_m = robot.step_m
        self.spent = 0.0
        self.clock = clock

    def _timed(self, name: str, *args: Any) -> Any:
        started = self.clock()
        try:
            return getattr(self.robot, name)(*args)
        finally:
            self.spent += self.clock() - started

    def reset(self) -> Any:
        return self._timed("reset")

    def pose(self) -> Any:
        return self._timed("pose")

    def observe(self) -> Any:
        return self._timed("observe")

    def execute(self, action: Any) -> Any:
        return self._timed("execute", action)

    def close(self) -> None:
        self.robot.close()

    def __enter__(self) -> TimedRobot:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def measure(suite_name: str, episodes: int, seed_offset: int,
            clock_name: str = "wall", ablation: str = "full") -> dict[str, Any]:
    clock = CLOCKS[clock_name]
    suite = get_suite(suite_name)
    config = RunConfig(suite=suite_name)
    env_times: list[float] = []
    agent_times: list[float] = []
    for seed in range(seed_offset, seed_offset + episodes):
        robot = TimedRobot(suite.make_robot(seed), clock)
        robot.reset()
        master = get_ablation(ablation).build(config, suite.cell_size)
        robot.spent = 0.0
        mark, env_mark = clock(), 0.0
        for event in master.run(robot, robot.robot.env.mission):
            if event.phase != "ACTION":
                continue
            now = clock()
            env = robot.spent - env_mark
            env_times.append(env)
            agent_times.append(now - mark - env)
            mark, env_mark = now, robot.spent
        robot.close()
    return {
        "suite": suite_name,
        "ablation": ablation,
        "episodes": episodes,
        "clock": clock_name,
        "steps": len(env_times),
        "median_env_ms": round(1000 * statistics.median(env_times), 3),
        "median_agents_ms": round(1000 * statistics.median(agent_times), 3),
        "p90_agents_ms": round(1000 * statistics.quantiles(agent_times, n=10)[-1], 3),
        "agents_s_per_episode": round(sum(agent_times) / episodes, 3),
        "agents_to_env_ratio": round(statistics.median(agent_times)
                                     / statistics.median(env_times), 2),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suite", default="chain-3")
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--seed-offset", type=int, default=0)
    parser.add_argument("--clock", choices=sorted(CLOCKS), default="wall")
    parser.add_argument("--ablation", default="full", help="a row built on the Master")
    args = parser.parse_args()
    result = measure(args.suite, args.episodes, args.seed_offset, args.clock, args.ablation)
    for key, value in result.items():
        print(f"{key:>20}: {value}")
    print(json.dumps(result))


if __name__ == "__main__":
    main()
