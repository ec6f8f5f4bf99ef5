"""Print generated composite instructions for each indoor scenario (20 each by default).

    python benchmarks/indoor_instructions.py [--count 20] [--seed-offset 0] [--key-points]

Episode ``i`` of scenario S is ``indoor-S`` seed ``seed_offset + i``: the same scene and
instruction the suite runs.
"""

from __future__ import annotations

import argparse

from maconav.scenes.generators import SCENARIOS, generate_episode


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=20)
    parser.add_argument("--seed-offset", type=int, default=0)
    parser.add_argument("--key-points", action="store_true", help="list each key point too")
    parser.add_argument("--scenario", choices=SCENARIOS, action="append")
    args = parser.parse_args()
    for scenario in args.scenario or SCENARIOS:
        print(f"## indoor-{scenario}\n")
        for i in range(args.count):
            seed = args.seed_offset + i
            episode = generate_episode(scenario, seed)
            print(f"{i + 1}. (seed {seed}) {episode.instruction}")
            if args.key_points:
                for k in episode.key_points:
                    print(f"   - {k.kind}: {k.phrase}  [{k.ref}]")
        print()


if __name__ == "__main__":
    main()
