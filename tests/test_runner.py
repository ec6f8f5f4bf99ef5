"""Tests for maconav.eval.runner: determinism, resume, run-directory safety, L* bound."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

import maconav.eval.episode as episode
from maconav.config import RunConfig
from maconav.eval.metrics import SuiteMetrics
from maconav.eval.runner import (
    EpisodeResult,
    RunError,
    RunManifest,
    metrics_json,
    run_episode,
    run_suite,
)

CONFIG = RunConfig(suite="chain-3", episodes=3)


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory) -> tuple[Path, list[EpisodeResult]]:
    """One 3-episode chain-3 run directory, shared read-only; copy it before changing it."""
    out = tmp_path_factory.mktemp("runs") / "chain-3"
    _, results = run_suite(CONFIG, out)
    return out, results


@pytest.fixture
def run_copy(finished_run, tmp_path) -> Path:
    out = tmp_path / "run"
    shutil.copytree(finished_run[0], out)
    return out


@pytest.fixture
def counted(monkeypatch) -> list[int]:
    """Indices of the episodes that run_suite actually runs."""
    calls: list[int] = []
    real = episode.run_episode

    def counting(config, index, on_event=None, **options):
        calls.append(index)
        return real(config, index, on_event=on_event, **options)

    monkeypatch.setattr(episode, "run_episode", counting)
    return calls


def deterministic(results: list[EpisodeResult]) -> list[dict[str, object]]:
    return [r.deterministic() for r in results]


# --------------------------------------------------------------------------- determinism


def test_same_config_twice_gives_identical_results(finished_run) -> None:
    _, first = finished_run
    _, second = run_suite(CONFIG)
    assert [r.index for r in first] == [0, 1, 2]
    assert deterministic(first) == deterministic(second)
    # and the timing really is the only thing left out
    assert all("timing" not in d and "wall_s" not in d["metrics"] for d in deterministic(first))


def test_run_episode_is_deterministic() -> None:
    config = RunConfig(suite="babyai-gotoseq", seed_offset=3)
    a, b = run_episode(config, 1), run_episode(config, 1)
    assert a.seed == 4 and a.deterministic() == b.deterministic()


def test_run_episode_streams_the_trace() -> None:
    events = []
    result = run_episode(RunConfig(suite="babyai:BabyAI-GoToLocal-v0"), 0, on_event=events.append)
    assert events and events[0].phase == "PLANNING"
    assert events[-1].next_phase in ("DONE", "FAILED")
    assert result.final_phase == events[-1].next_phase


# --------------------------------------------------------------------------- the run directory


def test_run_directory_contents(finished_run) -> None:
    out, results = finished_run
    manifest = RunManifest.model_validate_json((out / "run.json").read_text())
    assert manifest.config == CONFIG and manifest.seeds == [0, 1, 2]
    assert manifest.run_id == out.name and manifest.backends
    lines = (out / "episodes.jsonl").read_text().splitlines()
    assert [EpisodeResult.model_validate_json(ln) for ln in lines] == results
    for r in results:
        trace = (out / "traces" / f"episode-{r.index:05d}.jsonl").read_text().splitlines()
        assert trace and all(json.loads(t)["phase"] for t in trace)
    summary = SuiteMetrics.model_validate_json((out / "summary.json").read_text())
    assert summary.episodes == 3
    assert summary.NL == pytest.approx(sum(r.metrics.NL for r in results) / 3)
    line = json.loads(metrics_json(CONFIG, summary))
    assert line["suite"] == "chain-3" and line["episodes"] == 3


def test_rerunning_a_finished_run_runs_nothing(run_copy, finished_run, counted) -> None:
    before = (run_copy / "episodes.jsonl").read_text()
    _, results = run_suite(CONFIG, run_copy)
    assert counted == []
    assert results == finished_run[1]
    assert (run_copy / "episodes.jsonl").read_text() == before


def test_resume_reruns_only_the_lost_episodes(run_copy, finished_run, counted) -> None:
    path = run_copy / "episodes.jsonl"
    lines = path.read_text().splitlines(keepends=True)
    assert len(lines) == 3
    # the last episode's line is gone; the one before was cut mid-write
    path.write_text(lines[0] + lines[1][: len(lines[1]) // 2])
    _, results = run_suite(CONFIG, run_copy)
    assert counted == [1, 2]
    assert [r.index for r in results] == [0, 1, 2]
    assert deterministic(results) == deterministic(finished_run[1])
    assert results[0] == finished_run[1][0]  # episode 0 was read back, timing and all
    kept = [EpisodeResult.model_validate_json(ln) for ln in path.read_text().splitlines()]
    assert sorted(r.index for r in kept) == [0, 1, 2]
    assert deterministic(sorted(kept, key=lambda r: r.index)) == deterministic(results)


def test_resume_skips_blank_lines(run_copy, counted) -> None:
    path = run_copy / "episodes.jsonl"
    lines = path.read_text().splitlines(keepends=True)
    path.write_text(lines[0] + "\n" + lines[1] + "\n")
    _, results = run_suite(CONFIG, run_copy)
    assert counted == [2] and len(results) == 3


def test_resume_after_a_cut_newline_keeps_one_record_per_line(run_copy, counted) -> None:
    path = run_copy / "episodes.jsonl"
    lines = path.read_text().splitlines(keepends=True)
    path.write_text(lines[0] + lines[1].rstrip("\n"))  # crash after the record, before "\n"
    _, results = run_suite(CONFIG, run_copy)
    assert counted == [2] and len(results) == 3
    for line in path.read_text().splitlines():
        EpisodeResult.model_validate_json(line)


def test_a_corrupt_line_in_the_middle_is_an_error(run_copy) -> None:
    path = run_copy / "episodes.jsonl"
    lines = path.read_text().splitlines(keepends=True)
    path.write_text(lines[0][:20] + "\n" + "".join(lines[1:]))
    with pytest.raises(RunError, match="episodes.jsonl:1"):
        run_suite(CONFIG, run_copy)


@pytest.mark.parametrize("change", [
    {"episodes": 4}, {"seed_offset": 1}, {"suite": "chain-5"}, {"radius_m": 2.0},
    {"executor": {"gain_cap": 5}}, {"master": {"local_reflection": False}},
])
def test_another_config_into_the_same_directory_is_refused(run_copy, counted, change) -> None:
    config = RunConfig.model_validate({**CONFIG.model_dump(), **change})
    assert config != CONFIG
    before = {p.name: p.read_bytes() for p in run_copy.iterdir() if p.is_file()}
    with pytest.raises(RunError, match="another config"):
        run_suite(config, run_copy)
    assert counted == []
    assert {p.name: p.read_bytes() for p in run_copy.iterdir() if p.is_file()} == before


def test_a_corrupt_manifest_is_a_run_error(run_copy) -> None:
    (run_copy / "run.json").write_text('{"run_id": ')
    with pytest.raises(RunError):
        run_suite(CONFIG, run_copy)


def test_bad_names_fail_before_anything_is_written(tmp_path) -> None:
    with pytest.raises(RunError, match="unknown suite 'nope'"):
        run_suite(RunConfig(suite="nope"), tmp_path / "a")
    with pytest.raises(RunError, match="unknown ablation 'nope'"):
        run_suite(RunConfig(ablation="nope"), tmp_path / "b")
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------- the L* bound


def test_no_episode_is_shorter_than_the_oracle(finished_run) -> None:
    _, results = finished_run
    for r in results:
        assert r.metrics.NL == len(r.actions)
        assert r.metrics.NL >= r.oracle_actions, r.index
        if r.metrics.success:
            assert r.metrics.spl == pytest.approx(r.oracle_actions / r.metrics.NL)


@pytest.mark.parametrize("suite", ["babyai-gotoseq", "chain-5"])
def test_no_episode_is_shorter_than_the_oracle_on_other_suites(suite) -> None:
    _, results = run_suite(RunConfig(suite=suite, episodes=2))
    for r in results:
        assert r.metrics.NL >= r.oracle_actions, (suite, r.seed)
        assert r.actions[-1] == "Stop" or not r.metrics.success


def test_compare_runs_ignores_timings_and_names_differences(tmp_path) -> None:
    from maconav.cli import main
    from maconav.eval.runner import compare_runs

    first, second = tmp_path / "a", tmp_path / "b"
    for out in (first, second):
        assert main(["eval", "--suite", "chain-3", "--episodes", "2", "--out", str(out)]) == 0
    assert compare_runs(first, second) == []
    lines = (second / "episodes.jsonl").read_text().splitlines()
    record = json.loads(lines[1])
    record["actions"] = record["actions"][:-1]
    (second / "episodes.jsonl").write_text(lines[0] + "\n" + json.dumps(record) + "\n")
    assert compare_runs(first, second) == ["episode 1 differs in actions"]
    assert main(["compare", str(first), str(second)]) == 1
