"""Navigation metrics, one definition each (DESIGN.md, "Metrics").

Episode level from one :class:`~maconav.tasks.judge.JudgeReport`, suite level from
a list of :class:`EpisodeMetrics`. Fractions are stored in [0, 1]; only
:func:`format_table` prints percentages, like the paper's tables.

>>> from maconav.tasks.judge import JudgeReport, KeyPoint
>>> r = JudgeReport(key_points=[KeyPoint(phrase="door", group=0, cells=[(2.0, 0.0)])],
...                 positions=[(0.0, 0.0), (1.0, 0.0), (1.0, 0.0)],
...                 actions=["MoveForward", "Stop"], stopped=True, completed_at=2,
...                 reached_at=[2], oracle_actions=2)
>>> m = episode_metrics(r)
>>> (m.NL, m.NE, m.success, m.oracle_success, m.spl)
(2, 1.0, True, True, 1.0)
>>> suite_metrics([m]).SR
1.0
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

from pydantic import Field, model_validator

from maconav.robots.timing import LIMO, TimingProfile
from maconav.tasks.judge import Cell, JudgeReport
from maconav.types import Model

_EPS = 1e-9


# --------------------------------------------------------------------------- episode level


def navigation_length(report: JudgeReport) -> int:
    """NL = T = len(a_1..a_T), Stop included (view captures are not actions)."""
    return len(report.actions)


def _distance(x: Cell, cells: Sequence[Cell]) -> float:
    """min over o in ``cells`` of ‖x − o‖ (Euclidean, metres)."""
    return min(math.dist(x, o) for o in cells)


def nearness_error(report: JudgeReport) -> float:
    """NE = min over cells o of the last group's key points of ‖x_T − o‖, metres.

    The last group is the one with the largest group id; its cells are the union of
    the cells of all its key points. Positions and cells are already in metres, so
    no ``cell_size`` factor is applied.
    """
    if not report.key_points:
        raise ValueError("NE is undefined for an episode without key points")
    last = max(k.group for k in report.key_points)
    cells = [o for k in report.key_points if k.group == last for o in k.cells]
    return _distance(report.positions[-1], cells)


def success(report: JudgeReport) -> bool:
    """S = the judge's verdict: mission completed and, when Stop is required, stopped."""
    return report.success


def oracle_success(report: JudgeReport, radius: float = 1.0) -> bool:
    """OS = 1 iff every group was approached within ``radius`` metres, in group order.

    Scan x_0..x_T keeping a current group; a key point of the current group is
    approached at time t when min over its cells of ‖x_t − o‖ <= r (+1e-9). Once
    every key point of the group has been approached (any order inside a group),
    the next group becomes current and is tested against the same x_t. No facing
    and no Stop needed.
    """
    groups = [[k for k in report.key_points if k.group == g]
              for g in sorted({k.group for k in report.key_points})]
    done, pending = 0, groups[0] if groups else []
    for x in report.positions:
        while done < len(groups):
            pending = [k for k in pending if _distance(x, k.cells) > radius + _EPS]
            if pending:
                break
            done += 1
            pending = groups[done] if done < len(groups) else []
    return done == len(groups)


def collisions(report: JudgeReport) -> int:
    """MoveForward actions after which the robot stood where it stood before."""
    return sum(a == "MoveForward" and report.positions[i] == report.positions[i + 1]
               for i, a in enumerate(report.actions))


def spl_term(report: JudgeReport) -> float | None:
    """SPL term = S · L*/max(L, L*), L = NL, L* = oracle actions; None without L*."""
    if report.oracle_actions is None:
        return None
    if not report.success:
        return 0.0
    oracle = report.oracle_actions
    return oracle / max(navigation_length(report), oracle)


class ViewCounts(Model):
    """What the view policy captured in one episode (``EpisodeRecord``)."""

    panoramas: int = Field(default=0, ge=0, description="four-view captures")
    front_views: int = Field(default=0, ge=0, description="front-only captures")


def view_turns(views: ViewCounts, profile: TimingProfile = LIMO) -> int:
    """Turns the captures cost on the profiled robot: panoramas · ``panorama_turns``
    (a front view costs none). On a synthetic rig this is what a Limo would turn."""
    return views.panoramas * profile.panorama_turns


def mission_seconds(actions: Sequence[str], views: ViewCounts, llm_latency_s: float = 0.0,
                    profile: TimingProfile = LIMO) -> float:
    """mission_s = motion + view turns + captures + LLM latency, seconds (``actions``
    are action names, as in ``JudgeReport.actions``):

    #MoveForward · move_s + #TurnLeft/Right · turn_s (Stop costs nothing)
    + panoramas · panorama_s (``panorama_turns`` turns, a settle after each turn but
    the last, 4 frames) + front views · capture_s + ``llm_latency_s`` (the sum of the
    episode's call records' latencies). Blocked MoveForwards cost a full move.
    """
    moves = sum(a == "MoveForward" for a in actions)
    turns = sum(a in ("TurnLeft", "TurnRight") for a in actions)
    return (moves * profile.move_s + turns * profile.turn_s
            + views.panoramas * profile.panorama_s() + views.front_views * profile.capture_s
            + llm_latency_s)


