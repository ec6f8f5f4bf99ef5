"""Generated instructions: every key point named uniquely by its phrase, checked against
the scene by an independent reading of the phrase; varied English."""

from __future__ import annotations

import re
from collections import Counter

import pytest

from maconav.scenes.episode import Episode
from maconav.scenes.generators import SCENARIOS, generate_episode, generate_scene
from maconav.scenes.instructions import PATTERNS, generate_task
from maconav.scenes.layout import SceneMap
from maconav.scenes.refer import (
    Anchor,
    ObjectRef,
    PhraseError,
    candidate_refs,
    parse_object_phrase,
    resolve_object,
    resolve_phrase,
    unique_refs,
)


def check_episode(episode: Episode) -> None:
    """The properties every generated episode must have."""
    m = SceneMap(episode.scene)
    objects = [k for k in episode.key_points if k.kind == "object"]
    regions = [k for k in episode.key_points if k.kind == "region"]
    assert 3 <= len(objects) <= 5 and len(regions) <= 2 and len(episode.key_points) <= 6
    assert episode.key_points[-1].kind == "object"
    assert len({k.ref for k in objects}) == len(objects)
    text = episode.instruction.lower()
    for k in episode.key_points:
        # the phrase names this key point and nothing else in the scene
        assert resolve_phrase(m, k.phrase) == [k.ref], (k.phrase, episode.instruction)
        assert k.phrase.lower() in text  # written into the instruction as it is
        cells = m.objects[k.ref].cells() if k.kind == "object" else m.region_cells(k.ref)
        assert sorted(k.cells) == sorted(cells)
        if k.kind == "object":
            ref = parse_object_phrase(k.phrase, [r.name for r in episode.scene.rooms])
            assert ref.relation is not None or ref.room is not None  # a relation that holds
            if ref.material is not None:  # material never decides
                without = ObjectRef(ref.category, ref.color, None, ref.state, ref.relation,
                                    ref.anchors, ref.room)
                assert resolve_object(m, without) == [k.ref]
    start = episode.start.at
    assert start in m.walkable and m.char(start) == "."
    assert not any(k.kind == "region" and start in k.cells for k in episode.key_points[:1])


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_key_points_are_uniquely_identifiable(scenario: str) -> None:
    for seed in range(30):
        check_episode(generate_episode(scenario, seed))


@pytest.mark.slow
@pytest.mark.parametrize("scenario", SCENARIOS)
def test_key_points_are_uniquely_identifiable_200(scenario: str) -> None:
    for seed in range(200):
        check_episode(generate_episode(scenario, seed))


def test_the_english_is_varied() -> None:
    episodes = [generate_episode(s, seed) for s in SCENARIOS for seed in range(25)]
    texts = [e.instruction for e in episodes]
    joined = " ".join(texts).lower()
    for word in ("then", "after that", "finally", "lastly", "next", "first", "second,",
                 "third,", "your first stop is", "start by", "once you are there", ";",
                 "pass through", "enter", "between the two", "next to", "beside",
                 "by the window", "near the window", "against the wall", "in the corner",
                 "by the door", " in the "):
        assert word in joined, word
    verbs = Counter(re.findall(r"\b(go to|walk to|head to|approach|find|locate|make your way "
                               r"to|stop at|finish at|end at)\b", joined))
    assert len(verbs) >= 8
    assert len(set(texts)) == len(texts)
    regions = Counter(k.ref.split(":")[0] for e in episodes for k in e.key_points
                      if k.kind == "region")
    assert set(regions) == {"room", "doorway", "region"}  # rooms, doorways and aisles


@pytest.mark.parametrize("pattern", sorted(PATTERNS))
def test_every_pattern_writes_every_key_point(pattern: str) -> None:
    for seed in range(6):
        episode = generate_task(generate_scene("home", seed), seed=seed, pattern=pattern)
        check_episode(episode)
        assert episode.instruction[0].isupper() and episode.instruction.endswith(".")


def test_counts_can_be_asked_for() -> None:
    scene = generate_scene("office", 3)
    for targets in (3, 4, 5):
        episode = generate_task(scene, seed=1, targets=targets, waypoints=0)
        assert [k.kind for k in episode.key_points] == ["object"] * targets


def test_phrases_read_back_exactly() -> None:
    """Every candidate description survives phrase → parse (all synonyms)."""
    for scenario in SCENARIOS:
        scene = generate_scene(scenario, 2)
        m = SceneMap(scene)
        rooms = [r.name for r in scene.rooms]
        for object_id in list(m.objects)[:25]:
            for ref in candidate_refs(m, object_id):
                for variant in (0, 1):
                    assert parse_object_phrase(ref.phrase(variant), rooms) == ref


def test_relations_mean_what_they_say(my_lab) -> None:
    m = SceneMap(my_lab)
    assert resolve_phrase(m, "the microscope between the two lab benches") == ["scope"]
    assert resolve_phrase(m, "the sink by the window") == ["sink-1"]
    assert resolve_phrase(m, "the lab bench next to the microscope") == ["lab-bench-1",
                                                                          "lab-bench-2"]
    assert resolve_phrase(m, "the white ceramic lab bench") == ["lab-bench-2"]
    assert resolve_phrase(m, "the bin in the corridor") == ["bin-2"]
    assert resolve_phrase(m, "the potted plant in the corner of the office") == \
        ["potted-plant-1"]
    assert resolve_phrase(m, "the switched-on computer beside the brown desk") == ["computer-1"]
    assert resolve_phrase(m, "the open fume hood against the wall") == ["fume-hood-1"]
    assert resolve_phrase(m, "the chair by the door") == []
    assert resolve_phrase(m, "the glass door into the lab") == ["doorway:4,6"]
    assert resolve_phrase(m, "the door between the corridor and the office") == ["doorway:12,6"]
    assert resolve_phrase(m, "the aisle between the benches and the shelf") == \
        ["region:aisle between the benches and the shelf"]
    assert resolve_phrase(m, "the office") == ["room:office"]
    assert Anchor("desk").phrase() == "the desk"
    with pytest.raises(PhraseError, match="unknown word 'shiny'"):
        resolve_phrase(m, "the shiny sink")
    with pytest.raises(PhraseError, match="no object category"):
        resolve_phrase(m, "the spaceship")


def test_uniqueness_never_rests_on_material(my_lab) -> None:
    m = SceneMap(my_lab)
    # the two benches differ by material only, so no unique phrase may rely on it
    for ref in unique_refs(m, "lab-bench-2"):
        assert ref.material is None or resolve_object(
            m, ObjectRef(ref.category, ref.color, None, ref.state, ref.relation, ref.anchors,
                         ref.room)) == ["lab-bench-2"]
