"""Tests for the ``maconav`` command, run in-process through ``maconav.cli.main``."""

from __future__ import annotations

import json
import os
import re
from collections.abc import Sequence
from pathlib import Path

import pytest

from maconav.cli import main
from maconav.eval.metrics import SuiteMetrics
from maconav.eval.runner import EpisodeResult, RunManifest
from maconav.types import TraceEvent

# the keys, plus hit_rate and collisions (the reflection issue's figures) and the
# LLM issue's token totals and cost
METRIC_KEYS = {"suite", "episodes", "seed_offset", "NL", "NE", "SR", "OSR", "SPL", "KPA", "EDR",
               "RA", "RSR", "MRA", "hit_rate", "collisions", "llm_calls_per_step",
               "prompt_tokens", "completion_tokens", "cost_usd", "wall_s", "mission_s",
               "view_turns", "panoramas_per_action", "room_accuracy"}
TRACE_LINE = re.compile(r"t=\s*(\d+)\s+(\w+) → (\w+)\s+\[(\w+)\] ")
EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "scenes"
SECRETS = {"OPENAI_API_KEY": "sk-test-secret", "ANTHROPIC_API_KEY": "sk-ant-test-secret-42",
           "HF_TOKEN": "hf_testsecrettoken"}


@pytest.fixture(autouse=True)
def clean_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    """No MACONAV_* variables from the caller's shell leak into the configuration."""
    for key in list(os.environ):
        if key.startswith("MACONAV_"):
            monkeypatch.delenv(key)


def cli(argv: Sequence[str]) -> int:
    """The exit code a console script would get: main's return value or SystemExit's code."""
    try:
        return main(list(argv))
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else 1


# --------------------------------------------------------------------------- run


def test_run_prints_the_trace_and_metrics_and_writes_the_run_dir(tmp_path, capsys) -> None:
    out = tmp_path / "run"
    assert cli(["run", "--out", str(out), "-v"]) == 0
    stdout = capsys.readouterr().out
    lines = stdout.splitlines()
    assert lines[0].startswith("instruction: go to the ")  # first, before the trace
    trace_lines = [ln for ln in lines if ln.startswith("t=")]
    assert trace_lines and "PLANNING" in trace_lines[0] and "[planner]" in trace_lines[0]
    assert any("DONE" in ln for ln in trace_lines)
    assert any(ln.startswith("instruction: ") for ln in lines)
    metrics_line = next(ln for ln in lines if ln.startswith("NL "))
    for word in ("L*", "NE", "OSR", "SPL", "KPA"):
        assert word in metrics_line
    assert f"run directory: {out}" in stdout

    assert {p.name for p in out.iterdir()} >= {"run.json", "episodes.jsonl", "traces",
                                               "summary.json"}
    manifest = RunManifest.model_validate_json((out / "run.json").read_text())
    assert manifest.config.suite == "chain-3" and manifest.config.episodes == 1
    assert manifest.seeds == [0]
    assert manifest.versions["minigrid"] == "3.2.0"
    (line,) = (out / "episodes.jsonl").read_text().splitlines()
    result = EpisodeResult.model_validate_json(line)
    assert result.index == 0 and result.seed == 0
    assert f"NL {result.metrics.NL} (L* {result.oracle_actions})" in metrics_line
    trace = (out / "traces" / "episode-00000.jsonl").read_text().splitlines()
    events = [TraceEvent.model_validate_json(t) for t in trace]
    assert len(events) == len(trace_lines)
    printed = [TRACE_LINE.match(ln) for ln in trace_lines]
    assert all(printed), trace_lines
    assert [(e.t, e.phase, e.next_phase, e.agent) for e in events] == [
        (int(m[1]), m[2], m[3], m[4]) for m in printed if m]
    summary = SuiteMetrics.model_validate_json((out / "summary.json").read_text())
    assert summary.episodes == 1 and summary.NL == result.metrics.NL


