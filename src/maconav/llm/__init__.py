"""LLM backends: a protocol, an OpenAI-compatible client, record/replay, test fakes."""

from maconav.llm.backend import LLMBackend
from maconav.llm.types import ChatReply, ChatRequest, Decoding, ImagePart, LLMUsage, Message

__all__ = ["ChatReply", "ChatRequest", "Decoding", "ImagePart", "LLMBackend", "LLMUsage",
           "Message"]
