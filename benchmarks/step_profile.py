"""Where the agents' time per step goes: each sub-agent call of the full stack, timed.

Every public method of the observer, executor, planner, local reflector and memory
that the Master calls is wrapped in a timer, and so is the map's ``stats`` (the
Master's step record); the environment's ``observe`` / ``execute`` are timed as
in ``step_overhead.py``. Printed: mean milliseconds per step and the share of the
agents' total for each, then the rest of the step (the Master's own bookkeeping).

    python benchmarks/step_profile.py --suite chain-3 --episodes 20 [--clock cpu]
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from collections.abc import Callable
from typing import Any

from step_overhead import CLOCKS, TimedRobot

from maconav.config import RunConfig
from maconav.eval.ablation_rows import get_ablation
from maconav.map import GeoTopoMap
from maconav.tasks.suites import get_suite

#: (Master attribute, methods) that are timed.
TIMED = (
    ("observer", ("describe",)),
    ("executor", ("choose", "update_map", "decide", "alternative", "on_mismatch",
                  "note_risk")),
    ("planner", ("decompose", "verify")),
    ("local", ("pre_check", "post_check")),
    ("memory", ("retrieve", "risk", "record", "store")),
)


def _wrap(owner: Any, name: str, label: str, spent: dict[str, float],
          clock: Callable[[], float]) -> None:
    method: Callable[..., Any] = getattr(owner, name)

    def timed(*args: Any, **kwargs: Any) -> Any:
        started = clock()
        try:
            return method(*args, **kwargs)
        finally:
            spent[label] += clock() - started

    setattr(owner, name, timed)


def profile(suite_name: str, episodes: int, seed_offset: int,
            clock_name: str = "wall") -> dict[str, Any]:
    clock = CLOCKS[clock_name]
    suite = get_suite(suite_name)
    config = RunConfig(suite=suite_name)
    spent: dict[str, float] = defaultdict(float)
    steps = 0
    total = env = 0.0
    _wrap(GeoTopoMap, "stats", "map.stats", spent, clock)
    for seed in range(seed_offset, seed_offset + episodes):
        robot = TimedRobot(suite.make_robot(seed), clock)
        robot.reset()
        master = get_ablation("full").build(config, suite.cell_size)
        for attr, names in TIMED:
            agent = getattr(master, attr)
            if agent is not None:
                for name in names:
                    _wrap(agent, name, f"{attr}.{name}", spent, clock)
        robot.spent = 0.0
        started = clock()
        record = master.run_episode(robot, robot.robot.env.mission)
        total += clock() - started
        env += robot.spent
        steps += len(record.steps)
        robot.close()
    agents = total - env
    out: dict[str, Any] = {"suite": suite_name, "episodes": episodes, "clock": clock_name,
                           "steps": steps,
                           "env_ms_per_step": round(1000 * env / steps, 3),
                           "agents_ms_per_step": round(1000 * agents / steps, 3), "parts": {}}
    for label, seconds in sorted(spent.items(), key=lambda kv: -kv[1]):
        out["parts"][label] = {"ms_per_step": round(1000 * seconds / steps, 3),
                               "share": round(seconds / agents, 3)}
    rest = agents - sum(spent.values())
    out["parts"]["master (rest)"] = {"ms_per_step": round(1000 * rest / steps, 3),
                                     "share": round(rest / agents, 3)}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suite", default="chain-3")
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--seed-offset", type=int, default=0)
    parser.add_argument("--clock", choices=sorted(CLOCKS), default="wall")
    args = parser.parse_args()
    result = profile(args.suite, args.episodes, args.seed_offset, args.clock)
    print(f"{result['suite']}: {result['episodes']} episodes, {result['steps']} steps; "
          f"env {result['env_ms_per_step']} ms/step, agents {result['agents_ms_per_step']}")
    for label, part in result["parts"].items():
        print(f"  {label:>22}: {part['ms_per_step']:7.3f} ms/step  {100 * part['share']:5.1f} %")
    print(json.dumps(result))


if __name__ == "__main__":
    main()