def test_run_default_shows_a_repeated_line_once_and_quiet_shows_no_trace(tmp_path,
                                                                          capsys) -> None:
    assert cli(["run", "--out", str(tmp_path / "a")]) == 0
    default = capsys.readouterr().out.splitlines()
    events = [TraceEvent.model_validate_json(t) for t in
              (tmp_path / "a" / "traces" / "episode-00000.jsonl").read_text().splitlines()]
    shown = [ln for ln in default if ln.startswith("t=")]
    assert sum("[planner] not done yet" in ln for ln in shown) <= 3  # once per subtask
    assert sum(e.summary == "not done yet" for e in events) > 10
    last: dict[tuple[str, str, str], str] = {}
    expected = []
    for e in events:  # the rule: an agent's line unchanged from its last one is not shown
        key = (e.agent, e.phase, e.next_phase)
        if last.get(key) != e.summary:
            expected.append(f"[{e.agent}] {e.summary}")
        last[key] = e.summary
    assert [ln[ln.index("["):] for ln in shown] == expected
    assert len(shown) == len(expected) < len(events)

    assert cli(["run", "--out", str(tmp_path / "b"), "-q"]) == 0
    quiet = capsys.readouterr().out.splitlines()
    assert not any(ln.startswith("t=") for ln in quiet)
    assert quiet[0].startswith("instruction: ") and any(ln.startswith("outcome: ")
                                                        for ln in quiet)


def test_run_takes_suite_and_seed(tmp_path, capsys) -> None:
    out = tmp_path / "run"
    assert cli(["run", "--suite", "babyai:BabyAI-GoToLocal-v0", "--seed", "4",
                "--out", str(out)]) == 0
    capsys.readouterr()
    manifest = RunManifest.model_validate_json((out / "run.json").read_text())
    assert manifest.config.suite == "babyai:BabyAI-GoToLocal-v0"
    assert manifest.seeds == [4] and manifest.config.seed_offset == 4
    result = EpisodeResult.model_validate_json((out / "episodes.jsonl").read_text())
    assert result.seed == 4


def test_run_json_holds_no_environment_secrets(tmp_path, capsys, monkeypatch) -> None:
    for key, value in SECRETS.items():
        monkeypatch.setenv(key, value)
    out = tmp_path / "run"
    assert cli(["run", "--out", str(out)]) == 0
    captured = capsys.readouterr()
    files = [p for p in out.rglob("*") if p.is_file()]
    assert {p.name for p in files} >= {"run.json", "episodes.jsonl", "summary.json"}
    for path in files:
        data = path.read_bytes()
        for value in SECRETS.values():
            assert value.encode() not in data, path
    for value in SECRETS.values():
        assert value not in captured.out and value not in captured.err


# --------------------------------------------------------------------------- eval


def test_eval_json_last_line(tmp_path, capsys) -> None:
    out = tmp_path / "eval"
    code = cli(["eval", "--suite", "chain-3", "--episodes", "2", "--json", "--out", str(out)])
    assert code == 0
    stdout = capsys.readouterr().out
    last = stdout.rstrip("\n").splitlines()[-1]
    data = json.loads(last)
    assert isinstance(data, dict) and set(data) == METRIC_KEYS
    assert data["suite"] == "chain-3" and data["episodes"] == 2 and data["seed_offset"] == 0
    for key in ("SR", "OSR", "SPL", "KPA"):
        assert data[key] is not None and 0.0 <= data[key] <= 1.0, key
    for key in ("EDR", "RA", "RSR", "MRA"):  # None: not measured / empty denominator
        assert data[key] is None or 0.0 <= data[key] <= 1.0, key
    assert data["NL"] > 0 and data["NE"] >= 0 and data["wall_s"] >= 0
    assert data["llm_calls_per_step"] == 0
    assert (data["prompt_tokens"], data["completion_tokens"], data["cost_usd"]) == (0, 0, 0)
    # the table comes first, and the same numbers are in summary.json
    assert "SR %" in stdout and "chain-3 (full)" in stdout
    summary = json.loads((out / "summary.json").read_text())
    assert {k: summary[k] for k in METRIC_KEYS - {"suite", "seed_offset"}} == {
        k: data[k] for k in METRIC_KEYS - {"suite", "seed_offset"}}
    assert len((out / "episodes.jsonl").read_text().splitlines()) == 2


def test_eval_without_json_prints_no_json(tmp_path, capsys) -> None:
    out = tmp_path / "eval"
    assert cli(["eval", "--suite", "chain-3", "--episodes", "1", "--seed-offset", "2",
                "--out", str(out)]) == 0
    last = capsys.readouterr().out.rstrip("\n").splitlines()[-1]
    assert last == f"run directory: {out}"
    assert RunManifest.model_validate_json((out / "run.json").read_text()).seeds == [2]


def test_suites_lists_the_registry(capsys) -> None:
    assert cli(["suites"]) == 0
    stdout = capsys.readouterr().out
    for name in ("babyai-gotoseq", "chain-3", "chain-5", "babyai:<env id>"):
        assert name in stdout


