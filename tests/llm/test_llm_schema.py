"""strict_schema's rules on every subschema; restore_defaults and parse_reply; MinimalBackend."""

from __future__ import annotations

import json
from enum import Enum
from typing import Any, Literal

import pytest
from pydantic import BaseModel, ConfigDict, Field, RootModel

from maconav.llm.errors import InvalidReplyError
from maconav.llm.schema import (
    resolve_ref,
    restore_defaults,
    schema_instructions,
    schema_name,
    strict_schema,
)
from maconav.llm.testing import MinimalBackend, minimal_value, parse_reply
from maconav.llm.types import ChatRequest, Message


class Heading(str, Enum):
    north = "north"
    east = "east"


class Landmark(BaseModel):
    name: str = Field(min_length=2)
    distance: float = Field(default=1.0, gt=0)
    aliases: list[str] = []


class Plan(BaseModel):
    """A nested model with every kind of field the agents use."""

    goal: str
    heading: Heading
    fallback: Heading = Heading.north
    steps: int = Field(default=2, ge=1, le=10)
    target: Landmark = Field(description="what to reach")
    seen: list[Landmark] = Field(min_length=1)
    maybe: Landmark | None = None
    mode: Literal["walk", "turn"] = "walk"
    note: str | None = None
    score: int | float = 0


class Node(BaseModel):
    label: str
    children: list[Node] = []


def request(output: type[BaseModel]) -> ChatRequest:
    return ChatRequest(messages=[Message.user("?")], output=output)


def subschemas(schema: Any, root: dict[str, Any]) -> list[dict[str, Any]]:
    """Every dict in the schema, with each $ref's target (the rules must hold there too)."""
    found: list[dict[str, Any]] = []
    stack = [schema]
    while stack:
        item = stack.pop()
        if isinstance(item, dict):
            found.append(item)
            if "$ref" in item:
                resolve_ref(root, item["$ref"])  # raises if dangling
            stack.extend(v for k, v in item.items() if k not in ("enum", "const"))
        elif isinstance(item, list):
            stack.extend(item)
    return found


def accepts_null(schema: dict[str, Any]) -> bool:
    kind = schema.get("type")
    return (kind == "null" or (isinstance(kind, list) and "null" in kind)
            or any(accepts_null(branch) for branch in schema.get("anyOf", [])))


@pytest.mark.parametrize("model", [Plan, Landmark, Node])
def test_strict_rules_hold_in_every_subschema(model: type[BaseModel]) -> None:
    schema = strict_schema(model)
    objects = 0
    for sub in subschemas(schema, schema):
        assert "default" not in sub
        assert "oneOf" not in sub
        if "$ref" in sub:
            assert set(sub) == {"$ref"}, "a $ref with siblings is not allowed in strict mode"
        if sub.get("type") == "object" or "properties" in sub:
            objects += 1
            assert sub["additionalProperties"] is False
            assert sub["required"] == list(sub["properties"])
    assert objects >= 1


def test_optional_fields_become_nullable_and_required() -> None:
    schema = strict_schema(Plan)
    optional = {name for name, field in Plan.model_fields.items() if not field.is_required()}
    assert optional == {"fallback", "steps", "maybe", "mode", "note", "score"}
    for name, sub in schema["properties"].items():
        assert accepts_null(sub) == (name in optional), name
    landmark = schema["$defs"]["Landmark"]["properties"]
    assert accepts_null(landmark["distance"]) and accepts_null(landmark["aliases"])
    assert not accepts_null(landmark["name"])


def test_small_model_exactly() -> None:
    class Small(BaseModel):
        name: str
        count: int = 3
        note: str | None = None

    assert strict_schema(Small) == {
        "title": "Small", "type": "object", "additionalProperties": False,
        "required": ["name", "count", "note"],
        "properties": {
            "name": {"title": "Name", "type": "string"},
            "count": {"title": "Count", "type": ["integer", "null"]},
            "note": {"title": "Note", "anyOf": [{"type": "string"}, {"type": "null"}]}}}


def test_enums_lists_and_nested_optionals() -> None:
    schema = strict_schema(Plan)
    props = schema["properties"]
    assert schema["$defs"]["Heading"]["enum"] == ["north", "east"]
    assert props["heading"] == {"$ref": "#/$defs/Heading"}
    # An enum cannot take "null" into its type, so it is wrapped in a union.
    assert props["fallback"] == {"anyOf": [{"$ref": "#/$defs/Heading"}, {"type": "null"}]}
    assert props["mode"] == {"title": "Mode", "anyOf": [
        {"type": "string", "enum": ["walk", "turn"]}, {"type": "null"}]}
    assert props["steps"] == {"title": "Steps", "type": ["integer", "null"],
                              "minimum": 1, "maximum": 10}
    assert props["seen"]["items"] == {"$ref": "#/$defs/Landmark"}
    assert props["seen"]["minItems"] == 1
    assert props["maybe"] == {"anyOf": [{"$ref": "#/$defs/Landmark"}, {"type": "null"}]}
    assert props["score"]["anyOf"] == [{"type": "integer"}, {"type": "number"},
                                       {"type": "null"}]
    # A described model field is a $ref with a sibling: inlined, the description kept.
    assert props["target"]["description"] == "what to reach"
    assert props["target"]["properties"] == schema["$defs"]["Landmark"]["properties"]


def test_recursive_model_keeps_its_ref() -> None:
    schema = strict_schema(Node)
    assert schema["type"] == "object"
    assert schema["properties"]["children"]["items"] == {"$ref": "#/$defs/Node"}
    assert schema["$defs"]["Node"]["additionalProperties"] is False


