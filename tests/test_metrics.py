"""Metrics against hand-computed episodes (arithmetic in the comments)."""

from __future__ import annotations

import doctest
import math

import pytest
from pydantic import ValidationError

from maconav.eval import metrics
from maconav.eval.metrics import (
    EpisodeMetrics,
    ReflectionCounts,
    ViewCounts,
    episode_metrics,
    format_table,
    mission_seconds,
    navigation_length,
    nearness_error,
    oracle_success,
    spl_term,
    suite_metrics,
    view_turns,
)
from maconav.robots.timing import TimingProfile
from maconav.tasks.judge import Cell, JudgeReport, KeyPoint

F, L, S = "MoveForward", "TurnLeft", "Stop"


def report(
    key_points: list[tuple[int, list[Cell]]],
    positions: list[Cell],
    actions: list[str],
    *,
    stopped: bool = True,
    completed_at: int | None = None,
    reached_at: list[int | None] | None = None,
    oracle_actions: int | None = None,
) -> JudgeReport:
    kps = [KeyPoint(phrase=f"k{i}", group=g, cells=c) for i, (g, c) in enumerate(key_points)]
    return JudgeReport(
        key_points=kps, positions=positions, actions=actions, stopped=stopped,
        completed_at=completed_at, reached_at=reached_at or [None] * len(kps),
        oracle_actions=oracle_actions,
    )


def em(**kw: object) -> EpisodeMetrics:
    base: dict[str, object] = dict(NL=10, NE=0.0, success=True, oracle_success=True, spl=1.0,
                                   key_points=1, key_points_reached=1)
    return EpisodeMetrics(**(base | kw))


def test_module_doctest() -> None:
    assert doctest.testmod(metrics).failed == 0


def test_perfect_episode() -> None:
    # Target A at (3, 0); the agent walks 0 -> 1 -> 2 then stops facing A: T = 3 = L*.
    r = report([(0, [(3.0, 0.0)])], [(0, 0), (1, 0), (2, 0), (2, 0)], [F, F, S],
               completed_at=3, reached_at=[2], oracle_actions=3)
    m = episode_metrics(r)
    assert m.NL == navigation_length(r) == 3
    assert m.NE == 1.0  # ‖(2,0) − (3,0)‖ = 1
    assert m.success and m.oracle_success  # 1.0 <= r = 1.0
    assert m.spl == 1.0  # 1 · 3 / max(3, 3)
    assert (m.key_points, m.key_points_reached) == (1, 1)


def test_spl_longer_than_oracle() -> None:
    # L = 10 actions (9 moves + Stop), L* = 6: SPL = 1 · 6 / max(10, 6) = 0.6.
    r = report([(0, [(1.0, 0.0)])], [(0, 0)] * 11, [L] * 9 + [S],
               completed_at=10, reached_at=[10], oracle_actions=6)
    assert spl_term(r) == pytest.approx(0.6)
    # L < L* cannot exceed 1: 6 / max(4, 6) = 1.
    short = r.model_copy(update={"actions": [L] * 3 + [S], "positions": [(0, 0)] * 5})
    assert spl_term(short) == 1.0


def test_spl_zero_on_failure_and_none_without_oracle() -> None:
    r = report([(0, [(5.0, 0.0)])], [(0, 0), (0, 0)], [S], oracle_actions=6)
    assert spl_term(r) == 0.0  # S = 0
    assert spl_term(r.model_copy(update={"oracle_actions": None})) is None
    ms = [em(), em(spl=None)]
    assert suite_metrics(ms).SPL is None  # any None term -> suite SPL None
    assert suite_metrics([em(spl=1.0), em(spl=0.5)]).SPL == 0.75  # (1 + 0.5) / 2


def test_oracle_success_without_success() -> None:
    # A at (2, 1), B at (4, -1). The agent walks along y = 0 from x = 0 to x = 5:
    # at x = 2 it is 1.0 from A, at x = 4 it is 1.0 from B -> OS = 1; it never faced
    # a target nor stopped (completed_at None) -> S = 0, SPL = 0.
    pos = [(float(x), 0.0) for x in range(6)]
    r = report([(0, [(2.0, 1.0)]), (1, [(4.0, -1.0)])], pos, [F] * 5,
               stopped=False, oracle_actions=5)
    m = episode_metrics(r)
    assert m.oracle_success and not m.success
    assert m.spl == 0.0
    assert m.NE == pytest.approx(math.sqrt(2))  # ‖(5,0) − (4,−1)‖ = √(1 + 1)
    s = suite_metrics([m])
    assert (s.SR, s.OSR) == (0.0, 1.0)


def test_out_of_order_is_not_oracle_success() -> None:
    # Group 0 = A at (4, 0), group 1 = B at (1, 0). The agent passes B (x = 1) first,
    # then A (x = 4), and never returns to B: B was approached only before A was done.
    pos = [(float(x), 0.0) for x in range(5)]
    r = report([(0, [(4.0, 0.0)]), (1, [(1.0, 0.0)])], pos, [F] * 4, stopped=False)
    assert not oracle_success(r)
    # Coming back to x = 2 (1.0 from B) after A completes it.
    back = r.model_copy(update={"positions": pos + [(3.0, 0.0), (2.0, 0.0)],
                                "actions": [F] * 6})
    assert oracle_success(back)


