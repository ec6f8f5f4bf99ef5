"""The LLM planner's decomposition carries every LandmarkSpec field (state, relation,
anchors, room, place), constrained by the instruction's words; the mirror backend fills
them as the rules read them."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import pytest
from llm_helpers import reply

from maconav.agents import RuleBasedPlanner
from maconav.agents.llm import LLMPlanner
from maconav.agents.llm.mirror import MirrorBackend
from maconav.agents.llm.planner import plan_answer_model
from maconav.llm.accounting import CallLedger
from maconav.llm.schema import strict_schema
from maconav.llm.testing import ScriptedBackend
from maconav.scenes.generators import generate_episode

if sys.version_info >= (3, 11):
    import tomllib
else:
    import tomli as tomllib

DATA = Path(__file__).resolve().parents[1] / "data"
HANDMADE = [case["text"] for name in ("handmade_instructions.toml",
                                      "handmade_instructions_heldout.toml")
            for case in tomllib.loads((DATA / name).read_text(encoding="utf-8"))["case"]]
INSTRUCTION = ("Go through the kitchen door, then to the switched-off microwave beside the "
               "grey fridge, and finish at the bin between the sink and the fridge in the kitchen")


def subtask(label: str, **extra: Any) -> dict[str, Any]:
    return {"with_previous": False, "verb": "go to", "label": label, "color": "none",
            "location": "none", "definite": True, "words": [], **extra}


def test_the_schema_offers_only_what_the_instruction_names() -> None:
    schema = strict_schema(plan_answer_model(INSTRUCTION))
    item = schema["$defs"]["SubtaskAnswer"]["properties"]
    enum = {k: next(v["enum"] for v in [item[k], *item[k].get("anyOf", [])] if "enum" in v)
            for k in ("label", "state", "relation", "place")}
    assert {"microwave", "fridge", "sink", "bin"} <= set(enum["label"])
    assert enum["state"] == ["none", "off"]
    assert set(enum["relation"]) == {"none", "by_door", "next_to", "between"}
    assert set(enum["place"]) == {"none", "room", "region", "door"}
    assert {"state", "relation", "anchors", "room", "place"} <= set(schema["$defs"][
        "SubtaskAnswer"]["required"])


def test_fields_the_instruction_cannot_fill_stay_out_of_the_schema() -> None:
    model = plan_answer_model("go to the red ball, then go to a key")
    item = strict_schema(model)["$defs"]["SubtaskAnswer"]["properties"]
    assert not {"state", "relation", "anchors", "room", "place"} & set(item)
    answer = model.model_validate({"subtasks": [subtask("ball", color="red")]})
    assert answer.subtasks[0].relation == "none" and answer.subtasks[0].anchors == []
    with pytest.raises(ValueError):
        model.model_validate({"subtasks": [subtask("ball", relation="by_window")]})


def grounded() -> list[dict]:
    """The instruction's three subtasks, every field filled as it says."""
    return [subtask("object", place="door", room="kitchen", verb="pass through"),
            subtask("microwave", state="off", relation="next_to",
                    anchors=[{"label": "fridge", "color": "grey"}]),
            subtask("bin", relation="between", room="kitchen",
                    anchors=[{"label": "sink", "color": "none"}, {"label": "fridge"}])]


def test_every_field_reaches_the_plan(ledger: CallLedger) -> None:
    answer = reply(subtasks=grounded())
    plan = LLMPlanner(ScriptedBackend([answer]), ledger).decompose(INSTRUCTION, [])
    assert [r.status for r in ledger.records] == ["ok"]
    door, microwave, bin_ = (s.landmark for s in plan.subtasks)
    assert (door.label, door.place, door.room) == ("door", "door", "kitchen")
    assert microwave.phrase() == "switched-off microwave next to the grey fridge"
    assert bin_.phrase() == "bin between the sink and the fridge in the kitchen"


@pytest.mark.parametrize(("wrong", "says"), [
    (subtask("bin", room="garage"), "room 'garage' is not in the instruction"),
    (subtask("bin", relation="between", anchors=[{"label": "sink"}]), "takes 2 anchors"),
    (subtask("bin", relation="next_to"), "takes 1 anchors, not 0"),
])
def test_an_impossible_field_is_reasked(ledger: CallLedger, wrong: dict, says: str) -> None:
    backend = ScriptedBackend([reply(subtasks=[*grounded()[:2], wrong]),
                               reply(subtasks=grounded())])
    plan = LLMPlanner(backend, ledger).decompose(INSTRUCTION, [])
    assert plan.subtasks[2].landmark.label == "bin"
    assert [r.status for r in ledger.records] == ["reask", "ok"]
    assert says in ledger.records[0].error


def _mirrored(text: str) -> None:
    ledger = CallLedger()
    plan = LLMPlanner(MirrorBackend(), ledger).decompose(text, [])
    rules = RuleBasedPlanner().decompose(text, [])
    assert ledger.totals().fallbacks == 0, text
    fields = ("label", "color", "location", "state", "relation", "anchors", "room", "place")
    assert [(s.group, s.verb, s.landmark.model_dump(include=set(fields)))
            for s in plan.subtasks] == \
        [(s.group, s.verb, s.landmark.model_dump(include=set(fields))) for s in rules.subtasks]


@pytest.mark.parametrize("text", HANDMADE[::4])
def test_the_mirror_carries_the_rules_reading_of_hand_made_english(text: str) -> None:
    _mirrored(text)


@pytest.mark.parametrize("scenario", ["office", "lab", "home", "gym"])
def test_the_mirror_carries_the_rules_reading_of_generated_english(scenario: str) -> None:
    for seed in range(5):
        _mirrored(generate_episode(scenario, seed).instruction)
