"""Local and global reflection, rule-based.

Local reflection R_local(a_t, O_t, M_t, s_current), before an action:
- it flags a MoveForward into a direction the description reports as blocked;
- it flags a MoveForward whose situation F_t resembles a stored failure,
  Sim(Ψ(F_t), Ψ(F_err)) > τ_risk; the memory agent supplies the RiskAlert.

After the action, it flags an outcome that differs from the expectation, for
example no motion when motion was expected.

Global reflection reviews H at the end of an episode:
- it cuts H into segments at subtask switches, at stagnation and at action
  oscillation;
- it attributes root causes to the failed or inefficient segments;
- it emits experiences e_k = ⟨ID, F, T, I = (F_err, a_err, cause, a_corr)⟩.

>>> from maconav.types import Action, ActionProposal, OutcomeStatus, ActionOutcome, Pose
>>> p = ActionProposal(action=Action.MOVE_FORWARD, expected=OutcomeStatus.MOVED, reason="")
>>> o = ActionOutcome(action=Action.MOVE_FORWARD, status=OutcomeStatus.BLOCKED,
...                   pose=Pose(x=0, y=0, theta=0))
>>> RuleBasedLocalReflector().post_check(p, o, t=0).flagged
True
>>> RuleBasedLocalReflector().pre_check(p, SceneDescription(pose=o.pose, summary=""), None,
...                                     risk=lambda features: None, t=0).veto
False
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Sequence

from pydantic import Field

from maconav.agents.protocols import RiskSource
from maconav.types import (
    Action,
    ActionOutcome,
    ActionProposal,
    Assessment,
    Direction,
    Experience,
    Model,
    OutcomeStatus,
    Pose,
    ReflectionEvent,
    RiskAlert,
    RiskPrice,
    SceneDescription,
    StepRecord,
    Subtask,
)

#: The causes global reflection can attribute; MRA compares them with hazard ground truth.
TRANSPARENT = "transparent obstacle"
UNSEEN = "unseen obstacle"
DEAD_END = "dead end"
OSCILLATION = "oscillation"
#: A success pattern: a move through a cued cell that worked (the counter-evidence).
SAFE = "safe passage"


def situation(proposal: ActionProposal, description: SceneDescription,
              step: float = 1.0) -> str | None:
    """F_t for a proposed MoveForward: the features of the cell ahead (``cell_features``).

    Turns cannot collide, so they have no risk features (None).
    """
    if proposal.action is not Action.MOVE_FORWARD:
        return None
    return cell_features(ahead_of(description.pose, step), description, step)


def ahead_of(pose: Pose, step: float = 1.0) -> tuple[float, float]:
    """The point one step ahead of ``pose``: the cell a MoveForward would enter."""
    return pose.x + step * math.cos(pose.theta), pose.y + step * math.sin(pose.theta)


def cell_features(cell: tuple[float, float], description: SceneDescription,
                  step: float = 1.0) -> str:
    """A cell in a few words, e.g. "glare ahead, doorway" or "floor ahead".

    The text is kept short so that one cue word moves the embedding. A doorway
    is a cell with obstacles on both sides along one axis.
    """
    def key(x: float, y: float) -> tuple[float, float]:
        return round(x, 6) + 0.0, round(y, 6) + 0.0

    at = key(*cell)
    obstacles = {key(x, y) for x, y in description.obstacles}
    x, y = at
    doorway = ({key(x + step, y), key(x - step, y)} <= obstacles
               or {key(x, y + step), key(x, y - step)} <= obstacles)
    cues = sorted({c.kind for c in description.cues if math.dist((c.x, c.y), at) < step / 2})
    if cues:
        what = " and ".join(cues)
    elif at in {key(*p) for p in description.free_space}:
        what = "floor"
    elif at in {key(*p) for p in description.passable}:
        what = "closed door"
    else:
        what = "unknown"
    return f"{what} ahead" + (", doorway" if doorway else "")


class RuleBasedLocalReflector:
    """Consistency checks between the proposal, the description, memory and the outcome.

    It also owns proactive risk: each floor cue in view is matched against stored
    failures whenever its features change (a far "glare ahead" becomes "glare ahead,
    doorway" up close), and a proposed MoveForward's situation F_t is matched before it
    executes. ``step`` is δ, the lattice step in metres.
    """

    def __init__(self, step: float = 1.0) -> None:
        self.step = step
        self._assessed: set[tuple[tuple[int, int], str]] = set()

    def reset(self) -> None:
        self._assessed = set()

    def assess(self, description: SceneDescription, risk: RiskSource, t: int) -> Assessment:
        """Price every cued cell whose features resemble stored failures (a cost for the
        executor, not a ban); each situation is matched once per episode."""
        found = Assessment()
        for cue in description.cues:
            cell = (round(cue.x / self.step), round(cue.y / self.step))
            features = cell_features((cue.x, cue.y), description, self.step)
            if (cell, features) in self._assessed:
                continue
            self._assessed.add((cell, features))
            alert = _retrieval(risk, features, t, None, (cue.x, cue.y), found)
            if alert is not None:
                found.prices.append(RiskPrice(x=cue.x, y=cue.y, probability=alert.probability))
        return found

    def pre_check(
        self,
        proposal: ActionProposal,
        description: SceneDescription,
        subtask: Subtask,
        risk: RiskSource,
        t: int,
    ) -> Assessment:
        """Veto a MoveForward into a direction reported blocked, or one whose situation
        resembles a stored failure (unless the executor accepted that risk); a memory veto
        also prices the cell ahead."""
        found = Assessment()
        features = None if proposal.risk_accepted else \
            situation(proposal, description, self.step)
        alert = None if features is None else \
            _retrieval(risk, features, t, proposal.action, None, found)
        if (proposal.action is Action.MOVE_FORWARD and proposal.expected is OutcomeStatus.MOVED
                and not description.traversable.get(Direction.FRONT, True)):
            check = ReflectionEvent(t=t, kind="pre_check", flagged=True, action=proposal.action,
                                    detail="MoveForward into a direction reported as blocked")
        elif alert is not None:
            check = ReflectionEvent(t=t, kind="pre_check", flagged=True, action=proposal.action,
                                    detail=f"risk {alert.similarity:.2f} "
                                           f"({alert.experience_id}): {alert.advice}",
                                    experience_id=alert.experience_id,
                                    similarity=alert.similarity)
            x, y = ahead_of(description.pose, self.step)
            found.prices.append(RiskPrice(x=x, y=y, probability=alert.probability))
        else:
            check = ReflectionEvent(t=t, kind="pre_check", flagged=False,
                                    action=proposal.action,
                                    detail="consistent with the description")
        found.events.append(check)
        if check.flagged:
            found.veto = True
            found.events.append(ReflectionEvent(t=t, kind="veto", flagged=True,
                                                action=proposal.action, detail=check.detail))
        return found

    def post_check(self, proposal: ActionProposal, outcome: ActionOutcome,
                   t: int) -> ReflectionEvent:
        flagged = outcome.status is not proposal.expected
        detail = (f"expected {proposal.expected.value}, got {outcome.status.value}"
                  if flagged else f"{outcome.status.value} as expected")
        return ReflectionEvent(t=t, kind="post_check", flagged=flagged, action=proposal.action,
                               detail=detail)


def _retrieval(risk: RiskSource, features: str, t: int, action: Action | None,
               at: tuple[float, float] | None, found: Assessment) -> RiskAlert | None:
    """A risk query; a retrieval that clears τ_risk is logged in ``found`` and returned."""
    alert = risk(features)
    if alert is None or not alert.cleared:
        return None
    found.events.append(ReflectionEvent(
        t=t, kind="retrieval", flagged=True, action=action, features=features, at=at,
        experience_id=alert.experience_id, similarity=alert.similarity, cause=alert.cause,
        detail=f"{features!r} ~ {alert.experience_id} ({alert.similarity:.2f}): "
               f"{alert.advice}"))
    return alert


class Segment(Model):
    """A piece of H between cut points, with why it was cut and how it went."""

    start: int
    end: int = Field(description="exclusive")
    subtask: int | None
    cut: str = Field(description="subtask / stagnation / oscillation / end")
    collisions: list[int] = Field(default_factory=list, description="steps with a blocked move")


class RuleBasedGlobalReflector:
    """Post-mortem over H: segmentation, root causes, experience tuples."""

    def __init__(self, stagnation: int = 12, oscillation: int = 6) -> None:
        self.stagnation = stagnation
        self.oscillation = oscillation

    def segment(self, history: Sequence[StepRecord]) -> list[Segment]:
        """Cut H at subtask switches, at ``stagnation`` steps without a new cell, and at
        ``oscillation`` consecutive steps that alternate between two poses."""
        segments: list[Segment] = []
        start, seen, last_new = 0, set(), 0
        for t, step in enumerate(history):
            cell = (round(step.outcome.pose.x), round(step.outcome.pose.y))
            if cell not in seen:
                seen.add(cell)
                last_new = t
            cut = None
            if t + 1 < len(history) and history[t + 1].subtask != step.subtask:
                cut = "subtask"
            elif t - max(last_new, start) >= self.stagnation:
                cut, last_new = "stagnation", t
            elif self._oscillating(history[start:t + 1]):
                cut = "oscillation"
            if cut is not None or t + 1 == len(history):
                segments.append(Segment(
                    start=start, end=t + 1, subtask=history[start].subtask, cut=cut or "end",
                    collisions=[s.t for s in history[start:t + 1]
                                if s.action is Action.MOVE_FORWARD
                                and s.outcome.status is OutcomeStatus.BLOCKED
                                and not s.reason.startswith("facing")]))
                start = t + 1
        return segments

    def _oscillating(self, steps: Sequence[StepRecord]) -> bool:
        if len(steps) < self.oscillation:
            return False
        poses = [(round(s.outcome.pose.x), round(s.outcome.pose.y), s.outcome.pose.heading_index())
                 for s in steps[-self.oscillation:]]
        return len(set(poses)) == 2 and all(a != b for a, b in zip(poses, poses[1:],
                                                                   strict=False))

    def review(self, history: Sequence[StepRecord], instruction: str,
               outcome: str) -> list[Experience]:
        experiences: dict[str, Experience] = {}
        for segment in self.segment(history):
            for t in segment.collisions:
                exp = self._collision(history, t, instruction)
                if exp is not None:
                    experiences.setdefault(exp.id, exp)
            for t in range(segment.start, segment.end):
                exp = self._passage(history, t, instruction)
                if exp is not None:
                    experiences.setdefault(exp.id, exp)
            if segment.cut in ("stagnation", "oscillation"):
                exp = self._stuck(history, segment, instruction)
                experiences.setdefault(exp.id, exp)
        return list(experiences.values())

    def _collision(self, history: Sequence[StepRecord], t: int,
                   instruction: str) -> Experience | None:
        step = history[t]
        features = situation(ActionProposal(action=Action.MOVE_FORWARD,
                                            expected=OutcomeStatus.MOVED, reason=""),
                             step.observation)
        # Only a visual cue makes a collision worth remembering: "floor ahead" alone would
        # match every forward move and veto them all.
        if features is None or features.split(" ahead")[0] in ("floor", "closed door"):
            return None
        if features.startswith("unknown"):
            cause = f"{UNSEEN}: the cell ahead was not known to be free"
            fix = "turn to look before moving into unknown space"
        else:
            cause = f"{TRANSPARENT}: the {features.split(' ahead')[0]} ahead looked walkable " \
                    "but blocked the robot"
            fix = "treat the cell as blocked and route through another doorway"
        return _experience(features, "MoveForward", cause, fix, history, t, instruction)

    def _passage(self, history: Sequence[StepRecord], t: int,
                 instruction: str) -> Experience | None:
        """A success pattern: MoveForward into a cued cell that did move. Stored next to
        the failures, it lets memory weigh how often such a cue really means trouble."""
        step = history[t]
        if step.action is not Action.MOVE_FORWARD or step.outcome.status is not \
                OutcomeStatus.MOVED:
            return None
        features = situation(ActionProposal(action=Action.MOVE_FORWARD,
                                            expected=OutcomeStatus.MOVED, reason=""),
                             step.observation)
        if features is None or features.split(" ahead")[0] in ("floor", "closed door",
                                                               "unknown"):
            return None
        return _experience(features, "none", f"{SAFE}: the {features.split(' ahead')[0]} "
                           "ahead was walkable", "MoveForward", history, t, instruction)

    def _stuck(self, history: Sequence[StepRecord], segment: Segment,
               instruction: str) -> Experience:
        step = history[segment.end - 1]
        cause = DEAD_END if segment.cut == "stagnation" else OSCILLATION
        blocked = sum(not ok for ok in step.observation.traversable.values())
        features = f"exploring, {blocked} of 4 sides blocked"
        fix = ("leave the area and explore the nearest doorway" if cause == DEAD_END
               else "commit to one frontier instead of alternating")
        return _experience(features, step.action.value, f"{cause}: no new ground covered",
                           fix, history, segment.end - 1, instruction)


def _experience(features: str, a_err: str, cause: str, a_corr: str,
                history: Sequence[StepRecord], t: int, instruction: str) -> Experience:
    """The ID names one encounter (the instruction and the cell where it happened), so
    one episode's two glass panes are two experiences; the bank then merges equal
    content across encounters and its support counts them (structured refinement)."""
    pose = history[t].pose
    where = f"{instruction}|{round(pose.x)},{round(pose.y)},{pose.heading_index()}"
    digest = hashlib.blake2b(f"{features}|{a_err}|{cause.split(':')[0]}|{where}".encode(),
                             digest_size=8).hexdigest()
    window = history[max(0, t - 5): t + 1]
    return Experience(
        id=f"exp-{digest}", features=features, f_err=features, a_err=a_err, cause=cause,
        a_corr=a_corr,
        trajectory=[(s.pose.x, s.pose.y, s.action.value) for s in window],
    )
