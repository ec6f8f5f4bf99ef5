"""The rule-based planner on instructions written by hand: free English that no generator
wrote. ``tests/data/handmade_instructions.toml`` (72 instructions) was written before the
reader; ``handmade_instructions_heldout.toml`` (40) after it, and scored once before any
change (0.939); ``handmade_instructions_third.toml`` (30, short and long, synonyms,
"opposite", "the one that …", "there") later still, scored once before any change
(71/80 = 0.887). Key-point parse accuracy must be at least 0.95 on each.

    python -m pytest -s tests/test_handmade_instructions.py   # prints the figures
"""

from __future__ import annotations

import sys
from collections import Counter
from pathlib import Path

import pytest

from maconav.agents.planner import RuleBasedPlanner
from maconav.types import LandmarkSpec
from maconav.vocabulary import MATERIALS

if sys.version_info >= (3, 11):
    import tomllib
else:
    import tomli as tomllib

DATA = Path(__file__).parent / "data"
SETS = ("handmade_instructions.toml", "handmade_instructions_heldout.toml",
        "handmade_instructions_third.toml")
FIELDS = ("cat", "colour", "state", "material", "loc", "rel", "anchors", "room", "place")


def cases(name: str) -> list[dict]:
    return tomllib.loads((DATA / name).read_text(encoding="utf-8"))["case"]


def key_point(spec: LandmarkSpec) -> dict[str, object]:
    """The fields of the data file, read off a parsed landmark."""
    material = next((w for w in spec.words if w in MATERIALS), None)
    anchors = [" ".join(w for w in (a.color, a.label) if w) for a in spec.anchors]
    values = {"cat": None if spec.place else spec.label, "colour": spec.color,
              "state": spec.state, "material": material, "loc": spec.location,
              "rel": spec.relation, "anchors": anchors or None, "room": spec.room,
              "place": spec.place}
    return {k: v for k, v in values.items() if v is not None}


def expected(point: dict[str, object]) -> dict[str, object]:
    unknown = set(point) - set(FIELDS)
    assert not unknown, f"unknown key-point fields {sorted(unknown)}"
    return dict(point)


def score(planner: RuleBasedPlanner, data: list[dict]
          ) -> tuple[int, int, Counter[str], list[str]]:
    """(key points right, key points expected, wrong fields by name, failure lines).

    A key point is right when the plan has a subtask at its position whose every field
    equals the expected one; a plan with too few or too many subtasks is wrong on the
    key points it misses (and is listed as a ``count`` failure)."""
    right = total = 0
    kinds: Counter[str] = Counter()
    failures = []
    for case in data:
        try:
            got = [key_point(s.landmark) for s in planner.decompose(case["text"], []).subtasks]
        except ValueError as error:
            got = []
            failures.append(f"{case['text']}: {error}")
        want = [expected(p) for p in case["points"]]
        total += len(want)
        if len(got) != len(want):
            kinds["count"] += 1
            failures.append(f"{case['text']}\n   want {want}\n   got  {got}")
        for g, w in zip(got, want, strict=False):
            if g == w:
                right += 1
                continue
            kinds.update(f for f in FIELDS if g.get(f) != w.get(f))
            if len(got) == len(want):
                failures.append(f"{case['text']}\n   want {w}\n   got  {g}")
    return right, total, kinds, failures


@pytest.mark.parametrize("name", SETS[:2])
def test_the_hand_made_sets_are_big_and_varied(name: str) -> None:
    data = cases(name)
    assert len(data) >= (60 if name == SETS[0] else 40)
    sizes = Counter(len(c["points"]) for c in data)
    assert min(sizes) >= 3 and max(sizes) >= 6, sizes
    assert len({c["text"] for c in data}) == len(data)


@pytest.mark.parametrize("name", SETS)
def test_hand_made_instructions_parse_key_point_by_key_point(name: str) -> None:
    right, total, kinds, failures = score(RuleBasedPlanner(), cases(name))
    accuracy = right / total
    print(f"{name}: key-point parse accuracy {right}/{total} = {accuracy:.3f}; "
          f"wrong fields {dict(kinds)}")
    assert accuracy >= 0.95, "\n".join(failures)


def test_the_score_counts_a_wrong_field_and_a_missing_key_point() -> None:
    data = [{"text": "go to the red sofa, then the TV",
             "points": [{"cat": "sofa", "colour": "blue"}, {"cat": "tv"}, {"cat": "bed"}]}]
    right, total, kinds, failures = score(RuleBasedPlanner(), data)
    assert (right, total) == (1, 3)
    assert kinds == Counter({"colour": 1, "count": 1}) and len(failures) == 1
