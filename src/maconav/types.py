"""The shared vocabulary: pydantic models that cross a boundary between roles.

Every message the Master passes between the robot and the agents is one of
these models, so traces are serialisable and agents are swappable.

Frames and units: poses live in the robot's own odometry frame (origin at the
start, ``theta`` counter-clockwise from +x, radians); distances are metres.
Egocentric offsets are ``(forward, left)`` in metres from the camera.

>>> Pose(x=0, y=0, theta=0).heading_index()
0
>>> Action.MOVE_FORWARD.value
'MoveForward'
"""

from __future__ import annotations

import math
from enum import Enum
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from maconav.vocabulary import NOUNS, RELATION_WORDS, STATE_WORDS


class Model(BaseModel):
    """Base for all maconav data: strict about unknown fields."""

    model_config = ConfigDict(extra="forbid")


class Action(str, Enum):
    """The paper's action space A = {MoveForward, TurnLeft 90°, TurnRight 90°, Stop}."""

    MOVE_FORWARD = "MoveForward"
    TURN_LEFT = "TurnLeft"
    TURN_RIGHT = "TurnRight"
    STOP = "Stop"


class Direction(str, Enum):
    """A quadrature direction relative to the robot's heading (paper i = 0..3)."""

    FRONT = "front"
    RIGHT = "right"
    BACK = "back"
    LEFT = "left"

    # the paper's i; it shadows str.index on purpose (a Direction is a str for JSON)
    @property
    def index(self) -> int:  # type: ignore[override]
        return _DIRECTION_ORDER.index(self)

    @property
    def yaw_offset(self) -> float:
        """Angle of this direction relative to the heading: θ − i·π/2."""
        return -self.index * math.pi / 2


_DIRECTION_ORDER = [Direction.FRONT, Direction.RIGHT, Direction.BACK, Direction.LEFT]


class Pose(Model):
    """p_t = (x, y, θ) in the odometry frame."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    x: float
    y: float
    theta: float = Field(description="heading in radians, counter-clockwise from +x")

    def heading_index(self) -> int:
        """The heading snapped to a quadrant: 0 = +x, 1 = +y, 2 = −x, 3 = −y."""
        return round(self.theta / (math.pi / 2)) % 4


# --------------------------------------------------------------------------- perception


class Detection(Model):
    """One thing seen in one view, in the camera's egocentric frame."""

    label: str = Field(description="category: ball, box, key, door, wall, chair, …")
    color: str | None = None
    state: str | None = Field(default=None, description="e.g. open / closed / locked for doors")
    forward: float = Field(description="metres ahead of the camera")
    left: float = Field(description="metres to the camera's left")

    def phrase(self) -> str:
        words = [w for w in (self.state if self.label == "door" else None, self.color) if w]
        return " ".join([*words, self.label])


class View(Model):
    """What one camera direction captured: detections, seen floor, optionally pixels."""

    direction: Direction
    yaw: float = Field(description="absolute camera heading in the odometry frame, radians")
    detections: list[Detection] = Field(default_factory=list)
    free: list[tuple[float, float]] = Field(
        default_factory=list, description="(forward, left) floor points seen as walkable"
    )
    rgb_png: bytes | None = Field(default=None, description="PNG image, when requested")


class Views(Model):
    """The views captured at one pose: the four cardinal ones (front, right, back, left),
    or the front view alone (``Robot.observe_front``)."""

    pose: Pose
    views: list[View]
    turns_used: int = Field(default=0, description="in-place turns the capture cost the robot")

    def by_direction(self, direction: Direction) -> View:
        for view in self.views:
            if view.direction == direction:
                return view
        raise KeyError(f"no {direction.value} view captured")


class Landmark(Model):
    """A localised object in the odometry frame, as the observer describes it."""

    label: str
    color: str | None = None
    state: str | None = None
    x: float
    y: float
    bearing: float = Field(description="radians relative to the heading, counter-clockwise")
    distance: float = Field(description="metres from the robot")
    salience: float = Field(ge=0.0, le=1.0, description="relevance to the current subtask")

    def phrase(self) -> str:
        return " ".join(w for w in (self.color, self.label) if w)


class Cue(Model):
    """A visual cue on walkable floor (e.g. "glare"), in the odometry frame."""

    x: float
    y: float
    kind: str


