"""OpenAICompatibleClient on a mock transport: the wire format, the reply checks, the key."""

from __future__ import annotations

import json
import logging
from collections.abc import Callable
from typing import Any, Literal

import httpx
import pytest
from pydantic import BaseModel, Field

from maconav.llm.errors import (
    EmptyReplyError,
    InvalidReplyError,
    RefusalError,
    TransportError,
    TruncatedReplyError,
)
from maconav.llm.images import data_uri
from maconav.llm.openai import OpenAICompatibleClient
from maconav.llm.schema import schema_instructions, strict_schema
from maconav.llm.testing import FakeClock, chat_completion, error_body
from maconav.llm.types import ChatRequest, Decoding, ImagePart, Message

MakeClient = Callable[..., OpenAICompatibleClient]
IMAGE = ImagePart(data=b"\x89PNG fake", media_type="image/png")


class Move(BaseModel):
    direction: Literal["forward", "left", "right", "stop"]
    steps: int = Field(default=1, ge=1)


def ok(content: str | None = '{"direction": "left", "steps": null}',
       **fields: Any) -> httpx.Response:
    return httpx.Response(200, json=chat_completion(content, **fields))


def ask(output: type[BaseModel] | None = Move, **fields: Any) -> ChatRequest:
    return ChatRequest(messages=[Message.system("You drive."), Message.user("Where now?")],
                       output=output, **fields)


@pytest.fixture
def sent(make_client: MakeClient, wire: Any) -> Callable[..., dict[str, Any]]:
    """The JSON body the client POSTs for a request (answered with ``reply``)."""

    def body(request: ChatRequest, reply: httpx.Response | None = None,
             **options: Any) -> dict[str, Any]:
        wire.push(reply or ok())
        make_client(**options).complete(request)
        return wire.bodies()[-1]

    return body


# --- the request ----------------------------------------------------------------------

def test_posts_to_chat_completions_with_the_model(make_client: MakeClient, wire: Any) -> None:
    wire.push(ok())
    reply = make_client(base_url="http://llm.test/v1/").complete(ask())
    assert reply.parsed == Move(direction="left")
    (request,) = wire.requests
    assert request.method == "POST" and str(request.url) == "http://llm.test/v1/chat/completions"
    assert json.loads(request.content)["model"] == "test-model"


def test_text_messages_are_strings_and_images_are_parts(sent: Callable[..., Any]) -> None:
    request = ChatRequest(messages=[Message.system("sys"), Message.user("look", [IMAGE]),
                                    Message.assistant("ok")])
    assert sent(request, ok("free"))["messages"] == [
        {"role": "system", "content": "sys"},
        {"role": "user", "content": [{"type": "text", "text": "look"},
                                     {"type": "image_url", "image_url": {"url": data_uri(IMAGE)}}]},
        {"role": "assistant", "content": "ok"}]


def test_decoding_becomes_sampling_parameters(sent: Callable[..., Any]) -> None:
    body = sent(ask(decoding=Decoding(temperature=0.7, max_tokens=64, top_p=0.9, seed=7)))
    assert (body["temperature"], body["max_tokens"], body["top_p"], body["seed"]) == (
        0.7, 64, 0.9, 7)
    body = sent(ask(decoding=Decoding(seed=None)))
    assert body["temperature"] == 0.0 and body["max_tokens"] == 512
    assert "top_p" not in body and "seed" not in body


def test_json_schema_mode(sent: Callable[..., Any]) -> None:
    body = sent(ask(), structured_mode="json_schema")
    assert body["response_format"] == {"type": "json_schema", "json_schema": {
        "name": "Move", "strict": True, "schema": strict_schema(Move)}}
    assert "tools" not in body


def test_json_object_schema_mode(sent: Callable[..., Any]) -> None:
    body = sent(ask(), structured_mode="json_object_schema")
    assert body["response_format"] == {"type": "json_object", "schema": strict_schema(Move)}


def test_tools_mode_forces_one_function(make_client: MakeClient, wire: Any) -> None:
    wire.push(ok(None, tool_arguments='{"direction": "stop", "steps": 2}'))
    parsed = make_client(structured_mode="tools").complete(ask()).parsed
    assert parsed == Move(direction="stop", steps=2)
    body = wire.bodies()[0]
    (tool,) = body["tools"]
    assert tool["type"] == "function" and tool["function"]["name"] == "Move"
    assert tool["function"]["parameters"] == strict_schema(Move)
    assert body["tool_choice"] == {"type": "function", "function": {"name": "Move"}}
    assert "response_format" not in body


