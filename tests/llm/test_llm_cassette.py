"""CassetteBackend: record, replay bit-identically, queues per key, misses, torn lines, secrets."""

from __future__ import annotations

import json
from collections.abc import Callable
from enum import Enum
from pathlib import Path
from typing import Any

import httpx
import pytest
from pydantic import BaseModel

from maconav.llm.cassette import CassetteBackend, request_key
from maconav.llm.errors import CassetteMissError, RefusalError, TransportError
from maconav.llm.openai import OpenAICompatibleClient
from maconav.llm.testing import ScriptedBackend, chat_completion
from maconav.llm.types import ChatRequest, Decoding, ImagePart, Message


class Room(str, Enum):
    kitchen = "kitchen"
    hall = "hall"


class Where(BaseModel):
    room: Room
    confidence: float = 1.0
    note: str | None = None


IMAGE = ImagePart(data=b"\x89PNG pixels", media_type="image/png")


def ask(text: str = "Where am I?", **fields: Any) -> ChatRequest:
    return ChatRequest(messages=[Message.system("You see."), Message.user(text, [IMAGE])],
                       output=Where, role="observer", **fields)


def lines(path: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in path.read_text().splitlines()]


def test_record_then_replay_gives_identical_objects(tmp_path: Path) -> None:
    path = tmp_path / "run" / "calls.jsonl"
    scripted = ScriptedBackend(['{"room": "hall", "confidence": null, "note": "door"}',
                                '{"room": "kitchen", "confidence": 0.25, "note": null}'])
    recorder = CassetteBackend(scripted, path, "record")
    recorded = [recorder.complete(ask("first")), recorder.complete(ask("second"))]
    assert [e["request"]["role"] for e in lines(path)] == ["observer", "observer"]

    player = CassetteBackend(None, path, "replay", model="scripted")
    replayed = [player.complete(ask("first")), player.complete(ask("second"))]
    for old, new in zip(recorded, replayed, strict=True):
        assert new.parsed == old.parsed and type(new.parsed) is Where
        assert new.parsed.model_dump_json() == old.parsed.model_dump_json()  # type: ignore
        assert (new.text, new.usage, new.model, new.finish_reason, new.latency_s) == (
            old.text, old.usage, old.model, old.finish_reason, old.latency_s)
    assert replayed[0].parsed == Where(room=Room.hall, note="door")


def test_entries_are_lines_without_image_bytes(tmp_path: Path) -> None:
    path = tmp_path / "calls.jsonl"
    CassetteBackend(ScriptedBackend(['{"room": "hall"}']), path, "record").complete(ask())
    (entry,) = lines(path)
    assert set(entry) == {"key", "request", "reply"}
    assert set(entry["reply"]) == {"text", "usage", "model", "finish_reason", "latency_s"}
    image = entry["request"]["messages"][1]["content"][1]
    assert image == {"type": "image", "sha256": IMAGE.sha256, "media_type": "image/png"}
    assert entry["request"]["output"] == "Where"
    assert "UE5HIHBpeGVscw" not in path.read_text()  # base64 of the pixels


def test_the_key_covers_model_messages_images_decoding_and_schema() -> None:
    base = request_key(ask(), "m")
    assert request_key(ask(), "m") == base
    assert request_key(ask().model_copy(update={"role": "planner"}), "m") == base
    other_image = ChatRequest(messages=[Message.system("You see."), Message.user(
        "Where am I?", [ImagePart(data=b"other", media_type="image/png")])], output=Where)
    changed = [request_key(ask(), "other-model"), request_key(ask("Where now?"), "m"),
               request_key(other_image, "m"),
               request_key(ask(decoding=Decoding(temperature=0.5)), "m"),
               request_key(ask().model_copy(update={"output": None}), "m")]
    assert len({base, *changed}) == 6


def test_repeated_requests_replay_in_order_then_repeat_the_last(tmp_path: Path) -> None:
    path = tmp_path / "calls.jsonl"
    recorder = CassetteBackend(ScriptedBackend(['{"room": "hall"}', '{"room": "kitchen"}']),
                               path, "record")
    recorder.complete(ask())
    recorder.complete(ask())
    player = CassetteBackend(None, path, "replay", model="scripted")
    rooms = [player.complete(ask()).parsed.room for _ in range(3)]  # type: ignore[union-attr]
    assert rooms == [Room.hall, Room.kitchen, Room.kitchen]


def test_auto_replays_hits_and_records_misses(tmp_path: Path) -> None:
    path = tmp_path / "calls.jsonl"
    first = ScriptedBackend(['{"room": "hall"}'])
    CassetteBackend(first, path, "auto").complete(ask())
    again = ScriptedBackend(['{"room": "kitchen"}'])
    auto = CassetteBackend(again, path, "auto")
    assert auto.complete(ask()).parsed == Where(room=Room.hall)  # replayed
    assert again.requests == []
    assert auto.complete(ask("new")).parsed == Where(room=Room.kitchen)  # recorded
    assert len(again.requests) == 1 and len(lines(path)) == 2


