"""maconav.agents.reading: clauses by landmark mentions, whatever the verbs are."""

from __future__ import annotations

import pytest

from maconav.agents.planner import RuleBasedPlanner
from maconav.agents.reading import mentions, read_clauses, tokens, verb_class


def phrases(text: str) -> list[tuple[int, str, str]]:
    plan = RuleBasedPlanner().decompose(text, [])
    return [(s.group, s.verb, s.landmark.phrase()) for s in plan.subtasks]


@pytest.mark.parametrize(("text", "expected"), [
    # verbs no list holds: the structure finds the clause
    ("Meander over to the sofa, then scurry into the kitchen.",
     [(0, "go to", "sofa"), (1, "enter", "kitchen")]),
    # an elliptical clause repeats the verb before it
    ("Walk past the desk, the printer and the bin.",
     [(0, "pass through", "desk"), (1, "pass through", "printer"),
      (1, "pass through", "bin")]),
    # negated and subordinate mentions are no targets, and neither are their modifiers
    ("Don't go to the sofa by the window; go to the bed, then the wardrobe.",
     [(0, "go to", "bed"), (1, "go to", "wardrobe")]),
    ("Once you are there, go to the bed. It is by the window. Then the sofa.",
     [(0, "go to", "bed"), (1, "go to", "sofa")]),
    # a state in a relative clause, an ordinal adjective, an unknown noun as the room
    ("Go to the microwave that is switched on, then the second chair in the den.",
     [(0, "go to", "switched-on microwave"), (1, "go to", "chair in the den")]),
    # a pronoun as anchor, and "them" as the last two landmarks
    ("Go to the red chair, then the green chair, then the bin between them, then the "
     "table opposite it.",
     [(0, "go to", "red chair"), (1, "go to", "green chair"),
      (2, "go to", "bin between the red chair and the green chair"),
      (3, "go to", "table opposite the bin")]),
    # room-qualified doors and a glass door "of" a room
    ("Leave by the bedroom's door, then the glass door of the lab.",
     [(0, "go to", "door into the bedroom"), (1, "go to", "glass door into the lab")]),
    # a relative clause after a comma, a participle, parts of a room, a start point
    ("From the corridor, walk over to the printer, which is by the door, then the fume "
     "hood located against the wall, then the lab bench on the left side of the lab, then "
     "the table in the middle of the room.",
     [(0, "go to", "printer by the door"), (1, "go to", "fume hood against the wall"),
      (2, "go to", "lab bench in the lab"), (3, "go to", "table")]),
    # a window as the second anchor of "between", a room's corner
    ("Go to the black chair between the desk and the window, then the bin in the "
     "kitchen's corner.",
     [(0, "go to", "black chair between the desk and the window"),
      (1, "go to", "bin in the corner of the kitchen")]),
    # a window as the target, qualified by an object; "the one" with its own state;
    # "there" as the room of the clause before; an idiom's pronoun is no target
    ("Stop by the window near the grey desk, then the idle treadmill and the one that is "
     "running.",
     [(0, "go to", "window next to the grey desk"), (1, "go to", "idle treadmill"),
      (1, "go to", "running treadmill")]),
    # a room entered through another room's door: the door between the two
    ("Visit the bedroom, then return to the hallway via the bedroom door.",
     [(0, "go to", "bedroom"), (1, "go to", "door into the hallway")]),
    ("Carry on into the prep room, see the sink there, then call it a day at the shelf.",
     [(0, "enter", "prep room"), (1, "go to", "sink in the prep room"),
      (2, "go to", "shelf")]),
])
def test_clauses(text: str, expected: list[tuple[int, str, str]]) -> None:
    assert phrases(text) == expected


def test_an_unknown_noun_is_no_landmark_unless_a_place_verb_names_it() -> None:
    assert phrases("Make a stop at the fridge.") == [(0, "go to", "fridge")]
    assert phrases("Continue into the pantry.") == [(0, "enter", "pantry")]
    assert phrases("Go to the fridge, in that order.") == [(0, "go to", "fridge")]
    # a noun outside the lexicon, with nothing after it, is an object named by that noun
    assert phrases("go to the blue box, then go to the green plant") == [
        (0, "go to", "blue box"), (1, "go to", "green plant")]
    assert read_clauses("dance a little, take a seat") == []


def test_mentions_and_verb_classes() -> None:
    words = tokens("Swing by the grey sofa's left side, then the kitchen door on your left.")
    assert [(m.kind, m.words) for m in mentions(words)] == [
        ("position", ["grey", "sofa's", "left", "side"]), ("door", ["kitchen", "door"]),
        ("location", ["left"])]
    assert verb_class(["go", "straight", "through"]) == "pass through"
    assert verb_class(["pop", "into"]) == "enter"
    assert verb_class(["look", "around", "for"]) == "find"
    assert verb_class(["walk", "across", "to"]) == "pass through"
    assert verb_class(["hmm"]) is None


def test_a_pronoun_without_an_antecedent_is_no_clause() -> None:
    assert read_clauses("hello there") == []