# --------------------------------------------------------------------------- errors


def write(path: Path, text: str | bytes) -> str:
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text)
    return str(path)


ERRORS = {
    "unknown suite (eval)": lambda d: ["eval", "--suite", "nope", "--episodes", "1"],
    "unknown suite (run)": lambda d: ["run", "--suite", "nope"],
    "unknown babyai level": lambda d: ["run", "--suite", "babyai:BabyAI-Nope-v0"],
    "unsupported level": lambda d: ["eval", "--suite", "babyai:BabyAI-Pickup-v0",
                                    "--episodes", "1"],
    "negative seed": lambda d: ["run", "--seed", "-1"],
    "negative seed offset": lambda d: ["eval", "--suite", "chain-3", "--episodes", "1",
                                       "--seed-offset", "-3"],
    "non-numeric seed": lambda d: ["run", "--seed", "one"],
    "non-numeric episodes": lambda d: ["eval", "--suite", "chain-3", "--episodes", "abc"],
    "negative episodes": lambda d: ["eval", "--suite", "chain-3", "--episodes", "-2"],
    "fractional episodes": lambda d: ["eval", "--suite", "chain-3", "--episodes", "1.5"],
    "missing config file": lambda d: ["run", "--config", str(d / "missing.toml")],
    "config is a directory": lambda d: ["run", "--config", str(d)],
    "invalid TOML": lambda d: ["run", "--config", write(d / "bad.toml", "suite = \n")],
    "unclosed TOML table": lambda d: ["eval", "--suite", "chain-3", "--episodes", "1",
                                      "--config", write(d / "bad.toml", "[master\n")],
    "negative seed in config": lambda d: ["run", "--config",
                                          write(d / "c.toml", "seed_offset = -1\n")],
    "wrong type in config": lambda d: ["run", "--config",
                                       write(d / "c.toml", '[master]\nmax_steps_base = "x"\n')],
    "unknown config key": lambda d: ["run", "--config", write(d / "c.toml", "colour = 1\n")],
    "unknown suite in config": lambda d: ["run", "--config", write(d / "c.toml",
                                                                   'suite = "nope"\n')],
    "unknown ablation": lambda d: ["eval", "--suite", "chain-3", "--episodes", "1",
                                   "--ablation", "nope"],
    "unknown ablation in config": lambda d: ["run", "--config",
                                             write(d / "c.toml", 'ablation = "nope"\n')],
    "unknown structured mode": lambda d: ["run", "--llm", "mirror", "--structured-mode", "x"],
    "non-positive LLM timeout": lambda d: ["run", "--llm", "mirror", "--llm-timeout", "0"],
    "unknown LLM role in config": lambda d: ["run", "--config", write(
        d / "c.toml", '[llm]\nbase_url = "mirror"\n[llm.roles.pilot]\nmodel = "m"\n')],
    "overlapping objects in a scene file": lambda d: [
        "run", "--suite", f"scene:{EXAMPLES / 'broken_overlap.toml'}"],
    "unknown category in a scene file": lambda d: [
        "eval", "--suite", f"scene:{EXAMPLES / 'broken_unknown_category.toml'}",
        "--episodes", "1"],
    "unreachable target in a scene file": lambda d: [
        "run", "--suite", f"scene:{EXAMPLES / 'broken_unreachable.toml'}"],
    "a scene file that does not exist": lambda d: ["run", "--suite", "scene:/nope.toml"],
    "unknown command": lambda d: ["fly"],
    "no command": lambda d: [],
    "eval without episodes": lambda d: ["eval", "--suite", "chain-3"],
}


def assert_one_line_error(code: int, captured: pytest.CaptureResult[str]) -> str:
    assert code == 2
    assert "Traceback" not in captured.err and "Traceback" not in captured.out
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("maconav")
    return lines[0]


@pytest.mark.parametrize("case", sorted(ERRORS))
def test_errors_exit_2_with_one_line_on_stderr(case, tmp_path, capsys) -> None:
    out = tmp_path / "out"
    argv = ERRORS[case](tmp_path)
    if argv and argv[0] in ("run", "eval"):
        argv = [*argv, "--out", str(out)]
    line = assert_one_line_error(cli(argv), capsys.readouterr())
    assert "error" in line
    assert not out.exists(), "nothing is written before the configuration is valid"


