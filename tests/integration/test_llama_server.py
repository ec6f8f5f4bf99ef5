"""Raw-HTTP checks of a real OpenAI-compatible server (llama-cpp-python) on a tiny random model.

These talk to the server with plain ``httpx`` on purpose: they pin down what the server
itself does (grammar-constrained JSON, usage, latency), independent of maconav's client.
"""

from __future__ import annotations

import json
import statistics
import time
from typing import Any

import httpx
import pytest
from tiny_model import write_tiny_gguf

pytestmark = pytest.mark.integration

# The shape maconav asks for: an enum, a boolean and an integer id, nothing else.
SCHEMA: dict[str, Any] = {
    "type": "object",
    "properties": {
        "action": {"type": "string", "enum": ["forward", "turn_left", "turn_right", "stop"]},
        "done": {"type": "boolean"},
        "id": {"type": "integer"},
    },
    "required": ["action", "done", "id"],
    "additionalProperties": False,
}

PROMPTS = [
    "Go to the red door.",
    "You see a key on your left. What next?",
    "Return the JSON for the next step.",
    "The goal is behind you.",
    "Landmark 3 is straight ahead, 2 cells away.",
    "Stop when you reach the kitchen.",
    "{\"observation\": \"wall ahead\", \"step\": 17}",
    "Ünïcödé prompt — with ‘quotes’ and emoji 🚪.",
]


def validate(instance: Any, schema: dict[str, Any], where: str = "$") -> list[str]:
    """Errors of `instance` against the small JSON-Schema subset used here (no dependency)."""
    errors: list[str] = []
    if "enum" in schema and instance not in schema["enum"]:
        errors.append(f"{where}: {instance!r} not in {schema['enum']}")
    t = schema.get("type")
    if t == "object":
        if not isinstance(instance, dict):
            return [f"{where}: expected object, got {type(instance).__name__}"]
        for key in schema.get("required", []):
            if key not in instance:
                errors.append(f"{where}: missing required {key!r}")
        props = schema.get("properties", {})
        if schema.get("additionalProperties") is False:
            errors += [f"{where}: unexpected key {k!r}" for k in instance if k not in props]
        for k, sub in props.items():
            if k in instance:
                errors += validate(instance[k], sub, f"{where}.{k}")
    elif t == "string" and not isinstance(instance, str):
        errors.append(f"{where}: expected string, got {instance!r}")
    elif t == "boolean" and not isinstance(instance, bool):
        errors.append(f"{where}: expected boolean, got {instance!r}")
    elif t == "integer":
        if not isinstance(instance, int) or isinstance(instance, bool):
            errors.append(f"{where}: expected integer, got {instance!r}")
        else:
            if "minimum" in schema and instance < schema["minimum"]:
                errors.append(f"{where}: {instance} < minimum {schema['minimum']}")
            if "maximum" in schema and instance > schema["maximum"]:
                errors.append(f"{where}: {instance} > maximum {schema['maximum']}")
    return errors


# Other shapes a client may ask for; the tiny model answers them validly too.
EXTRA_SCHEMAS: dict[str, dict[str, Any]] = {
    "free_string": {**SCHEMA, "properties": {**SCHEMA["properties"], "reason": {"type": "string"}},
                    "required": [*SCHEMA["required"], "reason"]},
    "bounded_string": {
        **SCHEMA,
        "properties": {**SCHEMA["properties"],
                       "reason": {"type": "string", "minLength": 3, "maxLength": 20}},
        "required": [*SCHEMA["required"], "reason"],
    },
    "array_of_objects": {
        "type": "object",
        "properties": {"steps": {"type": "array", "items": SCHEMA, "minItems": 1, "maxItems": 3}},
        "required": ["steps"],
        "additionalProperties": False,
    },
}


def chat(server: Any, prompt: str, **extra: Any) -> tuple[dict[str, Any], float]:
    body: dict[str, Any] = {
        "model": server.model,
        "messages": [
            {"role": "system", "content": "Reply with one JSON object."},
            {"role": "user", "content": prompt},
        ],
        "response_format": {"type": "json_object", "schema": SCHEMA},
        "max_tokens": 64,
        "temperature": 0,
    }
    body.update(extra)
    t0 = time.perf_counter()
    r = httpx.post(f"{server.base_url}/chat/completions", json=body, timeout=60.0)
    elapsed = time.perf_counter() - t0
    assert r.status_code == 200, r.text
    return r.json(), elapsed


def content_of(reply: dict[str, Any]) -> str:
    return reply["choices"][0]["message"]["content"]