class SceneDescription(Model):
    """D_t: the task-oriented description (paper eq. D_t = F_Obs(P_t, s_current))."""

    pose: Pose
    summary: str = Field(description="M_t: a short global context phrase")
    landmarks: list[Landmark] = Field(
        default_factory=list, description="most salient first (semantic salience filtering)"
    )
    obstacles: list[tuple[float, float]] = Field(
        default_factory=list, description="odometry-frame points seen as not walkable"
    )
    free_space: list[tuple[float, float]] = Field(
        default_factory=list, description="odometry-frame points seen as walkable"
    )
    passable: list[tuple[float, float]] = Field(
        default_factory=list,
        description="odometry-frame points that block sight but can be passed (closed doors)",
    )
    cues: list[Cue] = Field(default_factory=list, description="visual cues on the floor")
    traversable: dict[Direction, bool] = Field(
        default_factory=dict, description="can the robot move one step in this direction"
    )
    target: Landmark | None = Field(default=None, description="the subtask's target, if seen")
    relations: list[str] = Field(default_factory=list)

    def to_text(self) -> str:
        """A compact rendering for prompts and traces."""
        ways = ", ".join(d.value for d, ok in self.traversable.items() if ok) or "none"
        parts = [self.summary, f"open directions: {ways}"]
        if self.target is not None:
            parts.append(
                f"target {self.target.phrase()} at {self.target.distance:.1f} m, "
                f"bearing {math.degrees(self.target.bearing):.0f}°"
            )
        parts.extend(self.relations[:3])
        return "; ".join(parts)


# --------------------------------------------------------------------------- planning


class AnchorSpec(Model):
    """The object a relation is anchored on: ``the [colour] <category>``."""

    label: str
    color: str | None = None

    def phrase(self) -> str:
        return " ".join(w for w in ("the", self.color, self.label) if w)


#: Places an instruction may route through (the target is no object).
PLACE_KINDS = ("room", "region", "doorway", "door", "glass door")


class LandmarkSpec(Model):
    """What a subtask's landmark must look like (parsed from the instruction).

    An object is named by category and attributes, optionally a spatial relation to
    the walls, windows, doors or other objects (``relation`` + ``anchors``) and a room;
    a place (``place`` set) is a room, a region or a doorway, named by ``room``.
    """

    label: str | None = Field(default=None, description="category, None = any object")
    color: str | None = None
    location: str | None = Field(
        default=None, description="left/right/front/behind relative to the start pose"
    )
    definite: bool = Field(default=True, description="'the X' (one object) vs 'a X' (any)")
    words: list[str] = Field(default_factory=list, description="other descriptive words")
    state: str | None = Field(default=None, description="on / off / open / closed / …")
    relation: str | None = Field(
        default=None, description="by_window, against_wall, in_corner, by_door, by_doorway, "
                                  "next_to, opposite or between")
    anchors: list[AnchorSpec] = Field(
        default_factory=list, description="next_to, opposite: one anchor; between: two")
    room: str | None = Field(default=None, description="the room it is in, or the place's name")
    place: str | None = Field(
        default=None, description="a place, not an object: room, region, doorway, door or "
                                  "glass door")

    def matches(self, label: str, color: str | None, state: str | None = None) -> bool:
        """Category, colour and state fit (a state not reported does not disqualify)."""
        if self.place is not None:
            return self.place in ("door", "glass door") and label == "door"
        if self.label is not None and self.label != "object" and label != self.label:
            return False
        if self.state is not None and state is not None and state != self.state:
            return False
        return self.color is None or color == self.color

    def located(self, x: float, y: float) -> bool:
        """Does (x, y) satisfy the location? BabyAI locations are relative to the start
        pose, which is the odometry origin facing +x."""
        return {
            None: True, "front": x > 0, "behind": x < 0, "left": y > 0, "right": y < 0,
        }[self.location]

    def accepts(self, label: str, color: str | None, x: float, y: float,
                state: str | None = None) -> bool:
        """Type, colour, state and location all fit (relations are checked apart, they
        need the surroundings: :mod:`maconav.agents.relations`)."""
        return self.matches(label, color, state) and self.located(x, y)

    def phrase(self) -> str:
        """``"red ball"``; indoor specs add state, relation and room, e.g.
        ``"switched-off printer against the wall in the print room"``."""
        if self.place is not None:
            if self.place in ("room", "region"):
                return self.room or self.place
            return f"{self.place} into the {self.room}" if self.room else self.place
        words = [STATE_WORDS.get(self.state) if self.state else None, self.color,
                 self.label or "object"]
        text = " ".join(w for w in words if w)
        if self.relation == "in_corner" and self.room is not None:
            return f"{text} in the corner of the {self.room}"
        if self.relation in RELATION_WORDS:
            text += " " + RELATION_WORDS[self.relation][0]
        elif self.relation == "next_to" and self.anchors:
            text += " next to " + self.anchors[0].phrase()
        elif self.relation == "opposite" and self.anchors:
            text += " opposite " + self.anchors[0].phrase()
        elif self.relation == "between" and len(self.anchors) == 2:
            a, b = self.anchors
            two = a == b and a.color is None and a.label in NOUNS
            text += f" between the two {NOUNS[a.label].plural}" if two else \
                f" between {a.phrase()} and {b.phrase()}"
        if self.room is not None:
            text += f" in the {self.room}"
        return text


