"""A pydantic model's JSON schema in OpenAI's strict subset, and the way back.

Strict structured output wants every object closed (``additionalProperties:
false``) and every property required, with no defaults. A field that pydantic
treats as optional (``X | None``, or any field with a default) therefore becomes
*nullable but required*: the model writes ``null`` where it means "unset".
:func:`restore_defaults` undoes that before validation, dropping the nulls that
the field itself does not accept so that pydantic fills in the default.

>>> from pydantic import BaseModel
>>> class Step(BaseModel):
...     action: str
...     speed: int = 1
>>> schema = strict_schema(Step)
>>> schema["required"], schema["properties"]["speed"]["type"], schema["additionalProperties"]
(['action', 'speed'], ['integer', 'null'], False)
>>> Step.model_validate(restore_defaults(Step, {"action": "go", "speed": None}))
Step(action='go', speed=1)
"""

from __future__ import annotations

import copy
import functools
import json
import re
from collections.abc import Mapping
from typing import Any

from pydantic import BaseModel

_REF_PREFIX = "#/$defs/"
#: Keys that only annotate a schema; a nullable wrapper carries them on the outside.
_ANNOTATIONS = ("title", "description")


def strict_schema(model: type[BaseModel]) -> dict[str, Any]:
    """The JSON schema of ``model`` rewritten to OpenAI's strict rules (a fresh copy)."""
    return copy.deepcopy(_strict_schema(model))


def schema_name(model: type[BaseModel]) -> str:
    """The model's name as OpenAI accepts it for a schema or tool (``[a-zA-Z0-9_-]{1,64}``)."""
    return re.sub(r"[^a-zA-Z0-9_-]", "_", model.__name__)[:64] or "reply"


def schema_instructions(model: type[BaseModel]) -> str:
    """The schema as text instructions, for servers without structured output (``prompt`` mode).

    >>> from pydantic import BaseModel
    >>> class Ok(BaseModel):
    ...     ok: bool
    >>> print(schema_instructions(Ok).splitlines()[-1])  # doctest: +ELLIPSIS
    {"properties":{"ok":{"title":"Ok","type":"boolean"}},"required":["ok"],...}
    """
    schema = json.dumps(strict_schema(model), separators=(",", ":"))
    return ("Reply with one JSON object and nothing else: no prose, no code fences. "
            "It must validate against the JSON Schema below. Every property is required; "
            "write null for an optional value you leave unset.\n" + schema)


def restore_defaults(model: type[BaseModel], data: Any) -> Any:
    """``data`` without the nulls a strict schema allowed for defaulted, non-nullable fields.

    Walks the data along the model's own schema, into nested models and lists. A
    value whose schema is a union of several models is left alone (pydantic decides
    which branch applies, not us).
    """
    root = _plain_schema(model)
    return _restore(data, root, root)


def resolve_ref(root: Mapping[str, Any], ref: str) -> dict[str, Any]:
    """The schema a local ``$ref`` (``#/$defs/Name``) of ``root`` points to."""
    if not ref.startswith(_REF_PREFIX):
        raise ValueError(f"unsupported $ref {ref!r} (only {_REF_PREFIX}... is)")
    return root["$defs"][ref[len(_REF_PREFIX):]]


@functools.lru_cache(maxsize=256)
def _plain_schema(model: type[BaseModel]) -> dict[str, Any]:
    return model.model_json_schema()


@functools.lru_cache(maxsize=256)
def _strict_schema(model: type[BaseModel]) -> dict[str, Any]:
    root = copy.deepcopy(_plain_schema(model))
    if "$ref" in root:  # a recursive model: pydantic puts the model itself in $defs too
        root = {**copy.deepcopy(resolve_ref(root, root["$ref"])), "$defs": root["$defs"]}
    if root.get("type") != "object":
        raise ValueError(f"{model.__name__}: strict output needs an object at the root")
    return _strict(root, root, model.__name__)


def _strict(schema: dict[str, Any], root: dict[str, Any], where: str) -> dict[str, Any]:
    """Rewrite one (sub)schema in place and return it; ``where`` names it in errors."""
    schema.pop("default", None)
    # pydantic writes discriminated unions as oneOf; strict mode only knows anyOf.
    if "oneOf" in schema:
        schema["anyOf"] = schema.pop("oneOf")
        schema.pop("discriminator", None)
    for name, sub in schema.get("$defs", {}).items():
        _strict(sub, root, name)
    for key in ("anyOf", "allOf", "prefixItems"):
        if key in schema:
            schema[key] = [_strict(sub, root, where) for sub in schema[key]]
    if isinstance(schema.get("items"), dict):
        schema["items"] = _strict(schema["items"], root, where)
    kind = schema.get("type")
    if "properties" in schema or kind == "object" or (isinstance(kind, list)
                                                      and "object" in kind):
        _close_object(schema, root, where)
    if "$ref" in schema and len(schema) > 1:
        # A $ref with siblings (a field's description) is not allowed: inline one level.
        target = copy.deepcopy(resolve_ref(root, schema.pop("$ref")))
        schema.update({**_strict(target, root, where), **schema})
    return schema


