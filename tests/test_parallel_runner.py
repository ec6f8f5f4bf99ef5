"""The runner's backends: worker processes and Ray give the episodes of the in-process
run, an episode that raises is recorded and retried on resume, and a run killed with
SIGKILL halfway resumes to exactly the episodes of an uninterrupted run."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from maconav.config import RunConfig
from maconav.eval import episode
from maconav.eval.backends import EpisodeFailure, run_one
from maconav.eval.runner import EpisodeResult, RunError, compare_runs, run_suite

CONFIG = RunConfig(suite="chain-3", episodes=6)


def _deterministic(results: list[EpisodeResult]) -> list[dict[str, object]]:
    return [r.deterministic() for r in results]


@pytest.fixture(scope="module")
def in_process(tmp_path_factory) -> tuple[Path, list[EpisodeResult]]:
    out = tmp_path_factory.mktemp("serial") / "run"
    _, results = run_suite(CONFIG, out)
    return out, results


def test_worker_processes_give_the_same_episodes(in_process, tmp_path) -> None:
    serial_dir, serial = in_process
    _, parallel = run_suite(CONFIG, tmp_path / "run", workers=2)
    assert [r.index for r in parallel] == list(range(6))
    assert _deterministic(parallel) == _deterministic(serial)
    assert compare_runs(serial_dir, tmp_path / "run") == []
    # every finished episode left its trace and the Master's map
    traces = sorted(p.name for p in (tmp_path / "run" / "traces").iterdir())
    assert traces.count("episode-00003.jsonl") == 1 and "episode-00003.map.json" in traces


def test_ray_gives_the_same_episodes(in_process) -> None:
    pytest.importorskip("ray")
    _, serial = in_process
    _, on_ray = run_suite(CONFIG.model_copy(update={"episodes": 3}), workers=2, backend="ray")
    assert _deterministic(on_ray) == _deterministic(serial[:3])


def test_an_episode_that_raises_is_recorded_and_retried(tmp_path, monkeypatch) -> None:
    real = episode.run_episode

    def flaky(config, index, **options):
        if index == 1:
            raise ConnectionError("the model server went away")
        return real(config, index, **options)

    monkeypatch.setattr(episode, "run_episode", flaky)
    failures: list[EpisodeFailure] = []
    config = CONFIG.model_copy(update={"episodes": 3})
    metrics, results = run_suite(config, tmp_path / "run", on_failure=failures.append)
    assert [r.index for r in results] == [0, 2] and metrics.episodes == 2
    assert [(f.index, f.error) for f in failures] == \
        [(1, "ConnectionError: the model server went away")]
    line = json.loads((tmp_path / "run" / "errors.jsonl").read_text().splitlines()[0])
    assert line["index"] == 1 and line["where"].endswith(".py:" + line["where"].split(":")[-1])
    monkeypatch.setattr(episode, "run_episode", real)
    _, resumed = run_suite(config, tmp_path / "run")
    assert [r.index for r in resumed] == [0, 1, 2]


def test_run_one_never_raises_for_the_episode() -> None:
    out = run_one(RunConfig(suite="babyai-gotoseq", ablation="navgpt"), 0)
    assert out.result is None and out.failure is not None
    assert "give --llm" in out.failure.error


def test_a_cassette_is_not_recorded_by_several_workers(tmp_path) -> None:
    config = RunConfig.model_validate({**CONFIG.model_dump(), "llm": {
        "base_url": "mirror", "cassette": str(tmp_path / "c.jsonl")}})
    with pytest.raises(RunError, match="recorded by one process"):
        run_suite(config, workers=2)


def _maconav(*args: str) -> subprocess.Popen[bytes]:
    return subprocess.Popen([sys.executable, "-m", "maconav.cli", *args],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)


def test_sigkill_halfway_then_resume_gives_the_uninterrupted_run(tmp_path) -> None:
    episodes = "10"
    args = ["eval", "--suite", "chain-3", "--episodes", episodes, "--workers", "2"]
    killed = tmp_path / "killed"
    proc = _maconav(*args, "--out", str(killed))
    lines = killed / "episodes.jsonl"
    deadline = time.monotonic() + 120
    try:
        while time.monotonic() < deadline:
            if lines.exists() and len(lines.read_text().splitlines()) >= 4:
                break
            time.sleep(0.05)
        else:
            pytest.fail("the run never got halfway")
        os.killpg(proc.pid, signal.SIGKILL)  # the driver and its workers, mid-episode
    finally:
        proc.wait(timeout=30)
    halfway = len(lines.read_text().splitlines())
    assert 4 <= halfway < 10
    assert _maconav(*args, "--out", str(killed)).wait(timeout=300) == 0
    whole = tmp_path / "whole"
    assert _maconav(*args, "--out", str(whole)).wait(timeout=300) == 0
    assert compare_runs(killed, whole) == []
    indices = [json.loads(line)["index"] for line in lines.read_text().splitlines()]
    assert sorted(indices) == list(range(10))  # each episode exactly once
