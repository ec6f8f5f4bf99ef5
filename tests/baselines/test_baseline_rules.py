"""The rule counterparts through the harness: success on chain-3, determinism, and how
episodes end."""

from __future__ import annotations

import pytest
from baseline_helpers import actions, rules

from maconav.config import RunConfig
from maconav.eval.metrics import suite_metrics
from maconav.eval.runner import run_episode

# Measured on chain-3 episodes 0-9: navgpt-rules 7/10, mapgpt-rules and coela-rules 10/10
# (on 20 episodes: SR 0.70 / 1.00 / 1.00). The thresholds leave a little room.
MIN_SR = {"navgpt-rules": 0.6, "mapgpt-rules": 0.9, "coela-rules": 0.9}


@pytest.mark.parametrize("row", sorted(MIN_SR))
def test_the_rule_counterpart_succeeds_on_most_chain3_episodes(row: str) -> None:
    results = [run_episode(RunConfig(suite="chain-3", ablation=row), i) for i in range(10)]
    metrics = suite_metrics([r.metrics for r in results])
    assert metrics.SR is not None and metrics.SR >= MIN_SR[row], [r.reason for r in results]
    for r in results:
        assert r.llm == {} and r.metrics.llm_calls == 0  # no model at all
        assert r.final_phase == ("DONE" if r.metrics.success else "FAILED"), r.reason
        assert len(r.plan) == 3  # the targets the rules track
    if row != "navgpt-rules":
        return
    failed = [r for r in results if not r.metrics.success]
    assert failed and all(r.reason == "step budget of 550 actions used up" and
                          len(r.actions) == 550 for r in failed)


@pytest.mark.parametrize("name", ["navgpt", "mapgpt", "coela"])
def test_the_rule_counterpart_is_deterministic(name: str) -> None:
    first = run_episode(RunConfig(suite="chain-3", ablation=f"{name}-rules"), 3)
    again = run_episode(RunConfig(suite="chain-3", ablation=f"{name}-rules"), 3)
    assert first.deterministic() == again.deterministic()
    record, report = rules(name, 3)
    assert actions(record) == first.actions == report.actions


@pytest.mark.parametrize("name", ["navgpt", "mapgpt", "coela"])
def test_a_successful_episode_ends_with_stop_and_done(name: str) -> None:
    record, report = rules(name, 3)
    assert report.success and record.final_phase == "DONE"
    assert record.steps[-1].action.value == "Stop"
    assert (record.trace[-1].next_phase, record.trace[-1].agent) == ("DONE", name)
    assert {e.agent for e in record.trace if e.next_phase == "ACTION"} == {f"{name}-rules"}
    assert record.usage.calls == 0 and record.calls == []
    assert [s.landmark.phrase() for s in record.plan.subtasks] == \
        ["purple box", "blue box", "red ball"]


def test_map_keeping_counterparts_log_their_map_and_plans() -> None:
    for name in ("mapgpt", "coela"):
        record, _ = rules(name, 3)
        assert record.steps[-1].map.vertices > 50 and record.steps[-1].map.landmarks > 0
        planned = [e for e in record.trace if e.phase == "PLANNING"]
        assert planned and all(e.agent == f"{name}-rules" for e in planned)
    record, _ = rules("navgpt", 3)
    assert record.steps[-1].map.vertices == 0  # no map