def test_and_group_in_reverse_order() -> None:
    # "go to A and go to B": both group 0; A at (4, 0) listed first, B at (1, 0) second.
    # The agent passes B (x = 1) then A (x = 4): any order inside a group -> OS = 1.
    pos = [(float(x), 0.0) for x in range(5)]
    r = report([(0, [(4.0, 0.0)]), (0, [(1.0, 0.0)])], pos, [F] * 4, stopped=False)
    assert oracle_success(r)


def test_same_position_completes_consecutive_groups() -> None:
    # A at (1, 0) (group 0) and B at (1, 1) (group 1) are both within 1 m of x_1 = (1, 0)
    # (‖(1,0) − (1,1)‖ = 1.0 <= 1): the next group is tested against the same x_t.
    r = report([(0, [(1.0, 0.0)]), (1, [(1.0, 1.0)])], [(5, 5), (1, 0)], [F], stopped=False)
    assert oracle_success(r)


def test_radius_boundary_and_configurable_radius() -> None:
    r = report([(0, [(1.0, 0.0)])], [(0, 0)], [], stopped=False)
    assert oracle_success(r)  # distance exactly 1.0 counts
    far = report([(0, [(1.0001, 0.0)])], [(0, 0)], [], stopped=False)
    assert not oracle_success(far)  # 1.0001 > 1.0 + 1e-9
    assert oracle_success(far, radius=1.5)
    assert not episode_metrics(r, radius=0.5).oracle_success


def test_nearness_error_last_group_with_two_key_points() -> None:
    # Group 0: A at (0, 1) (closest overall, but not in the last group).
    # Group 1 (last): B with cells (3, 4) and (6, 8); C at (-2, 0). x_T = (0, 0):
    # distances 5, 10, 2 -> NE = 2.
    r = report([(0, [(0.0, 1.0)]), (1, [(3.0, 4.0), (6.0, 8.0)]), (1, [(-2.0, 0.0)])],
               [(9, 9), (0, 0)], [S])
    assert nearness_error(r) == 2.0
    # Diagonal: a single target at (1, 1) from x_T = (0, 0) -> √2.
    diag = report([(0, [(1.0, 1.0)])], [(0, 0)], [])
    assert nearness_error(diag) == pytest.approx(math.sqrt(2))


def test_nearness_error_needs_key_points() -> None:
    with pytest.raises(ValueError):
        nearness_error(report([], [(0, 0)], []))


def test_kpa_is_micro_averaged() -> None:
    # Episode 1: 2 of 3 key points, episode 2: 5 of 5. KPA = (2 + 5) / (3 + 5) = 7/8 = 0.875,
    # not the macro mean (2/3 + 1) / 2 ≈ 0.833.
    s = suite_metrics([em(key_points=3, key_points_reached=2),
                       em(key_points=5, key_points_reached=5)])
    assert s.KPA == pytest.approx(7 / 8)


def test_suite_means() -> None:
    # NL (10 + 20) / 2 = 15; NE (0 + 3) / 2 = 1.5; SR 1/2; OSR 2/2; wall 1.5 + 2.5 = 4.
    s = suite_metrics([em(NL=10, wall_s=1.5, llm_calls=3),
                       em(NL=20, NE=3.0, success=False, spl=0.0, wall_s=2.5, llm_calls=6)])
    assert (s.episodes, s.NL, s.NE, s.SR, s.OSR, s.SPL) == (2, 15.0, 1.5, 0.5, 1.0, 0.5)
    assert s.wall_s == 4.0
    assert s.llm_calls_per_step == pytest.approx(9 / 30)  # (3 + 6) / (10 + 20)


def test_empty_suite() -> None:
    s = suite_metrics([])
    totals = {"prompt_tokens", "completion_tokens", "cost_usd"}
    assert s.episodes == 0 and all(getattr(s, k) == 0 for k in totals)
    assert all(v is None for k, v in s.model_dump().items() if k not in {"episodes", *totals})


