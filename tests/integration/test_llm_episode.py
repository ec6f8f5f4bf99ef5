"""A whole chain-3 episode with every LLM role on a real llama.cpp server, then replayed.

The model is random, so what it says is mostly useless: the point is that the
episode runs to its end through real HTTP whatever the model answers, that the
trace books re-asks, fall-backs and usage, and that a recorded run replays
offline with identical actions and metrics.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from maconav.config import LLMConfig, RunConfig
from maconav.eval.runner import run_suite
from maconav.llm.testing import allow_network
from maconav.master import MasterConfig

pytestmark = pytest.mark.integration
SECRET = "sk-llama-integration-0123456789"


def config(base_url: str, model: str, cassette: Path, mode: str) -> RunConfig:
    # a short budget: a random model explores at random, and this is not a benchmark
    return RunConfig(suite="chain-3", episodes=1, master=MasterConfig(
        max_steps_base=20, max_steps_per_subtask=15), llm=LLMConfig(
        base_url=base_url, model=model, structured_mode="json_object_schema", timeout=30,
        max_tokens=256, cassette=cassette, cassette_mode=mode))


def test_every_role_on_llama_cpp_records_then_replays_offline(llama_server, tmp_path,
                                                               monkeypatch) -> None:
    monkeypatch.setenv("MACONAV_API_KEY", SECRET)
    cassette = tmp_path / "chain-3.cassette.jsonl"
    with allow_network():
        recorded_metrics, [recorded] = run_suite(
            config(llama_server.base_url, llama_server.model, cassette, "record"),
            out=tmp_path / "recorded")
    assert recorded.final_phase in ("DONE", "FAILED")  # it ran to its end
    usage = recorded.llm
    assert set(usage) == {"planner", "observer", "executor", "global_reflector"}
    assert sum(u.calls for u in usage.values()) == recorded.metrics.llm_calls > 0
    assert recorded.metrics.prompt_tokens > 0 and recorded.metrics.completion_tokens > 0
    calls = [json.loads(line) for line in
             (tmp_path / "recorded" / "traces" / "episode-00000.calls.jsonl").open()]
    assert {c["status"] for c in calls} >= {"ok"}
    assert sum(c["status"] == "reask" for c in calls) == sum(u.reasks for u in usage.values())
    assert sum(c["status"] == "fallback" for c in calls) == sum(u.fallbacks
                                                                 for u in usage.values())
    assert recorded_metrics.llm_calls_per_step is not None

    # replay: no server behind it (a closed port), no network allowed, same episode
    monkeypatch.delenv("MACONAV_API_KEY")
    replayed_metrics, [replayed] = run_suite(
        config("http://127.0.0.1:9/v1", llama_server.model, cassette, "replay"),
        out=tmp_path / "replayed")
    assert replayed.deterministic() == recorded.deterministic()
    assert replayed.metrics.llm_calls == recorded.metrics.llm_calls

    text = cassette.read_text(encoding="utf-8")
    assert SECRET not in text and "authorization" not in text.lower()
    for run in ("recorded", "replayed"):
        for path in (tmp_path / run).rglob("*"):
            if path.is_file():
                assert SECRET not in path.read_text(encoding="utf-8"), path


def test_a_model_that_mostly_says_garbage_is_reasked_then_fallen_back_from(
        random_llama_server, tmp_path) -> None:
    run = RunConfig(suite="chain-3", episodes=1, master=MasterConfig(
        max_steps_base=8, max_steps_per_subtask=4), llm=LLMConfig(
        base_url=random_llama_server.base_url, model=random_llama_server.model,
        structured_mode="json_object_schema", timeout=30, max_tokens=48, max_reasks=1,
        schedule="economy"))
    with allow_network():
        metrics, [result] = run_suite(run, out=tmp_path / "run")
    assert result.final_phase in ("DONE", "FAILED")  # it ran to its end, whatever was said
    totals = list(result.llm.values())
    assert sum(u.reasks for u in totals) > 0 and sum(u.fallbacks for u in totals) > 0
    assert metrics.prompt_tokens > 0 and metrics.completion_tokens > 0
    calls = [json.loads(line) for line in
             (tmp_path / "run" / "traces" / "episode-00000.calls.jsonl").open()]
    errors = {c["error"].split(":")[0] for c in calls if c["status"] in ("reask", "error")}
    assert errors & {"TruncatedReplyError", "InvalidReplyError"}
    # unusable replies are paid for too: their tokens are booked
    assert any(c["status"] == "reask" and c["completion_tokens"] > 0 for c in calls)
