"""``maconav doctor``: modes, speeds and minutes per 100 actions, measured on a fake server."""

from __future__ import annotations

import pytest

from maconav.cli import main
from maconav.eval.doctor import diagnose
from maconav.llm.errors import ServerCheckError
from maconav.llm.testing import (
    FaultServer,
    ReceivedRequest,
    ServerReply,
    allow_network,
    chat_completion,
    error_body,
    minimal_completion,
)


def like_llama_cpp(request: ReceivedRequest) -> ServerReply:
    """No json_schema mode; a 4096-token window; usage as long as asked for."""
    body = request.json()
    if body.get("response_format", {}).get("type") == "json_schema":
        return ServerReply(error_body("not supported"), status=500)
    prompt = sum(len(m["content"]) for m in body["messages"]) // 4
    if prompt > 4096:
        return ServerReply(error_body(f"Requested tokens ({prompt}) exceed context window of "
                                      "4096"), status=400)
    if body.get("response_format") or body.get("tools") or "schema" in str(body["messages"]):
        return minimal_completion(request)
    completion = body["max_tokens"]  # a model that always talks to the limit
    return ServerReply(chat_completion("word " * completion, finish_reason="length", usage={
        "prompt_tokens": prompt, "completion_tokens": completion,
        "total_tokens": prompt + completion}), delay_s=0.002 * completion)


def test_doctor_names_modes_speeds_context_and_minutes() -> None:
    with FaultServer(default=like_llama_cpp) as server, allow_network():
        found = diagnose(server.base_url, "m", timeout=10)
    assert found.modes["json_schema"].startswith("no: (HTTP 500)")
    assert found.modes["json_object_schema"].startswith("yes, ")
    assert found.context == 4096
    assert found.decode_tps is not None and found.prompt_tps is not None
    assert set(found.minutes_per_100) == {"paper", "economy"}
    assert found.minutes_per_100["economy"] < found.minutes_per_100["paper"]
    table = found.table()
    assert "| structured mode json_schema" in table and "| context length" in table
    assert "minutes per 100 actions, economy" in table


def test_doctor_on_nothing_is_a_one_line_error(capsys: pytest.CaptureFixture[str]) -> None:
    with allow_network(), pytest.raises(ServerCheckError, match="cannot reach the LLM server"):
        diagnose("http://127.0.0.1:9/v1", "m")
    assert main(["doctor", "--llm", "not-a-url", "--model", "m"]) == 2
    assert capsys.readouterr().err.count("\n") == 1
