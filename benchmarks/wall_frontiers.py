"""What frontiers that turn out to be walls cost the stack (a PRIVILEGED diagnostic).

A frontier is a mapped open cell next to an unseen one. When every unseen neighbour of
the frontier the executor heads for is a wall in truth, the trip shows nothing new:
the four views missed a wall, not a room. This script runs the stack twice on the same
seeds, as it is and with such frontiers hidden from it by the simulator's ground truth
(unless no other frontier is left), and counts how many exploring decisions went to
one. The second run reads ground truth and is no agent: it measures what a perfect
wall prior could be worth, which no observation gives.

    python benchmarks/wall_frontiers.py --suite babyai-gotoseq --episodes 100
"""

from __future__ import annotations

import argparse
import contextlib
import json
import statistics
from collections.abc import Iterator
from typing import Any

from maconav.agents.executor import MapExecutor
from maconav.config import RunConfig
from maconav.eval.ablation_rows import get_ablation
from maconav.eval.metrics import episode_metrics
from maconav.map import HEADINGS, CellStatus, GeoTopoMap
from maconav.robots.minigrid import MiniGridJudge
from maconav.tasks.oracle import shortest_plan
from maconav.tasks.suites import get_suite


def _wall_only(world: GeoTopoMap, judge: MiniGridJudge, vertex: int) -> bool:
    """Every unseen lattice neighbour of ``vertex`` is a wall (or off the grid) in truth."""
    i, j = world.lattice(vertex)
    unseen = [(i + di, j + dj) for di, dj in HEADINGS
              if (u := world.vertex_of(i + di, j + dj)) is None
              or world.status(u) is CellStatus.UNKNOWN]
    if not unseen:
        return False
    env = judge.env
    for a, b in unseen:
        x, y = judge.grid_cell(a * world.step, b * world.step)
        inside = 0 <= x < env.width and 0 <= y < env.height
        thing = env.grid.get(x, y) if inside else None
        if inside and (thing is None or thing.type != "wall"):
            return False
    return True


@contextlib.contextmanager
def _patched(judge: MiniGridJudge, hide: bool, tally: dict[str, int]) -> Iterator[None]:
    """Count the exploring decisions that go to wall-only frontiers; with ``hide``, keep
    those frontiers from the executor while another one is left."""
    frontiers, first_step = GeoTopoMap.frontiers, MapExecutor._first_step

    def hidden(world: GeoTopoMap) -> list[int]:
        found = frontiers(world)
        return [v for v in found if not _wall_only(world, judge, v)] or found

    def counted(executor: MapExecutor, start: Any, goal: Any, parent: Any, why: str) -> Any:
        if why.startswith("exploring"):
            tally["exploring"] += 1
            tally["wall-only"] += _wall_only(executor.map, judge, goal[0])
        return first_step(executor, start, goal, parent, why)

    try:
        if hide:
            GeoTopoMap.frontiers = hidden  # type: ignore[method-assign]
        MapExecutor._first_step = counted  # type: ignore[method-assign]
        yield
    finally:
        GeoTopoMap.frontiers = frontiers  # type: ignore[method-assign]
        MapExecutor._first_step = first_step  # type: ignore[method-assign]


def measure(suite_name: str, episodes: int, seed_offset: int, hide: bool) -> dict[str, Any]:
    suite = get_suite(suite_name)
    config = RunConfig(suite=suite_name)
    spl, tally = [], {"exploring": 0, "wall-only": 0}
    for seed in range(seed_offset, seed_offset + episodes):
        navigator = get_ablation("full").navigator_for(config, suite.cell_size)
        with suite.make_robot(seed) as robot:
            robot.reset()
            judge = robot.judge
            judge.oracle_actions = len(shortest_plan(judge))
            with _patched(judge, hide, tally):
                navigator.run_episode(robot, robot.env.mission)
            spl.append(episode_metrics(judge.report()).spl or 0.0)
    return {"row": "walls hidden (privileged)" if hide else "the stack",
            "SPL": round(statistics.mean(spl), 3), **tally}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suite", default="babyai-gotoseq")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed-offset", type=int, default=0)
    args = parser.parse_args()
    rows = [measure(args.suite, args.episodes, args.seed_offset, hide) for hide in (False, True)]
    print(f"{args.suite}, seeds {args.seed_offset}..{args.seed_offset + args.episodes - 1}")
    for row in rows:
        print(f"{row['row']:>26}: SPL {row['SPL']:.3f}; {row['wall-only']} of "
              f"{row['exploring']} exploring decisions went to a wall-only frontier")
    print(json.dumps(rows))


if __name__ == "__main__":
    main()
