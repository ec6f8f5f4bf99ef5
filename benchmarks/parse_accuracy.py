"""Key-point parse accuracy of the rule-based planner on generated indoor instructions.

    python benchmarks/parse_accuracy.py [--count 200] [--seed-offset 0]

For each scenario, episodes ``seed_offset .. seed_offset + count - 1`` (the ones
``indoor-S`` runs): a key point is read right when the plan has as many subtasks as the
episode has key points and the subtask at its position has the key point's category,
colour, state, relation, anchors and room (a region key point: any place). The
hand-made sets are scored by ``python -m pytest -s tests/test_handmade_instructions.py``.
"""

from __future__ import annotations

import argparse

from maconav.agents.planner import RuleBasedPlanner
from maconav.phrases import parse_object_phrase
from maconav.scenes.generators import SCENARIOS, generate_episode
from maconav.types import LandmarkSpec


def _key(spec: LandmarkSpec) -> tuple:
    return (spec.label, spec.color, spec.state, spec.relation, spec.room,
            tuple((a.label, a.color) for a in spec.anchors))


def accuracy(scenario: str, seeds: range) -> tuple[int, int]:
    """(key points read right, key points) over the scenario's episodes ``seeds``."""
    planner = RuleBasedPlanner()
    right = total = 0
    for seed in seeds:
        episode = generate_episode(scenario, seed)
        total += len(episode.key_points)
        try:
            subtasks = planner.decompose(episode.instruction, []).subtasks
        except ValueError:
            continue
        if len(subtasks) != len(episode.key_points):
            continue
        rooms = [r.name for r in episode.scene.rooms]
        for subtask, point in zip(subtasks, episode.key_points, strict=True):
            spec = subtask.landmark
            if point.kind == "region":
                right += spec.place is not None
                continue
            ref = parse_object_phrase(point.phrase, rooms)
            right += spec.place is None and _key(spec) == (
                ref.category, ref.color, ref.state, ref.relation, ref.room,
                tuple((a.category, a.color) for a in ref.anchors))
    return right, total


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=200)
    parser.add_argument("--seed-offset", type=int, default=0)
    args = parser.parse_args()
    seeds = range(args.seed_offset, args.seed_offset + args.count)
    right = total = 0
    for scenario in SCENARIOS:
        r, t = accuracy(scenario, seeds)
        right, total = right + r, total + t
        print(f"indoor-{scenario}: {r}/{t} = {r / t:.4f}")
    print(f"all: {right}/{total} = {right / total:.4f}")


if __name__ == "__main__":
    main()