def test_tool_arguments_sent_as_an_object_are_accepted(make_client: MakeClient,
                                                       wire: Any) -> None:
    body = chat_completion(None, tool_arguments="{}")
    body["choices"][0]["message"]["tool_calls"][0]["function"]["arguments"] = {
        "direction": "right", "steps": 3}
    wire.push(httpx.Response(200, json=body))
    reply = make_client(structured_mode="tools").complete(ask())
    assert reply.parsed == Move(direction="right", steps=3)


def test_prompt_mode_puts_the_schema_in_the_system_message(sent: Callable[..., Any]) -> None:
    body = sent(ask(), structured_mode="prompt")
    assert "response_format" not in body and "tools" not in body
    assert body["messages"] == [
        {"role": "system", "content": "You drive.\n" + schema_instructions(Move)},
        {"role": "user", "content": "Where now?"}]
    no_system = ChatRequest(messages=[Message.user("Where now?")], output=Move)
    assert sent(no_system, structured_mode="prompt")["messages"][0] == {
        "role": "system", "content": schema_instructions(Move)}


def test_prompt_mode_tolerates_a_fenced_reply(make_client: MakeClient, wire: Any) -> None:
    wire.push(ok('Sure:\n```json\n{"direction": "forward", "steps": 4}\n```'))
    reply = make_client(structured_mode="prompt").complete(ask())
    assert reply.parsed == Move(direction="forward", steps=4)
    assert reply.text.startswith("Sure:")


@pytest.mark.parametrize("mode", ["json_schema", "json_object_schema", "tools", "prompt"])
def test_free_text_requests_ask_for_no_structure(make_client: MakeClient, wire: Any,
                                                 mode: str) -> None:
    wire.push(ok("Turn left at the door."))
    reply = make_client(structured_mode=mode).complete(ask(output=None))
    body = wire.bodies()[0]
    assert not {"response_format", "tools", "tool_choice"} & set(body)
    assert body["messages"][0]["content"] == "You drive."
    assert reply.parsed is None and reply.text == "Turn left at the door."


def test_too_many_images_is_refused_before_sending(make_client: MakeClient, wire: Any) -> None:
    request = ChatRequest(messages=[Message.user("a", [IMAGE, IMAGE]), Message.user("b", [IMAGE])])
    with pytest.raises(ValueError, match="3 images .* max_images=2"):
        make_client(max_images=2).complete(request)
    assert wire.requests == []


def test_bad_options_are_refused(make_client: MakeClient) -> None:
    with pytest.raises(ValueError, match="structured_mode"):
        make_client(structured_mode="grammar")
    with pytest.raises(ValueError, match="max_images"):
        make_client(max_images=-1)


# --- the reply ------------------------------------------------------------------------

def test_a_reply_carries_text_usage_model_and_raw(make_client: MakeClient, wire: Any) -> None:
    usage = {"prompt_tokens": 30, "completion_tokens": 5, "total_tokens": 35,
             "prompt_tokens_details": {"cached_tokens": 16, "audio_tokens": 0},
             "completion_tokens_details": {"reasoning_tokens": 2, "note": "x",
                                           "accepted_prediction_tokens": None}}
    response = ok(model="served-model-2024", usage=usage)
    wire.push(response)
    reply = make_client().complete(ask())
    assert reply.text == '{"direction": "left", "steps": null}'
    assert reply.finish_reason == "stop" and reply.model == "served-model-2024"
    assert (reply.usage.prompt_tokens, reply.usage.completion_tokens,
            reply.usage.total_tokens) == (30, 5, 35)
    assert reply.usage.details == {"prompt_cached_tokens": 16, "prompt_audio_tokens": 0,
                                   "completion_reasoning_tokens": 2}
    assert reply.raw == response.json()


def test_missing_usage_and_model_fall_back(make_client: MakeClient, wire: Any) -> None:
    bare = chat_completion('{"direction": "stop"}')
    del bare["usage"], bare["model"]
    partial = chat_completion('{"direction": "stop"}',
                              usage={"prompt_tokens": 3, "completion_tokens": 4})
    wire.push(httpx.Response(200, json=bare), httpx.Response(200, json=partial))
    client = make_client()
    reply = client.complete(ask())
    assert reply.model == "test-model" and reply.usage.total_tokens == 0
    assert client.complete(ask()).usage.total_tokens == 7