def test_a_replay_miss_says_how_to_record(tmp_path: Path) -> None:
    player = CassetteBackend(None, tmp_path / "none.jsonl", "replay", model="m")
    with pytest.raises(CassetteMissError, match=r"observer request \(Where.*\(0 entries\)") as miss:
        player.complete(ask())
    assert "run with cassette mode 'record' or 'auto'" in str(miss.value)


def test_reply_errors_are_recorded_and_replayed(tmp_path: Path) -> None:
    path = tmp_path / "calls.jsonl"
    refusal = RefusalError("the model refused: no", "no")
    with pytest.raises(RefusalError):
        CassetteBackend(ScriptedBackend([refusal]), path, "record").complete(ask())
    with pytest.raises(RefusalError, match="the model refused: no") as caught:
        CassetteBackend(None, path, "replay", model="scripted").complete(ask())
    assert caught.value.text == "no"


def test_transport_errors_are_not_recorded(tmp_path: Path) -> None:
    path = tmp_path / "calls.jsonl"
    with pytest.raises(TransportError):
        CassetteBackend(ScriptedBackend([TransportError("down", 503, 4)]), path,
                        "record").complete(ask())
    assert not path.exists()


def test_a_verdict_on_the_request_is_recorded_and_replayed(tmp_path: Path) -> None:
    path = tmp_path / "calls.jsonl"
    too_long = TransportError("HTTP 400: maximum context length is 2048 tokens", 400, 1)
    with pytest.raises(TransportError):
        CassetteBackend(ScriptedBackend([too_long]), path, "record").complete(ask())
    with pytest.raises(TransportError, match="maximum context length") as caught:
        CassetteBackend(None, path, "replay", model="scripted").complete(ask())
    assert (caught.value.status, caught.value.attempts) == (400, 1)


def test_a_torn_last_line_is_ignored_and_repaired(tmp_path: Path) -> None:
    path = tmp_path / "calls.jsonl"
    CassetteBackend(ScriptedBackend(['{"room": "hall"}']), path, "record").complete(ask("a"))
    with path.open("a") as file:
        file.write('{"key": "abc", "request": {"mod')  # a crash mid-write
    player = CassetteBackend(None, path, "replay", model="scripted")
    assert player.complete(ask("a")).parsed == Where(room=Room.hall)
    assert path.read_text().endswith('"mod')  # replay leaves the file alone
    auto = CassetteBackend(ScriptedBackend(['{"room": "kitchen"}']), path, "auto")
    auto.complete(ask("b"))
    assert [e["request"]["messages"][1]["content"][0]["text"] for e in lines(path)] == ["a", "b"]


def test_an_unterminated_complete_last_line_is_kept(tmp_path: Path) -> None:
    path = tmp_path / "calls.jsonl"
    CassetteBackend(ScriptedBackend(['{"room": "hall"}']), path, "record").complete(ask("a"))
    path.write_text(path.read_text().rstrip("\n"))
    auto = CassetteBackend(ScriptedBackend(['{"room": "kitchen"}']), path, "auto")
    assert auto.complete(ask("a")).parsed == Where(room=Room.hall)
    auto.complete(ask("b"))
    assert len(lines(path)) == 2


def test_a_corrupt_middle_line_is_an_error(tmp_path: Path) -> None:
    path = tmp_path / "calls.jsonl"
    path.write_text('not json\n{"key": "k"}\n')
    with pytest.raises(ValueError, match=r"calls\.jsonl:1 is not a cassette entry"):
        CassetteBackend(None, path, "replay", model="m")


def test_bad_configurations_are_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="needs an inner backend"):
        CassetteBackend(None, tmp_path / "c.jsonl", "record")
    with pytest.raises(ValueError, match="needs model="):
        CassetteBackend(None, tmp_path / "c.jsonl", "replay")
    with pytest.raises(ValueError, match="cassette mode"):
        CassetteBackend(ScriptedBackend([]), tmp_path / "c.jsonl", "rewind")  # type: ignore


def test_a_recorded_client_leaves_no_key_in_the_file(tmp_path: Path, api_key: str,
                                                     make_client: Callable[..., Any]) -> None:
    # Even a server that echoes the key back cannot get it into the cassette.
    def echo(request: httpx.Request) -> httpx.Response:
        return httpx.Response(200, json=chat_completion(
            json.dumps({"room": "hall", "note": request.headers["authorization"]}),
            model=f"model for {request.headers['authorization']}"))

    client: OpenAICompatibleClient = make_client(transport=httpx.MockTransport(echo))
    path = tmp_path / "calls.jsonl"
    reply = CassetteBackend(client, path, "record").complete(ask())
    assert reply.parsed == Where(room=Room.hall, note="Bearer [redacted]")
    text = path.read_text()
    assert "test-model" in text and api_key not in text
    replayed = CassetteBackend(None, path, "replay", model="test-model").complete(ask())
    assert replayed.parsed == reply.parsed