def test_reflection_ratios() -> None:
    # Ep 1: NL 10, 2 flagged (1 real), 1 triggered subtask completed of 2, 0 retrievals.
    # Ep 2: NL 30, 2 flagged (2 real), no triggers, 0 retrievals.
    # EDR = 4/40 = 0.1; RA = 3/4; RSR = 1/2; MRA = 0/0 -> None.
    r1 = ReflectionCounts(flagged_steps=2, real_flags=1, triggered_subtasks=2,
                          triggered_subtasks_completed=1)
    r2 = ReflectionCounts(flagged_steps=2, real_flags=2)
    s = suite_metrics([em(NL=10, reflection=r1), em(NL=30, reflection=r2)])
    assert (s.EDR, s.RA, s.RSR, s.MRA) == (0.1, 0.75, 0.5, None)
    # Measured, but no flags at all: EDR = 0/40 = 0; RA = 0/0 -> None.
    none = ReflectionCounts()
    s0 = suite_metrics([em(NL=10, reflection=none), em(NL=30, reflection=none)])
    assert (s0.EDR, s0.RA, s0.RSR) == (0.0, None, None)
    # Not measured in one episode: every reflection metric is None, not 0.
    s1 = suite_metrics([em(NL=10, reflection=r1), em(NL=30)])
    assert (s1.EDR, s1.RA, s1.RSR, s1.MRA) == (None, None, None, None)
    # A suite with NL = 0 throughout: EDR and LLM calls per step are 0/0 -> None.
    z = suite_metrics([em(NL=0, reflection=none)])
    assert (z.EDR, z.llm_calls_per_step) == (None, None)


def test_episode_metrics_passes_costs_through() -> None:
    r = report([(0, [(1.0, 0.0)])], [(0, 0), (0, 0)], [S], completed_at=1, reached_at=[1])
    rc = ReflectionCounts(retrievals=4, relevant_retrievals=3)
    m = episode_metrics(r, reflection=rc, llm_calls=7, wall_s=2.0)
    assert (m.reflection, m.llm_calls, m.wall_s, m.spl) == (rc, 7, 2.0, None)
    assert suite_metrics([m]).MRA == 0.75  # 3 / 4


def test_fractions_validated() -> None:
    with pytest.raises(ValidationError):
        ReflectionCounts(flagged_steps=1, real_flags=2)
    with pytest.raises(ValidationError):
        em(key_points=1, key_points_reached=2)
    with pytest.raises(ValidationError):
        em(spl=1.5)
    with pytest.raises(ValidationError):
        em(NL=1, reflection=ReflectionCounts(flagged_steps=2))


def test_format_table() -> None:
    s = suite_metrics([em(NL=10, NE=0.5, spl=0.6, key_points=3, key_points_reached=2),
                       em(NL=13, NE=1.0, success=False, spl=0.0, key_points=5,
                          key_points_reached=5)])
    # NL 11.50, NE 0.75, SR 50.0, OSR 100.0, SPL 30.0, KPA 7/8 = 87.5.
    table = format_table({"MA-CoNav": s, "empty": suite_metrics([])})
    header, row, empty = table.splitlines()
    assert header.split() == ["NL", "NE", "(m)", "SR", "%", "OSR", "%", "SPL", "%", "KPA", "%"]
    assert row.split() == ["MA-CoNav", "11.50", "0.75", "50.0", "100.0", "30.0", "87.5"]
    assert empty.split() == ["empty"] + ["—"] * 6


# --------------------------------------------------------------------------- mission clock

PROFILE = TimingProfile(name="hand", move_s=1.0, turn_s=2.0, capture_s=0.5, settle_s=0.25)


def test_panorama_seconds() -> None:
    # 4 turns · 2 s + 3 settles · 0.25 s + 4 frames · 0.5 s = 8 + 0.75 + 2 = 10.75 s
    assert PROFILE.panorama_s() == pytest.approx(10.75)


def test_mission_seconds_and_view_turns() -> None:
    # F, F, L, Stop: 2 moves · 1 s + 1 turn · 2 s (Stop is free) = 4 s of motion;
    # 2 panoramas · 10.75 s + 3 front views · 0.5 s = 23 s of looking; 1.5 s of LLM.
    r = report([(0, [(3.0, 0.0)])], [(0, 0), (1, 0), (2, 0), (2, 0), (2, 0)], [F, F, L, S])
    views = ViewCounts(panoramas=2, front_views=3)
    assert mission_seconds(r.actions, views, 1.5, PROFILE) == pytest.approx(28.5)
    assert view_turns(views, PROFILE) == 8
    m = episode_metrics(r, views=views, llm_latency_s=1.5, profile=PROFILE)
    assert (m.mission_s, m.view_turns, m.panoramas) == (pytest.approx(28.5), 8, 2)
    # the Limo profile by default: 2 · 1.2 + 1.76 + 2 · (4 · 1.76 + 3 · 0.3 + 4 · 0.11)
    # + 3 · 0.11 = 2.4 + 1.76 + 16.76 + 0.33 = 21.25
    assert episode_metrics(r, views=views).mission_s == pytest.approx(21.25)


def test_suite_view_metrics() -> None:
    # panoramas 3 + 1 over NL 10 + 30 = 0.1 per action; means of mission_s and view turns
    a = em(NL=10, panoramas=3, view_turns=12, mission_s=100.0)
    b = em(NL=30, panoramas=1, view_turns=4, mission_s=50.0)
    s = suite_metrics([a, b])
    assert s.panoramas_per_action == pytest.approx(0.1)
    assert (s.mission_s, s.view_turns) == (pytest.approx(75.0), pytest.approx(8.0))
    assert suite_metrics([]).panoramas_per_action is None
