"""The validator: the first problem of a bad scene, in one line."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from maconav.scenes.format import Scene, SceneError, dumps_json, scene_from_data
from maconav.scenes.load import load_scene
from maconav.scenes.validate import check_file, first_problem, main, problems, validate

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "scenes"

BROKEN = {
    "broken_overlap.toml": "objects 'scope' and 'bin-1' overlap at (5, 3)",
    "broken_unknown_category.toml":
        "objects[5].category: unknown category 'bookcase' (31 known, see docs/scenes.md)",
    "broken_unreachable.toml":
        "unreachable target: object 'printer-1' has no free cell beside it that can be "
        "reached from the start (2, 7)",
}


def test_the_example_is_valid(my_lab: Scene) -> None:
    assert list(problems(my_lab)) == []
    assert check_file(EXAMPLES / "my_lab.toml") is None
    assert load_scene(EXAMPLES / "my_lab.toml") == my_lab


@pytest.mark.parametrize(("name", "message"), sorted(BROKEN.items()))
def test_each_broken_example_names_its_problem_in_one_line(name: str, message: str) -> None:
    path = EXAMPLES / name
    assert check_file(path) == f"{path}: {message}"
    with pytest.raises(SceneError) as err:
        load_scene(path)
    assert str(err.value) == f"{path}: {message}"
    # the file says so at its top, for people who open it
    assert f"# Expected error: {message}" in path.read_text(encoding="utf-8")


def test_cli_prints_one_line_per_file(capsys) -> None:
    files = [str(EXAMPLES / "my_lab.toml"), str(EXAMPLES / "broken_overlap.toml")]
    assert main(files) == 1
    out = capsys.readouterr().out.splitlines()
    assert out == [f"{files[0]}: ok", f"{files[1]}: {BROKEN['broken_overlap.toml']}"]
    assert main(files[:1]) == 0
    assert main([]) == 2


def _edit(scene: Scene, change) -> Scene:
    data = json.loads(dumps_json(scene))
    change(data)
    return scene_from_data(data)


def _row(data: dict, y: int, x: int, ch: str) -> None:
    row = data["plan"][y]
    data["plan"][y] = row[:x] + ch + row[x + 1:]


CASES = [
    (lambda d: data_set(d, "plan", 3, d["plan"][3] + "#"),
     "plan: row 3 has 17 characters, row 0 has 16"),
    (lambda d: _row(d, 1, 3, "x"), "plan: unknown character 'x' at (3, 1)"),
    (lambda d: _row(d, 9, 5, "."), "plan: border cell (5, 9) is floor; the border must be"),
    (lambda d: d["rooms"][1].update(rects=[[10, 1, 6, 5]]),
     "rooms[1] 'office': cell (15, 1) is wall, not floor"),
    (lambda d: d["rooms"][1].update(rects=[[16, 1, 1, 1]]),
     "rooms[1] 'office': rect [16, 1, 1, 1] is out of bounds (the plan is 16x10)"),
    (lambda d: d["rooms"][1].update(name="lab"), "rooms[1]: room name 'lab' is used twice"),
    (lambda d: d["rooms"].append({"name": "bay", "type": "laboratory", "rects": [[1, 1, 2, 2]]}),
     "rooms 'lab' and 'bay' overlap at (1, 1)"),
    (lambda d: d["rooms"][1].update(rects=[[10, 1, 5, 4]]),
     "plan: floor cell (10, 5) is in no room"),
    (lambda d: _row(d, 3, 15, "+"), "plan: border cell (15, 3) is doorway"),
    (lambda d: _row(d, 6, 9, "+"),
     "the doorway at (9, 6) must join two rooms, it touches 1 ('corridor')"),
    (lambda d: d["doors"][0].update(at=[11, 6]), "doors[0]: (11, 6) is not a door or glass door"),
    (lambda d: d["objects"][0].update(at=[16, 3]),
     "objects[0] 'lab-bench-1' is out of bounds: cell (16, 3) is outside the 16x10 plan"),
    (lambda d: d["objects"][0].update(at=[8, 0]), "objects[0] 'lab-bench-1' stands on window"),
    (lambda d: d["objects"][0].update(at=[7, 2]), "objects[0] 'lab-bench-1' blocks the doorway"),
    (lambda d: d["objects"][0].update(at=[7, 4]), "objects[0] 'lab-bench-1' stands on wall"),
    (lambda d: d["objects"][2].update(id="scope"), "objects[2] 'scope': object id 'scope' is used"),
    (lambda d: d["regions"][0].update(rects=[[2, 3, 3, 1]]),
     "regions[0] 'aisle between the benches and the shelf': cell (2, 3) is taken by object"),
    (lambda d: d["regions"][0].update(name="lab"), "the name is already used by a room"),
    (lambda d: d["start"].update(at=[5, 3]), "start (5, 3) is on object 'scope'"),
    (lambda d: (_row(d, 6, 4, "#"), _row(d, 6, 12, "#"), d["doors"].clear()),
     "unreachable room: 'lab' cannot be reached from the start (2, 7)"),
    (lambda d: d["tasks"][0]["targets"][1].update(ref="scopes"),
     "tasks[0].targets[1]: 'scopes' is no object id"),
    (lambda d: d["tasks"][0]["targets"][2].update(phrase="the bin"),
     "tasks[0].targets[2]: the phrase 'the bin' must name 'sink-1' alone, it fits 'bin-1', "
     "'bin-2'"),
    (lambda d: d["tasks"][0]["targets"][2].update(phrase="the sink by the wall"),
     "tasks[0].targets[2]: cannot read the phrase 'the sink by the wall'"),
    (lambda d: d["tasks"][0]["targets"][3].update(phrase="the door to the office"),
     "the phrase 'the door to the office' must name 'doorway:9,2' alone, it fits "
     "'doorway:12,6'"),
]


def data_set(d: dict, key: str, index: int, value: object) -> None:
    d[key][index] = value


@pytest.mark.parametrize(("change", "message"), CASES)
def test_first_problem_is_named(my_lab: Scene, change, message: str) -> None:
    scene = _edit(my_lab, change)
    problem = first_problem(scene)
    assert problem is not None and "\n" not in problem
    assert message in problem
    with pytest.raises(SceneError, match="^scene: "):
        validate(scene)
