"""The data that crosses the LLM boundary: messages, requests, replies, usage.

A request names the pydantic model the reply must parse into; every backend
returns a :class:`ChatReply` whose ``parsed`` is an instance of it (or
``None`` for a free-text request).

>>> from pydantic import BaseModel
>>> class Answer(BaseModel):
...     ok: bool
>>> request = ChatRequest(messages=[Message.user("Is it?")], output=Answer, role="planner")
>>> request.messages[0].text()
'Is it?'
"""

from __future__ import annotations

import hashlib
from typing import Any, Generic, Literal, TypeVar

from pydantic import BaseModel, ConfigDict, Field

T = TypeVar("T", bound=BaseModel)

#: The agent roles that may call a model; each can have its own backend.
Role = Literal["observer", "planner", "executor", "local_reflector", "global_reflector"]
ROLES: tuple[str, ...] = ("observer", "planner", "executor", "local_reflector",
                          "global_reflector")


class TextPart(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    type: Literal["text"] = "text"
    text: str


class ImagePart(BaseModel):
    """Raw image bytes; encoded as a data URI only on the wire."""

    model_config = ConfigDict(extra="forbid", frozen=True, ser_json_bytes="base64",
                              val_json_bytes="base64")

    type: Literal["image"] = "image"
    data: bytes
    media_type: Literal["image/jpeg", "image/png"] = "image/png"

    @property
    def sha256(self) -> str:
        """Content hash: what cassettes key on instead of the pixels."""
        return hashlib.sha256(self.data).hexdigest()


Part = TextPart | ImagePart


class Message(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    role: Literal["system", "user", "assistant"]
    content: list[TextPart | ImagePart]

    @classmethod
    def system(cls, text: str) -> Message:
        return cls(role="system", content=[TextPart(text=text)])

    @classmethod
    def user(cls, text: str, images: list[ImagePart] | None = None) -> Message:
        return cls(role="user", content=[TextPart(text=text), *(images or [])])

    @classmethod
    def assistant(cls, text: str) -> Message:
        return cls(role="assistant", content=[TextPart(text=text)])

    def text(self) -> str:
        return "\n".join(p.text for p in self.content if isinstance(p, TextPart))

    def images(self) -> list[ImagePart]:
        return [p for p in self.content if isinstance(p, ImagePart)]


class Decoding(BaseModel):
    """Sampling parameters; part of a request's cache key."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    temperature: float = Field(default=0.0, ge=0)
    max_tokens: int = Field(default=512, gt=0)
    top_p: float | None = Field(default=None, gt=0, le=1)
    seed: int | None = 0


class ChatRequest(BaseModel, Generic[T]):
    """One call: messages, the reply's pydantic model, decoding, and who is asking."""

    model_config = ConfigDict(extra="forbid", arbitrary_types_allowed=True)

    messages: list[Message]
    output: type[T] | None = Field(default=None, description="model the reply must parse into")
    decoding: Decoding = Field(default_factory=Decoding)
    role: str = Field(default="planner", description="agent role, for cost accounting")


class LLMUsage(BaseModel):
    model_config = ConfigDict(extra="forbid")

    prompt_tokens: int = 0
    completion_tokens: int = 0
    total_tokens: int = 0
    details: dict[str, int] = Field(default_factory=dict)

    def __add__(self, other: LLMUsage) -> LLMUsage:
        details = dict(self.details)
        for key, value in other.details.items():
            details[key] = details.get(key, 0) + value
        return LLMUsage(prompt_tokens=self.prompt_tokens + other.prompt_tokens,
                        completion_tokens=self.completion_tokens + other.completion_tokens,
                        total_tokens=self.total_tokens + other.total_tokens, details=details)


class ChatReply(BaseModel, Generic[T]):
    """A validated reply: the parsed object, the raw text, usage, latency, model."""

    model_config = ConfigDict(extra="forbid")

    parsed: T | None
    text: str
    usage: LLMUsage = Field(default_factory=LLMUsage)
    latency_s: float = 0.0
    model: str = ""
    finish_reason: str | None = None
    attempts: int = Field(default=1, ge=1, description="HTTP attempts, transport retries included")
    raw: dict[str, Any] | None = Field(default=None, description="the server's JSON, if any")