class Subtask(Model):
    """s_i: one landmark-centred step of the plan."""

    index: int
    text: str = Field(description="the clause of the instruction this came from")
    verb: str = Field(default="go to", description="go to / pass through / find / enter")
    landmark: LandmarkSpec
    group: int = Field(
        description="subtasks sharing a group may be done in any order; groups go in order"
    )


class Plan(Model):
    """S = {s_1..s_k}: the ordered decomposition of the instruction."""

    instruction: str
    subtasks: list[Subtask]

    def groups(self) -> list[list[Subtask]]:
        out: dict[int, list[Subtask]] = {}
        for subtask in self.subtasks:
            out.setdefault(subtask.group, []).append(subtask)
        return [out[g] for g in sorted(out)]


class Verification(Model):
    """φ_t = V(s_i, O_t, H_t) with the evidence it rests on."""

    progress: float = Field(ge=0.0, le=1.0)
    done: bool
    evidence: str


# --------------------------------------------------------------------------- acting


class OutcomeStatus(str, Enum):
    MOVED = "moved"
    TURNED = "turned"
    BLOCKED = "blocked"
    STOPPED = "stopped"
    EPISODE_OVER = "episode_over"


class ActionProposal(Model):
    """What the executor wants to do next, and what it expects to happen."""

    action: Action
    target_vertex: int | None = Field(default=None, description="map vertex aimed at")
    expected: OutcomeStatus
    reason: str
    risk_accepted: bool = Field(
        default=False, description="the plan crosses a suspect edge: no other route exists")


class ActionOutcome(Model):
    """What the robot reports after executing one action."""

    action: Action
    status: OutcomeStatus
    pose: Pose


class ReflectionEvent(Model):
    """A local-reflection check, retrieval, veto, alternative or outcome comparison."""

    t: int
    kind: str = Field(
        description="retrieval / pre_check / veto / alternative / post_check / rollback")
    flagged: bool
    detail: str
    action: Action | None = None
    features: str | None = Field(default=None, description="F_t, the situation checked")
    experience_id: str | None = Field(default=None, description="top-1 retrieved experience")
    similarity: float | None = None
    cause: str | None = Field(default=None, description="the retrieved experience's cause")
    at: tuple[float, float] | None = Field(default=None, description="the cell checked")


class RiskAlert(Model):
    """The stored failure most similar to the present; ``cleared`` when Sim > τ_risk."""

    experience_id: str
    similarity: float
    cleared: bool
    probability: float = Field(default=1.0, ge=0, le=1,
                               description="share of similar experiences that were failures")
    cause: str
    advice: str


class RiskPrice(Model):
    """Memory says the cell at (x, y) resembles past failures: the executor should price
    it with ``probability`` (a cost, not a ban)."""

    x: float
    y: float
    probability: float = Field(ge=0, le=1)


class Assessment(Model):
    """What local reflection concluded about a situation or a proposal.

    ``events`` go into the step's record in order; ``prices`` are passed to the
    executor's ``note_risk``; ``veto`` asks the executor for an alternative."""

    events: list[ReflectionEvent] = Field(default_factory=list)
    prices: list[RiskPrice] = Field(default_factory=list)
    veto: bool = False


class MapStats(Model):
    """A compact summary of M_t kept in every history entry."""

    vertices: int
    edges: int
    blocked_edges: int
    frontiers: int
    landmarks: int


class StepRecord(Model):
    """One entry of H = {(t, s_t, a_t, O_t, M_t)} (paper, Memory Agent)."""

    t: int
    pose: Pose = Field(description="s_t: the pose before the action")
    subtask: int | None = Field(description="index of the focused subtask")
    action: Action
    reason: str
    outcome: ActionOutcome
    observation: SceneDescription = Field(description="O_t")
    map: MapStats = Field(description="M_t, summarised")
    reflections: list[ReflectionEvent] = Field(default_factory=list)