def _close_object(schema: dict[str, Any], root: dict[str, Any], where: str) -> None:
    properties: dict[str, Any] = schema.get("properties", {})
    if isinstance(schema.get("additionalProperties"), dict) or (
            not properties and schema.get("additionalProperties", False) is not False):
        raise ValueError(f"{where}: free-form objects (dict fields) cannot be expressed in "
                         "OpenAI strict mode; use a model with named fields")
    required = set(schema.get("required", []))
    schema["properties"] = {
        name: _strict(sub if name in required else _nullable(sub, root), root, f"{where}.{name}")
        for name, sub in properties.items()}
    schema["required"] = list(properties)
    schema["additionalProperties"] = False


def _nullable(schema: dict[str, Any], root: dict[str, Any]) -> dict[str, Any]:
    """``schema`` that also accepts null (unchanged if it already does)."""
    schema = {k: v for k, v in schema.items() if k != "default"}
    if _accepts_null(schema, root):
        return schema
    if "anyOf" in schema:
        return {**schema, "anyOf": [*schema["anyOf"], {"type": "null"}]}
    kind = schema.get("type")
    if isinstance(kind, str) and "enum" not in schema and "const" not in schema:
        return {**schema, "type": [kind, "null"]}
    # An enum or a $ref cannot take "null" into its type: wrap it in a union instead.
    outer = {k: schema.pop(k) for k in _ANNOTATIONS if k in schema}
    return {"anyOf": [schema, {"type": "null"}], **outer}


def _accepts_null(schema: dict[str, Any], root: dict[str, Any]) -> bool:
    if "$ref" in schema:
        schema = resolve_ref(root, schema["$ref"])
    kind = schema.get("type")
    if kind == "null" or (isinstance(kind, list) and "null" in kind):
        return True
    if None in schema.get("enum", ()) or ("const" in schema and schema["const"] is None):
        return True
    return any(_accepts_null(sub, root) for sub in schema.get("anyOf", schema.get("oneOf", [])))


def _restore(value: Any, schema: dict[str, Any], root: dict[str, Any]) -> Any:
    if not isinstance(value, (list, dict)):
        return value
    key = "items" if isinstance(value, list) else "properties"
    shapes = [s for s in _alternatives(schema, root) if isinstance(s.get(key), dict)]
    if len(shapes) != 1:
        return value  # nothing to follow, or a union whose branch pydantic decides
    shape = shapes[0]
    if isinstance(value, list):
        return [_restore(item, shape["items"], root) for item in value]
    properties, required = shape["properties"], set(shape.get("required", []))
    restored = {}
    for name, item in value.items():
        sub = properties.get(name)
        if sub is None:
            restored[name] = item
        elif item is not None or name in required or _accepts_null(sub, root):
            restored[name] = _restore(item, sub, root)
    return restored


def _alternatives(schema: dict[str, Any], root: dict[str, Any]) -> list[dict[str, Any]]:
    """The branches of a union (flattened, refs followed), or the schema itself."""
    if "$ref" in schema:
        schema = resolve_ref(root, schema["$ref"])
    branches = schema.get("anyOf", schema.get("oneOf"))
    if branches is None:
        return [schema]
    return [alternative for branch in branches for alternative in _alternatives(branch, root)]


__all__ = ["resolve_ref", "restore_defaults", "schema_instructions", "schema_name",
           "strict_schema"]


_EXAMPLE_MARKERS = ("for example:", "of this form")
_STRING_FIELD = re.compile(r'"(\w+)":\s*"([^"]*)"')


def example_strings(prompt: str) -> dict[str, str]:
    """The free-text fields of the example reply a prompt shows (after "for example:" or
    "of this form"), by field name: what a model that copies instead of answering writes.

    >>> example_strings('Reply like this, for example:\\n{"reason": "<why>", "vertex": 12}')
    {'reason': '<why>'}
    """
    at = max(prompt.find(marker) for marker in _EXAMPLE_MARKERS)
    if at < 0:
        return {}
    return dict(_STRING_FIELD.findall(prompt[at:]))
