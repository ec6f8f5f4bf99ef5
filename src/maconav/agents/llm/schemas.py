"""Building blocks of answer models: closed choices as enums, short text, no extras.

Answers are built per call where the valid values depend on the call (the
offered vertex ids, the numbered detections, the words of the instruction), so
that a model decoding under a JSON grammar can only produce possible values.

>>> from pydantic import create_model
>>> Pick = create_model("Pick", __base__=Answer, vertex=(one_of([4, 9]), ...))
>>> Pick.model_json_schema()["properties"]["vertex"]["enum"]
[4, 9]
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field

#: Free text kept short: it is read by people and traces, not by the code.
Short = Annotated[str, Field(max_length=80)]

#: Stands in for an empty choice inside a list that may hold no items (``max_length=0``),
#: so every schema stays satisfiable for a grammar compiler.
NOTHING = -1


class Answer(BaseModel):
    """Base of every answer model: unknown fields are an invalid reply."""

    model_config = ConfigDict(extra="forbid")


def one_of(values: Sequence[Any]) -> Any:
    """``Literal[values...]`` (a JSON-schema ``enum``); ``Literal[-1]`` when empty."""
    return Literal[tuple(values) or (NOTHING,)]
