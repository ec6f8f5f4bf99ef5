"""LLM backends: a protocol, an OpenAI-compatible client, record/replay, test fakes.

The fakes, the network guard and the fault server live in :mod:`maconav.llm.testing`.
"""

from maconav.llm.backend import LLMBackend
from maconav.llm.cassette import CassetteBackend, CassetteMode
from maconav.llm.errors import (
    BudgetExceededError,
    CassetteMissError,
    EmptyReplyError,
    InvalidReplyError,
    LLMError,
    RefusalError,
    ReplyError,
    TransportError,
    TruncatedReplyError,
)
from maconav.llm.images import data_uri, encode_jpeg, encode_png
from maconav.llm.openai import OpenAICompatibleClient, RetryPolicy, StructuredMode
from maconav.llm.schema import schema_instructions, strict_schema
from maconav.llm.types import ChatReply, ChatRequest, Decoding, ImagePart, LLMUsage, Message

__all__ = ["BudgetExceededError", "CassetteBackend", "CassetteMissError", "CassetteMode",
           "ChatReply", "ChatRequest", "Decoding", "EmptyReplyError", "ImagePart",
           "InvalidReplyError", "LLMBackend", "LLMError", "LLMUsage", "Message",
           "OpenAICompatibleClient", "RefusalError", "ReplyError", "RetryPolicy",
           "StructuredMode", "TransportError", "TruncatedReplyError", "data_uri", "encode_jpeg",
           "encode_png", "schema_instructions", "strict_schema"]
