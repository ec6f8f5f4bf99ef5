"""Parallel episodes: the same run with 1 and W local workers (and on Ray), timed in one
process, with the per-episode results compared.

    python benchmarks/parallel.py [--suite hazard-mixed] [--episodes 200] [--workers 2]
                                  [--ray 50]

Prints the wall time of each run, the speed-up of W workers over one, and whether every
episode's result (timings aside) is identical. ``--ray N`` also runs the first N
episodes as Ray tasks on a local Ray instance and compares them with the local runner.
Nothing is written to disk. Run it on an otherwise idle machine: the ratio is the figure.
"""

from __future__ import annotations

import argparse
import time

from maconav.config import RunConfig
from maconav.eval.runner import EpisodeResult, run_suite


def timed(config: RunConfig, workers: int, backend: str = "local"
          ) -> tuple[float, list[EpisodeResult]]:
    started = time.perf_counter()
    _, results = run_suite(config, workers=workers, backend=backend)
    return time.perf_counter() - started, results


def same(a: list[EpisodeResult], b: list[EpisodeResult]) -> bool:
    return [r.deterministic() for r in a] == [r.deterministic() for r in b]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suite", default="hazard-mixed")
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--ray", type=int, default=0, metavar="N",
                        help="also run N episodes on a local Ray instance")
    args = parser.parse_args()
    config = RunConfig(suite=args.suite, episodes=args.episodes, encoder="hashing")
    one_s, one = timed(config, 1)
    many_s, many = timed(config, args.workers)
    print(f"{args.suite}, {args.episodes} episodes")
    print(f"workers=1: {one_s:7.1f} s")
    print(f"workers={args.workers}: {many_s:7.1f} s   speed-up {one_s / many_s:.2f}x")
    print(f"per-episode results identical: {same(one, many)}")
    if args.ray:
        ray_s, on_ray = timed(config.model_copy(update={"episodes": args.ray}), args.workers,
                              "ray")
        print(f"ray ({args.workers} CPUs), {args.ray} episodes: {ray_s:7.1f} s (Ray start "
              f"included); identical to the local runner: {same(on_ray, one[:args.ray])}")


if __name__ == "__main__":
    main()