# --------------------------------------------------------------------------- records


class ReflectionCounts(Model):
    """Per-episode reflection tallies, filled by the reflection modules."""

    flagged_steps: int = Field(default=0, ge=0)
    real_flags: int = Field(default=0, ge=0)
    triggered_subtasks: int = Field(default=0, ge=0)
    triggered_subtasks_completed: int = Field(default=0, ge=0)
    retrievals: int = Field(default=0, ge=0)
    relevant_retrievals: int = Field(default=0, ge=0)
    cleared_retrievals: int = Field(default=0, ge=0, description="Sim > τ_risk")

    @model_validator(mode="after")
    def _parts_within_wholes(self) -> ReflectionCounts:
        for part, whole in [("real_flags", "flagged_steps"),
                            ("triggered_subtasks_completed", "triggered_subtasks"),
                            ("relevant_retrievals", "retrievals"),
                            ("cleared_retrievals", "retrievals")]:
            if getattr(self, part) > getattr(self, whole):
                raise ValueError(f"{part} exceeds {whole}")
        return self


class EpisodeMetrics(Model):
    """The metrics of one episode (see the episode-level functions for formulas)."""

    NL: int = Field(ge=0)
    NE: float = Field(ge=0)
    success: bool
    oracle_success: bool
    spl: float | None = Field(ge=0, le=1)
    key_points: int = Field(ge=0)
    key_points_reached: int = Field(ge=0)
    collisions: int = Field(default=0, ge=0, description="MoveForward actions that did not move")
    reflection: ReflectionCounts | None = Field(
        default=None, description="None when the run did not measure reflection")
    llm_calls: int = Field(default=0, ge=0)
    prompt_tokens: int = Field(default=0, ge=0)
    completion_tokens: int = Field(default=0, ge=0)
    cost_usd: float = Field(default=0.0, ge=0)
    wall_s: float = Field(default=0.0, ge=0)
    panoramas: int = Field(default=0, ge=0, description="four-view captures")
    view_turns: int = Field(default=0, ge=0, description="turns the captures cost "
                            "on the timing profile's robot")
    mission_s: float = Field(default=0.0, ge=0, description="the mission clock, s")
    rooms_right: int | None = Field(
        default=None, ge=0, description="visited cells whose room the agents named right")
    rooms_counted: int | None = Field(
        default=None, ge=0, description="visited cells in a room of the scene (None: no rooms)")

    @model_validator(mode="after")
    def _counts_consistent(self) -> EpisodeMetrics:
        if self.key_points_reached > self.key_points:
            raise ValueError("key_points_reached exceeds key_points")
        if self.reflection is not None and self.reflection.flagged_steps > self.NL:
            raise ValueError("reflection.flagged_steps exceeds NL")
        return self


class SuiteMetrics(Model):
    """Suite-level aggregates; None where a metric is undefined (empty denominator)."""

    episodes: int
    NL: float | None
    NE: float | None
    SR: float | None
    OSR: float | None
    SPL: float | None
    KPA: float | None
    EDR: float | None
    RA: float | None
    RSR: float | None
    MRA: float | None
    hit_rate: float | None
    collisions: float | None
    llm_calls_per_step: float | None
    prompt_tokens: int
    completion_tokens: int
    cost_usd: float
    wall_s: float | None
    mission_s: float | None = None
    view_turns: float | None = None
    panoramas_per_action: float | None = None
    room_accuracy: float | None = None


def episode_metrics(
    report: JudgeReport,
    radius: float = 1.0,
    reflection: ReflectionCounts | None = None,
    llm_calls: int = 0,
    wall_s: float = 0.0,
    prompt_tokens: int = 0,
    completion_tokens: int = 0,
    cost_usd: float = 0.0,
    views: ViewCounts | None = None,
    llm_latency_s: float = 0.0,
    profile: TimingProfile = LIMO,
    rooms: tuple[int, int] | None = None,
) -> EpisodeMetrics:
    """All episode-level metrics of ``report``; ``radius`` is OS's r in metres; the
    mission clock runs on ``profile``."""
    views = views or ViewCounts()
    return EpisodeMetrics(
        NL=navigation_length(report),
        NE=nearness_error(report),
        success=success(report),
        oracle_success=oracle_success(report, radius),
        spl=spl_term(report),
        key_points=len(report.key_points),
        key_points_reached=report.key_points_reached,
        collisions=collisions(report),
        reflection=reflection,
        llm_calls=llm_calls,
        prompt_tokens=prompt_tokens,
        completion_tokens=completion_tokens,
        cost_usd=cost_usd,
        wall_s=wall_s,
        panoramas=views.panoramas,
        view_turns=view_turns(views, profile),
        mission_s=mission_seconds(report.actions, views, llm_latency_s, profile),
        rooms_right=rooms[0] if rooms is not None else None,
        rooms_counted=rooms[1] if rooms is not None else None,
    )


# --------------------------------------------------------------------------- suite level