def test_discriminated_union_becomes_any_of() -> None:
    class Go(BaseModel):
        kind: Literal["go"]

    class Stop(BaseModel):
        kind: Literal["stop"]

    class Command(BaseModel):
        command: Go | Stop = Field(discriminator="kind")

    schema = strict_schema(Command)
    command = schema["properties"]["command"]
    assert "discriminator" not in command
    assert command["anyOf"] == [{"$ref": "#/$defs/Go"}, {"$ref": "#/$defs/Stop"}]


def test_dict_fields_and_non_object_roots_are_refused() -> None:
    class Scores(BaseModel):
        scores: dict[str, int]

    class Loose(BaseModel):
        extra: dict[str, Any] = {}

    with pytest.raises(ValueError, match=r"Scores\.scores: free-form objects"):
        strict_schema(Scores)
    with pytest.raises(ValueError, match=r"Loose\.extra: free-form"):
        strict_schema(Loose)
    with pytest.raises(ValueError, match="an object at the root"):
        strict_schema(RootModel[list[int]])


def test_extra_allow_models_are_closed() -> None:
    class Open(BaseModel):
        model_config = ConfigDict(extra="allow")
        a: int

    assert strict_schema(Open)["additionalProperties"] is False


def test_strict_schema_returns_a_fresh_copy() -> None:
    strict_schema(Plan)["properties"].clear()
    assert strict_schema(Plan)["properties"]


def test_schema_name_is_openai_safe() -> None:
    class Box(BaseModel):
        pass

    Box.__name__ = "Box[int] v2"
    assert schema_name(Box) == "Box_int__v2"


def test_instructions_carry_the_schema() -> None:
    text = schema_instructions(Landmark)
    assert "JSON" in text and "null" in text
    assert json.loads(text.splitlines()[-1]) == strict_schema(Landmark)


def test_restore_defaults_drops_only_nulls_the_field_rejects() -> None:
    data = {"goal": "g", "heading": "east", "fallback": None, "steps": None,
            "target": {"name": "ab", "distance": None, "aliases": None},
            "seen": [{"name": "cd", "distance": None, "aliases": ["x"]}],
            "maybe": None, "mode": None, "note": None, "score": None}
    assert restore_defaults(Plan, data) == {
        "goal": "g", "heading": "east", "target": {"name": "ab"},
        "seen": [{"name": "cd", "aliases": ["x"]}], "maybe": None, "note": None}
    plan = Plan.model_validate(restore_defaults(Plan, data))
    assert (plan.fallback, plan.steps, plan.mode, plan.score) == (Heading.north, 2, "walk", 0)
    assert plan.target.distance == 1.0 and plan.maybe is None


def test_restore_defaults_follows_optional_lists_and_recursion() -> None:
    class Shelf(BaseModel):
        items: list[Landmark] | None = None

    data = {"items": [{"name": "ab", "distance": None, "aliases": None}]}
    assert restore_defaults(Shelf, data) == {"items": [{"name": "ab"}]}
    tree = {"label": "a", "children": [{"label": "b", "children": None}]}
    assert restore_defaults(Node, tree) == {"label": "a", "children": [{"label": "b"}]}


def test_parse_reply_accepts_strict_nulls_and_fences() -> None:
    text = ('Here it is:\n```json\n{"name": "door", "distance": null, "aliases": null}\n```')
    assert parse_reply(request(Landmark), text) == Landmark(name="door")
    assert parse_reply(request(Landmark), '{"name": "door"}') == Landmark(name="door")
    assert parse_reply(ChatRequest(messages=[]), "free text") is None


@pytest.mark.parametrize("text, message", [
    ('{"name": "door"', "not JSON"),
    ('{"name": "d"}', "does not match Landmark"),
    ('{"name": null}', "does not match Landmark"),
    ("[]", "does not match Landmark"),
])
def test_parse_reply_rejects_with_the_raw_text(text: str, message: str) -> None:
    with pytest.raises(InvalidReplyError, match=message) as caught:
        parse_reply(request(Landmark), text)
    assert caught.value.text == text


def test_minimal_backend_fills_nested_enum_optional_and_list_fields() -> None:
    backend = MinimalBackend()
    reply = backend.complete(request(Plan))
    assert reply.parsed == Plan(goal="", heading=Heading.north, steps=2,
                                target=Landmark(name="xx"), seen=[Landmark(name="xx")])
    assert reply.model == "minimal" and backend.requests[0].output is Plan
    assert MinimalBackend().complete(request(Node)).parsed == Node(label="")
    assert MinimalBackend().complete(ChatRequest(messages=[])).parsed is None


@pytest.mark.parametrize("schema, value", [
    ({"type": "integer"}, 0),
    ({"type": "integer", "minimum": 3}, 3),
    ({"type": "integer", "exclusiveMinimum": 3}, 4),
    ({"type": "integer", "maximum": -2}, -2),
    ({"type": "integer", "exclusiveMaximum": -2}, -3),
    ({"type": "number", "exclusiveMinimum": 0, "exclusiveMaximum": 1}, 0.5),
    ({"type": "boolean"}, False),
    ({"type": "string", "minLength": 2}, "xx"),
    ({"type": "array", "items": {"type": "integer", "minimum": 1}, "minItems": 2}, [1, 1]),
    ({"type": "array", "prefixItems": [{"type": "integer"}, {"type": "string"}]}, [0, ""]),
    ({"const": "z"}, "z"),
    ({"anyOf": [{"type": "string"}, {"type": "integer"}]}, ""),
    ({}, None),
])
def test_minimal_value(schema: dict[str, Any], value: Any) -> None:
    assert minimal_value(schema) == value