def test_latency_is_measured_on_the_clock(clock: FakeClock) -> None:
    def slow(request: httpx.Request) -> httpx.Response:
        clock.now += 0.25
        return ok()

    client = OpenAICompatibleClient("http://llm.test/v1", "m", transport=httpx.MockTransport(slow),
                                    clock=clock, sleep=clock.sleep)
    assert client.complete(ask()).latency_s == pytest.approx(0.25)


@pytest.mark.parametrize("response, error, text", [
    (ok("", refusal="I can't help with that."), RefusalError, "I can't help with that."),
    (ok('{"direction": "le', finish_reason="length"), TruncatedReplyError, '{"direction": "le'),
    (ok(""), EmptyReplyError, ""),
    (ok(None), EmptyReplyError, ""),
    (ok("  \n"), EmptyReplyError, "  \n"),
    (ok('{"direction": left}'), InvalidReplyError, '{"direction": left}'),
    (ok('{"direction": "up"}'), InvalidReplyError, '{"direction": "up"}'),
    (ok('{"direction": "left", "steps": 0}'), InvalidReplyError,
     '{"direction": "left", "steps": 0}'),
])
def test_reply_checks(make_client: MakeClient, wire: Any, response: httpx.Response,
                      error: type[Exception], text: str) -> None:
    wire.push(response)
    with pytest.raises(error) as caught:
        make_client().complete(ask())
    assert caught.value.text == text  # type: ignore[attr-defined]
    assert len(wire.requests) == 1  # what the reply says is never retried


def test_a_body_that_is_no_chat_completion_is_an_invalid_reply(make_client: MakeClient,
                                                               wire: Any) -> None:
    wire.push(httpx.Response(200, text="<html>proxy login</html>"),
              httpx.Response(200, json={"choices": []}), httpx.Response(200, json=[1, 2]))
    client = make_client()
    with pytest.raises(InvalidReplyError, match="not JSON") as caught:
        client.complete(ask())
    assert caught.value.text == "<html>proxy login</html>"
    for _ in range(2):
        with pytest.raises(InvalidReplyError, match=r"no choices\[0\]\.message"):
            client.complete(ask())


# --- the key --------------------------------------------------------------------------

def test_the_key_goes_in_the_authorization_header_only(make_client: MakeClient, wire: Any,
                                                       api_key: str) -> None:
    wire.push(ok())
    client = make_client()
    client.complete(ask())
    (request,) = wire.requests
    assert request.headers["authorization"] == f"Bearer {api_key}"
    assert api_key not in request.content.decode() and api_key not in str(request.url)
    assert api_key not in repr(client) and api_key not in str(client)


def test_an_echoed_key_is_scrubbed_from_replies_and_errors(make_client: MakeClient, wire: Any,
                                                          api_key: str) -> None:
    wire.push(ok('{"direction": "left"}', model=f"echo {api_key}"),
              httpx.Response(401, json=error_body(f"Incorrect API key provided: {api_key}")),
              ok("", refusal=f"not with key {api_key}"))
    client = make_client()
    reply = client.complete(ask())
    assert api_key not in json.dumps(reply.raw) and api_key not in reply.model_dump_json()
    with pytest.raises(TransportError, match="Incorrect API key provided") as denied:
        client.complete(ask())
    assert api_key not in str(denied.value)
    with pytest.raises(RefusalError) as refused:
        client.complete(ask())
    assert api_key not in str(refused.value) and api_key not in refused.value.text


def test_debug_logs_never_show_the_key(make_client: MakeClient, wire: Any, api_key: str,
                                       caplog: pytest.LogCaptureFixture) -> None:
    wire.push(httpx.Response(503), ok())
    with caplog.at_level(logging.DEBUG):
        make_client().complete(ask())
    assert any("attempt 1 failed" in r.getMessage() for r in caplog.records)
    assert all(api_key not in r.getMessage() for r in caplog.records)


def test_the_key_falls_back_to_the_environment(make_client: MakeClient, wire: Any,
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    def authorization() -> str | None:
        wire.push(ok())
        make_client(api_key=None).complete(ask())
        return wire.requests[-1].headers.get("authorization")

    monkeypatch.delenv("MACONAV_API_KEY", raising=False)
    monkeypatch.delenv("OPENAI_API_KEY", raising=False)
    assert authorization() is None  # a local server needs none
    monkeypatch.setenv("OPENAI_API_KEY", "sk-openai")
    assert authorization() == "Bearer sk-openai"
    monkeypatch.setenv("MACONAV_API_KEY", "sk-maconav")
    assert authorization() == "Bearer sk-maconav"