class Experience(Model):
    """e_k = ⟨ID, F, T, I⟩ with I = (F_err, a_err, cause, a_corr)."""

    id: str
    features: str = Field(description="F: scene semantics as text (instruction, landmarks)")
    trajectory: list[tuple[float, float, str]] = Field(
        default_factory=list, description="T: (x, y, action) context"
    )
    f_err: str
    a_err: str
    cause: str
    a_corr: str


CallStatus = Literal["ok", "reask", "fallback", "error", "cached", "guarded"]
#: Why a record did not end in an accepted answer: the transport gave up, the reply was
#: unusable (invalid, refused, cut off, impossible), the answer was not grounded in what
#: the agent can see, the budget was spent, the role's server is down for the run, or
#: the role is benched after too many unusable answers in a row (the progress guard).
CallFailure = Literal["transport", "reply", "grounding", "budget", "offline", "benched"]


class CallRecord(Model):
    """One attempt at one model call (a re-ask is a second record with ``attempt`` 2)."""

    role: str
    model: str = ""
    step: int = 0
    attempt: int = 1
    status: CallStatus = "ok"
    prompt_tokens: int = 0
    completion_tokens: int = 0
    latency_s: float = 0.0
    cost_usd: float = 0.0
    transport_attempts: int = Field(default=1, ge=0,
                                    description="HTTP attempts (transport retries + 1)")
    error: str | None = Field(default=None, description="why it was re-asked or fell back")
    failure: CallFailure | None = Field(default=None,
                                        description="the kind of problem behind ``error``")
    note: str | None = Field(default=None, description="what a check noticed about an "
                             "accepted answer, e.g. where a plan differs from the rule parse")

    @property
    def is_call(self) -> bool:
        """Did this record reach a model (cached results and fall-backs did not)?"""
        return self.status in ("ok", "reask", "error")


class Usage(Model):
    """LLM cost accounting: totals over calls (zero for rule-based agents).

    ``calls`` counts requests that reached a model; ``fallbacks`` are calls answered by
    the rule-based agent instead, ``cached`` calls a schedule skipped. ``rejected``
    counts valid answers that the grounding checks refused (each is re-asked or falls
    back), ``guarded`` the subtasks the progress guard handed to the rule-based agent,
    ``offline`` the fall-backs answered because the role's server was down for the run.
    """

    calls: int = 0
    prompt_tokens: int = 0
    completion_tokens: int = 0
    latency_s: float = 0.0
    cost_usd: float = 0.0
    reasks: int = 0
    fallbacks: int = 0
    cached: int = 0
    rejected: int = 0
    guarded: int = 0
    offline: int = 0

    def __add__(self, other: Usage) -> Usage:
        return Usage(**{k: getattr(self, k) + getattr(other, k) for k in Usage.model_fields})


# --------------------------------------------------------------------------- the loop


class Phase(str, Enum):
    """The phases of the Master's state machine (paper §3.2.1)."""

    PLANNING = "PLANNING"
    PERCEPTION = "PERCEPTION"
    ACTION = "ACTION"
    REFLECTION = "REFLECTION"
    EVALUATION = "EVALUATION"
    DONE = "DONE"
    FAILED = "FAILED"


class TraceEvent(Model):
    """One phase transition of the Master's state machine (or a baseline's loop)."""

    t: int
    phase: Phase
    next_phase: Phase
    agent: str
    summary: str


class EpisodeRecord(Model):
    """What the agents side knows about an episode: no ground truth in here."""

    instruction: str
    plan: Plan | None
    steps: list[StepRecord]
    trace: list[TraceEvent]
    final_phase: str
    reason: str = Field(description="why the episode ended")
    subtasks_done: list[int]
    view_turns: int = Field(default=0, description="in-place turns the captures cost")
    panoramas: int = Field(default=0, description="four-view captures (view policy)")
    front_views: int = Field(default=0, description="front-only captures (view policy)")
    usage: Usage = Field(default_factory=Usage)
    calls: list[CallRecord] = Field(default_factory=list, description="LLM calls, in order")
    wall_env_s: float = 0.0
    wall_agents_s: float = 0.0
    wall_llm_s: float = 0.0
    extra: dict[str, Any] = Field(default_factory=dict)

    @property
    def num_actions(self) -> int:
        return len(self.steps)
