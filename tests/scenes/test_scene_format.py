"""The scene format: schema, one-line schema errors, TOML/JSON round trips."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from maconav.scenes.format import (
    FORMAT_VERSION,
    Scene,
    SceneError,
    dumps_json,
    dumps_toml,
    parse_scene,
    read_scene,
    save_scene,
    scene_from_data,
)
from maconav.scenes.generators import SCENARIOS, generate_scene

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "scenes"


def test_example_reads_with_ids_and_defaults(my_lab: Scene) -> None:
    assert my_lab.version == FORMAT_VERSION and my_lab.cell_size == 0.5
    assert my_lab.width == 16 and my_lab.height == 10
    ids = [o.id for o in my_lab.objects]
    assert ids[:3] == ["lab-bench-1", "scope", "lab-bench-2"]
    assert len(set(ids)) == len(ids)
    hood = my_lab.object("fume-hood-1")
    assert hood.footprint == (1, 2) and hood.cells() == [(1, 4), (1, 5)]
    assert my_lab.object("lab-bench-1").cells() == [(2, 3), (3, 3), (4, 3)]


@pytest.mark.parametrize("suffix", [".toml", ".json"])
def test_example_round_trips(my_lab: Scene, tmp_path, suffix: str) -> None:
    path = save_scene(my_lab, tmp_path / f"lab{suffix}")
    assert read_scene(path) == my_lab


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_generated_scenes_round_trip(scenario: str) -> None:
    for seed in range(3):
        scene = generate_scene(scenario, seed)
        assert parse_scene(dumps_toml(scene), "toml") == scene
        assert parse_scene(dumps_json(scene), "json") == scene


@settings(max_examples=25, deadline=None)
@given(st.sampled_from(SCENARIOS), st.integers(min_value=0, max_value=10_000))
def test_round_trip_any_seed(scenario: str, seed: int) -> None:
    scene = generate_scene(scenario, seed)
    assert parse_scene(dumps_toml(scene), "toml") == scene


def test_toml_plan_is_one_row_per_line(my_lab: Scene) -> None:
    text = dumps_toml(my_lab)
    assert '  "#WW#WW#WW#WW####",\n' in text
    assert text.index("plan = [") < text.index("[[rooms]]")


def _base(my_lab: Scene) -> dict:
    return json.loads(dumps_json(my_lab))


@pytest.mark.parametrize(("change", "message"), [
    (lambda d: d.update(version=2), "version: scene format version 2 is not supported"),
    (lambda d: d.update(format="other"), "format: expected 'maconav-scene', got 'other'"),
    (lambda d: d.pop("plan"), "plan: required field is missing"),
    (lambda d: d.update(colour="red"), "colour: unknown field"),
    (lambda d: d["objects"][1].update(category="microscop"),
     "objects[1].category: unknown category 'microscop'; did you mean 'microscope'?"),
    (lambda d: d["objects"][1].update(color="gren"),
     "objects[1].color: unknown colour 'gren'; did you mean 'green' or 'grey'?"),
    (lambda d: d["objects"][1].update(state="running"),
     "objects[1]: state 'running' is not a state of a microscope (allowed: on, off)"),
    (lambda d: d["rooms"][0].update(type="lab"),
     "rooms[0].type: unknown room type 'lab'"),
    (lambda d: d["rooms"][0].update(name="Lab"), "rooms[0].name: room name 'Lab' must be"),
    (lambda d: d["rooms"][0].update(rects=[[1, 1, 0, 5]]), "must have width and height >= 1"),
    (lambda d: d["start"].update(facing="up"), "start.facing: Input should be 'east'"),
])
def test_schema_errors_are_one_line(my_lab: Scene, change, message: str) -> None:
    data = _base(my_lab)
    change(data)
    with pytest.raises(SceneError) as err:
        scene_from_data(data, "lab.toml")
    text = str(err.value)
    assert "\n" not in text
    assert text.startswith("lab.toml: ")
    assert message in text


def test_parse_errors_are_one_line(tmp_path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\nplan = [\n')
    with pytest.raises(SceneError, match=r"bad.toml: invalid TOML") as err:
        read_scene(bad)
    assert "\n" not in str(err.value)
    bad_json = tmp_path / "bad.json"
    bad_json.write_text('{"name": }')
    with pytest.raises(SceneError, match=r"bad.json: invalid JSON: .* \(line 1\)"):
        read_scene(bad_json)
    with pytest.raises(SceneError, match="cannot read"):
        read_scene(tmp_path / "missing.toml")


def test_examples_directory_has_the_files() -> None:
    names = sorted(p.name for p in EXAMPLES.glob("*.toml"))
    assert names == ["broken_overlap.toml", "broken_unknown_category.toml",
                     "broken_unreachable.toml", "my_flat.toml", "my_lab.toml",
                     "my_office.toml"]
