"""Record model replies to a JSONL file and replay them, so a run can be repeated exactly.

A request's key is the sha256 of a canonical JSON of the model name, the
messages (images by their sha256 and media type, never their bytes), the decoding
parameters and the strict output schema. Each line of the cassette is one call::

    {"key": ..., "request": <summary>, "reply": {"text", "usage", "model", "finish_reason",
     "latency_s"}}

or, for a call whose reply was unusable, ``"error": {"type", "message", "text"}``
instead of ``"reply"``: a refusal or a truncated reply is the model's answer too,
and a replay must see it again. Transport failures are not recorded (they say
nothing about the model, and a re-record should try again), except a 4xx that is not
retried (400, 404, 422, …): the server's verdict on the request itself, such as a
prompt longer than its context, which the same request gets again.

Modes: ``record`` calls the inner backend every time and appends; ``replay`` never
calls it (a miss raises :class:`~maconav.llm.errors.CassetteMissError`); ``auto``
replays what is recorded and records what is not. A key recorded several times
replays its entries in order; in ``replay`` mode the last one repeats once they
run out, in ``auto`` mode a new one is recorded. Record mode appends: delete the
file to re-record from scratch.

>>> import tempfile
>>> from pathlib import Path
>>> from pydantic import BaseModel
>>> from maconav.llm.testing import ScriptedBackend
>>> from maconav.llm.types import ChatRequest, Message
>>> class Answer(BaseModel):
...     ok: bool
>>> path = Path(tempfile.mkdtemp()) / "calls.jsonl"
>>> request = ChatRequest(messages=[Message.user("?")], output=Answer)
>>> CassetteBackend(ScriptedBackend(['{"ok": true}']), path, "record").complete(request).parsed
Answer(ok=True)
>>> CassetteBackend(None, path, "replay", model="scripted").complete(request).parsed
Answer(ok=True)
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import threading
from collections import defaultdict
from pathlib import Path
from typing import Any, Literal, get_args

from maconav.llm.backend import LLMBackend
from maconav.llm.errors import (
    CassetteMissError,
    EmptyReplyError,
    InvalidReplyError,
    RefusalError,
    ReplyError,
    TransportError,
    TruncatedReplyError,
)
from maconav.llm.openai import RETRY_STATUSES
from maconav.llm.schema import strict_schema
from maconav.llm.testing import parse_reply
from maconav.llm.types import ChatReply, ChatRequest, ImagePart, LLMUsage

log = logging.getLogger(__name__)

CassetteMode = Literal["record", "replay", "auto"]
_REPLY_ERRORS: dict[str, type[ReplyError]] = {
    cls.__name__: cls for cls in (ReplyError, RefusalError, TruncatedReplyError,
                                  EmptyReplyError, InvalidReplyError)}


def request_summary(request: ChatRequest, model: str) -> dict[str, Any]:
    """What identifies a request, as JSON: images by hash, the output schema in full."""
    return {
        "model": model,
        "messages": [{"role": m.role, "content": [
            {"type": "image", "sha256": p.sha256, "media_type": p.media_type}
            if isinstance(p, ImagePart) else p.model_dump() for p in m.content]}
            for m in request.messages],
        "decoding": request.decoding.model_dump(mode="json"),
        "output": None if request.output is None else strict_schema(request.output)}


def request_key(request: ChatRequest, model: str) -> str:
    """The sha256 of the canonical JSON of :func:`request_summary`."""
    canonical = json.dumps(request_summary(request, model), sort_keys=True,
                           separators=(",", ":"), ensure_ascii=False)
    return hashlib.sha256(canonical.encode("utf-8")).hexdigest()


class CassetteBackend:
    """An :class:`LLMBackend` that records ``inner``'s replies to ``path`` and replays them.

    ``model`` names the model for the key when there is no ``inner`` (replay only);
    it defaults to ``inner.model``.
    """

    def __init__(self, inner: LLMBackend | None, path: Path, mode: CassetteMode = "auto",
                 model: str | None = None) -> None:
        if mode not in get_args(CassetteMode):
            raise ValueError(f"cassette mode must be one of {get_args(CassetteMode)}, "
                             f"not {mode!r}")
        if inner is None and mode != "replay":
            raise ValueError(f"cassette mode {mode!r} records, so it needs an inner backend")
        name = model or (inner.model if inner is not None else None)
        if not name:
            raise ValueError("a replay-only cassette needs model= (it is part of the key)")
        self.inner = inner
        self.path = Path(path)
        self.mode = mode
        self._model = name
        self._lock = threading.Lock()
        self._entries: defaultdict[str, list[dict[str, Any]]] = defaultdict(list)
        self._replayed: defaultdict[str, int] = defaultdict(int)
        for entry in _load(self.path, repair=mode != "replay"):
            self._entries[entry["key"]].append(entry)

    @property
    def model(self) -> str:
        return self._model

    def complete(self, request: ChatRequest) -> ChatReply:
        key = request_key(request, self._model)
        with self._lock:
            entry = self._lookup(key, request)
        if entry is not None:
            return _replay(request, entry)
        assert self.inner is not None  # only replay mode has none, and it never records
        summary = {**request_summary(request, self._model), "role": request.role,
                   "output": None if request.output is None else request.output.__name__}
        try:
            reply = self.inner.complete(request)
        except ReplyError as error:
            self._record({"key": key, "request": summary, "error": {
                "type": type(error).__name__, "message": str(error), "text": error.text,
                "usage": None if error.usage is None else error.usage.model_dump()}})
            raise
        except TransportError as error:
            if error.status is not None and 400 <= error.status < 500 \
                    and error.status not in RETRY_STATUSES:
                # the server's verdict on the request itself (too long a prompt, say):
                # the same request gets it again, so a replay must see it too
                self._record({"key": key, "request": summary, "error": {
                    "type": "TransportError", "message": str(error), "status": error.status,
                    "attempts": error.attempts}})
            raise
        self._record({"key": key, "request": summary, "reply": {
            "text": reply.text, "usage": reply.usage.model_dump(), "model": reply.model,
            "finish_reason": reply.finish_reason, "latency_s": reply.latency_s}})
        return reply

    def _lookup(self, key: str, request: ChatRequest) -> dict[str, Any] | None:
        """The entry to replay for ``key``, or None to record."""
        if self.mode == "record":
            return None
        entries, used = self._entries[key], self._replayed[key]
        if used < len(entries):
            self._replayed[key] += 1
            return entries[used]
        if self.mode == "auto":
            return None
        if entries:
            return entries[-1]
        output = "free text" if request.output is None else request.output.__name__
        recorded = sum(len(entries) for entries in self._entries.values())
        raise CassetteMissError(
            f"no recorded reply for a {request.role} request ({output}, model "
            f"{self._model!r}, key {key[:12]}) in {self.path} ({recorded} entries); "
            "run with cassette mode 'record' or 'auto' to record it")

    def _record(self, entry: dict[str, Any]) -> None:
        line = json.dumps(entry, ensure_ascii=False) + "\n"
        with self._lock:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            with self.path.open("a", encoding="utf-8") as file:
                file.write(line)
                file.flush()
                os.fsync(file.fileno())
            self._entries[entry["key"]].append(entry)
            self._replayed[entry["key"]] += 1


def _replay(request: ChatRequest, entry: dict[str, Any]) -> ChatReply:
    if "error" in entry:
        error = entry["error"]
        if error["type"] == "TransportError":
            raise TransportError(error["message"], error["status"], error["attempts"])
        usage = error.get("usage")
        raise _REPLY_ERRORS[error["type"]](
            error["message"], error["text"],
            None if usage is None else LLMUsage.model_validate(usage))
    reply = entry["reply"]
    # Parsed again, as the recording was: the replayed object is the recorded one.
    return ChatReply(parsed=parse_reply(request, reply["text"]), text=reply["text"],
                     usage=LLMUsage.model_validate(reply["usage"]), model=reply["model"],
                     finish_reason=reply["finish_reason"], latency_s=reply["latency_s"])


def _load(path: Path, repair: bool) -> list[dict[str, Any]]:
    """The entries of a cassette. A torn last line (a crash mid-write) is skipped; with
    ``repair`` it is cut off, so that the next entry starts on a line of its own."""
    if not path.exists():
        return []
    data = path.read_bytes()
    lines = data.split(b"\n")
    entries = []
    for number, line in enumerate(lines[:-1], start=1):
        if line.strip():
            try:
                entries.append(json.loads(line))
            except json.JSONDecodeError as error:
                raise ValueError(f"{path}:{number} is not a cassette entry: {error}") from error
    tail = lines[-1]  # what follows the last newline: empty, unless the last write was torn
    if tail.strip():
        try:
            entries.append(json.loads(tail))
        except json.JSONDecodeError:
            log.warning("%s: ignoring a torn last line (%d bytes)", path, len(tail))
            if repair:
                with path.open("r+b") as file:
                    file.truncate(len(data) - len(tail))
        else:
            if repair:  # complete but unterminated: terminate it before appending
                with path.open("ab") as file:
                    file.write(b"\n")
    return entries


__all__ = ["CassetteBackend", "CassetteMode", "request_key", "request_summary"]