def test_tiny_model_is_deterministic_and_small(tmp_path):
    pytest.importorskip("gguf")
    a = write_tiny_gguf(tmp_path / "a.gguf", seed=3).read_bytes()
    b = write_tiny_gguf(tmp_path / "b.gguf", seed=3).read_bytes()
    c = write_tiny_gguf(tmp_path / "c.gguf", seed=4).read_bytes()
    assert a == b != c
    assert len(a) < 1_000_000


def test_models_endpoint_lists_the_alias(llama_server):
    r = httpx.get(f"{llama_server.base_url}/models", timeout=10.0)
    assert r.status_code == 200
    ids = [m["id"] for m in r.json()["data"]]
    assert llama_server.model in ids


def test_schema_constrained_replies_parse_and_validate(llama_server):
    """Greedy decoding under the schema grammar: every reply is a valid instance."""
    bad: list[str] = []
    latencies: list[float] = []
    replies: list[str] = []
    for prompt in PROMPTS:
        for seed in (0, 1):
            reply, dt = chat(llama_server, prompt, seed=seed)
            latencies.append(dt)
            text = content_of(reply)
            replies.append(text)
            try:
                errs = validate(json.loads(text), SCHEMA)
            except json.JSONDecodeError as e:
                errs = [f"not JSON ({e})"]
            if errs:
                bad.append(f"{prompt!r} seed={seed} finish={reply['choices'][0]['finish_reason']}"
                           f" -> {text!r}: {errs}")
    n = len(replies)
    print(f"\nschema-valid {n - len(bad)}/{n}; median latency "
          f"{statistics.median(latencies):.3f}s; distinct replies {len(set(replies))}")
    assert not bad, "invalid replies:\n" + "\n".join(bad)


@pytest.mark.parametrize("name", sorted(EXTRA_SCHEMAS))
def test_other_schema_shapes_validate(llama_server, name):
    schema = EXTRA_SCHEMAS[name]
    for prompt in PROMPTS[:4]:
        for temperature in (0, 0.8):
            reply, _ = chat(llama_server, prompt, temperature=temperature, seed=7,
                            response_format={"type": "json_object", "schema": schema})
            text = content_of(reply)
            assert validate(json.loads(text), schema) == [], text


def test_sampled_replies_are_valid_too(llama_server):
    """With temperature > 0 (a client's default, say) the grammar still holds."""
    bad = []
    for i, prompt in enumerate(PROMPTS):
        reply, _ = chat(llama_server, prompt, temperature=0.8, seed=100 + i)
        text = content_of(reply)
        try:
            errs = validate(json.loads(text), SCHEMA)
        except json.JSONDecodeError as e:
            errs = [f"not JSON ({e})"]
        if errs:
            bad.append(f"{prompt!r} -> {text!r}: {errs}")
    assert not bad, "invalid replies:\n" + "\n".join(bad)


def test_reply_shape_and_finish_reason(llama_server):
    reply, _ = chat(llama_server, PROMPTS[0])
    assert reply["object"] == "chat.completion"
    choice = reply["choices"][0]
    assert choice["message"]["role"] == "assistant"
    # The model ends the object itself (EOS) long before max_tokens.
    assert choice["finish_reason"] == "stop"


def test_greedy_is_deterministic(llama_server):
    a, _ = chat(llama_server, PROMPTS[1])
    b, _ = chat(llama_server, PROMPTS[1])
    assert content_of(a) == content_of(b)


def test_usage_fields_are_present(llama_server):
    reply, _ = chat(llama_server, PROMPTS[2])
    usage = reply["usage"]
    assert usage["prompt_tokens"] > 0
    assert usage["completion_tokens"] > 0
    assert usage["total_tokens"] == usage["prompt_tokens"] + usage["completion_tokens"]
    # Byte-level vocabulary: a reply costs about one token per byte, never more.
    assert usage["completion_tokens"] <= len(content_of(reply).encode()) + 1


def test_plain_json_object_without_schema(llama_server):
    reply, _ = chat(llama_server, PROMPTS[3], response_format={"type": "json_object"})
    assert isinstance(json.loads(content_of(reply)), dict)


def test_latency_per_call(llama_server):
    latencies = [chat(llama_server, p)[1] for p in PROMPTS]
    median = statistics.median(latencies)
    print(f"\nmedian latency {median:.3f}s over {len(latencies)} calls "
          f"(min {min(latencies):.3f}s, max {max(latencies):.3f}s)")
    assert median < 5.0