def _ratio(numerator: Sequence[float], denominator: Sequence[float]) -> float | None:
    """sum(numerator) / sum(denominator), or None when the denominator sums to zero."""
    total = sum(denominator)
    return sum(numerator) / total if total else None


def _mean(values: Sequence[float | None]) -> float | None:
    """Arithmetic mean; None for no values or when any value is None."""
    present = [v for v in values if v is not None]
    return _ratio(present, [1] * len(values)) if len(present) == len(values) else None


def suite_metrics(episodes: Sequence[EpisodeMetrics]) -> SuiteMetrics:
    """Aggregate episodes.

    NL, NE, SR, OSR, SPL are means over episodes (SPL None if any term is None);
    KPA = Σ reached / Σ key points (micro-average); EDR = Σ flagged / Σ NL;
    RA = Σ real flags / Σ flagged; RSR = Σ triggered subtasks completed / Σ triggered
    subtasks; MRA = Σ relevant top-1 retrievals / Σ retrievals;
    llm_calls_per_step = Σ LLM calls / Σ NL; prompt_tokens, completion_tokens and
    cost_usd are totals over the suite; wall_s = Σ wall seconds; mission_s and
    view_turns are means over episodes; panoramas_per_action = Σ panoramas / Σ NL;
    room_accuracy = Σ visited cells whose room the agents named right / Σ visited cells
    in a room (scene suites).
    Ratios with a zero denominator are None; everything but ``episodes`` and the
    totals (0) is None for an empty suite. The reflection metrics are None unless every episode
    measured reflection.
    """
    es = list(episodes)
    steps = [e.NL for e in es]
    measured = all(e.reflection is not None for e in es)
    refl = [e.reflection for e in es if e.reflection is not None] if measured else []
    return SuiteMetrics(
        episodes=len(es),
        NL=_mean(steps),
        NE=_mean([e.NE for e in es]),
        SR=_mean([float(e.success) for e in es]),
        OSR=_mean([float(e.oracle_success) for e in es]),
        SPL=_mean([e.spl for e in es]),
        KPA=_ratio([e.key_points_reached for e in es], [e.key_points for e in es]),
        EDR=_ratio([r.flagged_steps for r in refl], steps if measured else []),
        RA=_ratio([r.real_flags for r in refl], [r.flagged_steps for r in refl]),
        RSR=_ratio([r.triggered_subtasks_completed for r in refl],
                   [r.triggered_subtasks for r in refl]),
        MRA=_ratio([r.relevant_retrievals for r in refl], [r.retrievals for r in refl]),
        hit_rate=_mean([float(r.cleared_retrievals > 0) for r in refl]) if measured else None,
        collisions=_mean([e.collisions for e in es]),
        llm_calls_per_step=_ratio([e.llm_calls for e in es], steps),
        prompt_tokens=sum(e.prompt_tokens for e in es),
        completion_tokens=sum(e.completion_tokens for e in es),
        cost_usd=sum(e.cost_usd for e in es),
        wall_s=sum(e.wall_s for e in es) if es else None,
        mission_s=_mean([e.mission_s for e in es]),
        view_turns=_mean([e.view_turns for e in es]),
        panoramas_per_action=_ratio([e.panoramas for e in es], steps),
        room_accuracy=_ratio([e.rooms_right or 0 for e in es],
                             [e.rooms_counted or 0 for e in es]),
    )


# --------------------------------------------------------------------------- reporting

_COLUMNS = [("NL", "NL", False), ("NE (m)", "NE", False), ("SR %", "SR", True),
            ("OSR %", "OSR", True), ("SPL %", "SPL", True), ("KPA %", "KPA", True)]


def _cell(value: float | None, percent: bool) -> str:
    """'—' for None, a fraction as a percentage with 1 decimal, else 2 decimals."""
    if value is None:
        return "—"
    return f"{100 * value:.1f}" if percent else f"{value:.2f}"


def format_table(rows: Mapping[str, SuiteMetrics | None],
                 intervals: Mapping[str, Mapping[str, tuple[float, float] | None]] | None
                 = None) -> str:
    """A plain-text table like the paper's: a header, then one line per row name.

    ``intervals`` (row → metric → (lo, hi)) adds each metric's 95% interval in
    brackets; a row whose metrics are None reads "n/a".
    """
    def cell(name: str, field: str, percent: bool) -> str:
        m = rows[name]
        if m is None:
            return "n/a"
        text = _cell(getattr(m, field), percent)
        ci = (intervals or {}).get(name, {}).get(field)
        if ci is not None:
            text += f" [{_cell(ci[0], percent)}, {_cell(ci[1], percent)}]"
        return text

    lines = [[""] + [title for title, _, _ in _COLUMNS]]
    lines += [[name] + [cell(name, field, percent) for _, field, percent in _COLUMNS]
              for name in rows]
    widths = [max(len(line[i]) for line in lines) for i in range(len(_COLUMNS) + 1)]
    return "\n".join(
        "  ".join(text.ljust(w) if i == 0 else text.rjust(w)
                  for i, (text, w) in enumerate(zip(line, widths, strict=True)))
        for line in lines
    )
