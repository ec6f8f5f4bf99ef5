"""Regenerate docs/img/scene-<scenario>.png: one generated episode per scenario, from above,
key points numbered in instruction order (objects outlined in yellow, regions in pink).

    python benchmarks/indoor_scene_images.py [--seed 0] [--out docs/img] [--tile 24]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from maconav.scenes.generators import SCENARIOS, generate_episode
from maconav.scenes.render import save_episode_png


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("docs/img"))
    parser.add_argument("--tile", type=int, default=24)
    args = parser.parse_args()
    for scenario in SCENARIOS:
        episode = generate_episode(scenario, args.seed)
        path = save_episode_png(episode, args.out / f"scene-{scenario}.png", tile=args.tile)
        print(f"{path}: {episode.instruction}")


if __name__ == "__main__":
    main()