def test_negative_seed_offset_from_the_environment(tmp_path, capsys, monkeypatch) -> None:
    monkeypatch.setenv("MACONAV_SEED_OFFSET", "-1")
    line = assert_one_line_error(cli(["run", "--out", str(tmp_path / "o")]),
                                 capsys.readouterr())
    assert "seed_offset" in line


def test_a_config_file_that_is_not_utf8_is_a_one_line_error(tmp_path, capsys) -> None:
    config = write(tmp_path / "latin1.toml", 'suite = "caf\xe9"\n'.encode("latin-1"))
    try:
        code = cli(["run", "--config", config, "--out", str(tmp_path / "o")])
    except UnicodeDecodeError:
        code = 1
    assert_one_line_error(code, capsys.readouterr())


def test_another_config_into_the_same_directory(tmp_path, capsys) -> None:
    out = tmp_path / "eval"
    assert cli(["eval", "--suite", "chain-3", "--episodes", "1", "--out", str(out)]) == 0
    capsys.readouterr()
    code = cli(["eval", "--suite", "chain-3", "--episodes", "2", "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 2 and "Traceback" not in captured.err
    # the progress bar is already drawn when the run directory is checked: only the last
    # line is the error
    last = re.split(r"[\r\n]+", captured.err.strip())[-1]
    assert last.startswith("maconav: error: ") and "another config" in last
    assert len((out / "episodes.jsonl").read_text().splitlines()) == 1


# --------------------------------------------------------------------------- LLM flags


def test_eval_with_the_mirror_backend_counts_calls_and_tokens(tmp_path, capsys,
                                                              monkeypatch) -> None:
    monkeypatch.setenv("MACONAV_API_KEY", "sk-cli-mirror-secret")
    out = tmp_path / "mirror"
    code = cli(["eval", "--suite", "chain-3", "--episodes", "1", "--llm", "mirror",
                "--llm-schedule", "economy", "--json", "--out", str(out)])
    assert code == 0
    stdout = capsys.readouterr().out
    data = json.loads(stdout.strip().splitlines()[-1])
    assert 0 < data["llm_calls_per_step"] < 1.5  # economy: well under one call per step
    assert data["prompt_tokens"] > 0 and data["completion_tokens"] > 0
    assert "LLM: " in stdout and "skipped" in stdout
    manifest = RunManifest.model_validate_json((out / "run.json").read_text())
    assert manifest.backends["executor"] == "llm mirror (mirror)"
    assert manifest.config.llm.schedule == "economy"
    for path in out.rglob("*"):
        if path.is_file():
            assert "sk-cli-mirror-secret" not in path.read_text(), path
    calls = (out / "traces" / "episode-00000.calls.jsonl").read_text().splitlines()
    assert {json.loads(line)["role"] for line in calls} >= {"planner", "observer", "executor"}


def test_the_api_key_is_not_a_config_field(tmp_path, capsys, monkeypatch) -> None:
    monkeypatch.setenv("MACONAV_API_KEY", "sk-not-a-field")
    monkeypatch.setenv("MACONAV_ALLOW_NETWORK", "1")
    assert cli(["run", "--out", str(tmp_path / "r")]) == 0


def test_a_cassette_miss_in_replay_is_a_one_line_error_that_says_how_to_record(
        tmp_path, capsys) -> None:
    empty = write(tmp_path / "empty.jsonl", "")
    code = cli(["run", "--llm", "mirror", "--cassette", empty, "--cassette-mode", "replay",
                "--out", str(tmp_path / "r")])
    captured = capsys.readouterr()  # the one episode raised: exit 3, one line
    assert code == 3 and "Traceback" not in captured.err
    (line,) = captured.err.strip().splitlines()
    assert line.startswith("nothing ran: episode 0 (seed 0) raised")
    assert "no recorded reply" in line and "'record' or 'auto'" in line


def test_the_indoor_suites_are_listed_and_run(tmp_path, capsys) -> None:
    assert cli(["suites"]) == 0
    listed = capsys.readouterr().out
    for name in ("indoor-office", "indoor-lab", "indoor-home", "indoor-gym", "indoor-mixed",
                 "scene:PATH"):
        assert name in listed
    scene = f"scene:{EXAMPLES / 'my_lab.toml'}"
    assert cli(["eval", "--suite", scene, "--episodes", "1", "--json",
                "--out", str(tmp_path / "lab")]) == 0
    data = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert data["suite"] == scene and data["episodes"] == 1
