"""When a role is asked: every time (``paper``) or only when the answer can matter.

``paper`` calls the observer, the executor and the verifier at every step, as
the paper does. ``economy`` skips a call whose inputs have not changed or
whose answer cannot change the decision, and records the skip in the ledger as
status ``cached`` (not a call):

- observer: the request (prompt text and image hashes, see :func:`fingerprint`)
  equals the previous one, so the previous answer is reused. The prompt lists
  detections in the odometry frame and images by absolute heading, so turning
  in place, a blocked move or a step that reveals nothing new repeat it;
- verifier: the consistent-evidence rule says "not done", and the LLM's
  ``done`` only counts when the rule agrees, so no answer could complete the
  subtask;
- executor: the robot is on its way to a vertex the model chose for the same
  subtask, that vertex is still reachable and offered, and no new target
  vertex has appeared; or only one option exists.

>>> from maconav.llm.types import Message
>>> fingerprint([Message.user("a")]) == fingerprint([Message.user("a")])
True
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from enum import Enum

from maconav.llm.types import ImagePart, Message


class Schedule(str, Enum):
    PAPER = "paper"
    ECONOMY = "economy"


def fingerprint(messages: Sequence[Message]) -> str:
    """A hash of what a model would see: roles, texts and image content hashes."""
    digest = hashlib.sha256()
    for message in messages:
        digest.update(message.role.encode())
        for part in message.content:
            data = part.sha256 if isinstance(part, ImagePart) else part.text
            digest.update(b"\0" + data.encode())
    return digest.hexdigest()
