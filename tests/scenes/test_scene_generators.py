"""The four generators: deterministic per seed, always valid, plausible contents."""

from __future__ import annotations

import pytest

from maconav.scenes.generators import SCENARIOS, generate_episode, generate_scene
from maconav.scenes.generators.common import Rng
from maconav.scenes.layout import SceneMap
from maconav.scenes.validate import first_problem

#: The categories the paper and the issue name for each scenario.
EXPECTED = {
    "office": {"desk", "swivel chair", "printer", "computer", "whiteboard"},
    "lab": {"lab bench", "fume hood", "microscope", "shelf"},
    "home": {"sofa", "tv", "bed", "fridge", "microwave", "coffee machine", "sink"},
    "gym": {"treadmill", "dumbbell rack", "bench press", "mirror", "water dispenser"},
}
SEEDS = range(12)


def test_rng_sequence_is_pinned() -> None:
    """Scenes must not change under a new Python: the draws rest on random() alone."""
    rng = Rng("office", 0)
    assert [rng.int(0, 99) for _ in range(6)] == [55, 39, 90, 86, 84, 8]
    assert rng.random() == 0.36712224220787404


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_deterministic_per_seed(scenario: str) -> None:
    for seed in (0, 5, 123):
        assert generate_scene(scenario, seed) == generate_scene(scenario, seed)
        assert generate_episode(scenario, seed) == generate_episode(scenario, seed)
    scenes = {tuple(generate_scene(scenario, seed).plan) for seed in SEEDS}
    assert len(scenes) >= len(SEEDS) - 2  # seeds give different floor plans


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_every_generated_scene_validates(scenario: str) -> None:
    for seed in range(25):
        scene = generate_scene(scenario, seed)
        assert first_problem(scene) is None, (seed, first_problem(scene))
        assert scene.scenario == scenario and scene.cell_size == 0.5


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_scenario_contents(scenario: str) -> None:
    seen: set[str] = set()
    per_scene_windows = per_scene_glass = 0
    for seed in SEEDS:
        scene = generate_scene(scenario, seed)
        categories = {o.category for o in scene.objects}
        seen |= categories
        assert {"potted plant", "bin"} & categories
        plan = "".join(scene.plan)
        per_scene_windows += "W" in plan
        per_scene_glass += "G" in plan
        m = SceneMap(scene)
        assert all(len(set(d.rooms)) == 2 for d in m.doorways)
        assert len(scene.objects) >= 20
    assert EXPECTED[scenario] <= seen, EXPECTED[scenario] - seen
    assert {"potted plant", "bin"} <= seen
    assert per_scene_windows == len(SEEDS)
    assert per_scene_glass >= len(SEEDS) // 2


def test_aisles_are_declared_where_the_layout_has_them() -> None:
    names = {r.name for seed in SEEDS for s in ("office", "lab", "gym")
             for r in generate_scene(s, seed).regions}
    assert {"aisle between the desks", "aisle between the lab benches",
            "aisle behind the treadmills"} <= names


def test_unknown_scenario() -> None:
    with pytest.raises(ValueError, match="unknown scenario 'garage'"):
        generate_scene("garage", 0)
