"""Failure breakdown of the rule-based stack on an indoor suite (judge side).

    python benchmarks/indoor_failures.py --suite indoor-mixed --episodes 50 [--seed-offset 0]

Runs the episodes, then replays each failed one to name its cause
(:mod:`maconav.eval.indoor_failures`): parse, wrong room, look-alike, other object,
place skipped, timeout, stuck. ``-v`` prints each failed episode's cause and instruction.
"""

from __future__ import annotations

import argparse

from maconav.config import RunConfig
from maconav.eval.indoor_failures import breakdown, failure_cause
from maconav.eval.runner import run_episode
from maconav.types import EpisodeRecord


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suite", default="indoor-mixed")
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--seed-offset", type=int, default=0)
    parser.add_argument("-v", "--verbose", action="store_true")
    args = parser.parse_args()
    config = RunConfig(suite=args.suite, seed_offset=args.seed_offset)
    causes = []
    for i in range(args.episodes):
        records: list[EpisodeRecord] = []
        result = run_episode(config, i, on_record=records.append)
        cause = failure_cause(args.suite, result.seed, records[0])
        if cause is not None:
            causes.append(cause)
            if args.verbose:
                print(f"seed {result.seed}: {cause}: {result.instruction}")
    print(f"{args.suite}, {args.episodes} episodes from seed {args.seed_offset}: "
          f"{args.episodes - len(causes)} succeeded; failures: {breakdown(causes)}")


if __name__ == "__main__":
    main()
