"""Run episodes of a suite, judge them, and write the run directory.

``runs/<run_id>/`` holds ``run.json`` (config, versions, git sha, seeds,
backends: never secrets), ``episodes.jsonl`` (one flushed line per episode),
``traces/<episode>.jsonl`` (every phase transition) and ``summary.json``.
Re-running into the same directory with the same config skips finished episodes.
One episode is :func:`maconav.eval.episode.run_episode` (importable from here too).
"""

from __future__ import annotations

import json
import platform
import re
import subprocess
from collections.abc import Callable, Mapping, Sequence
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path

from pydantic import Field

from maconav.config import RunConfig
from maconav.eval import episode
from maconav.eval.ablation_rows import get_ablation
from maconav.eval.backends import BackendName, check_parallel, make_backend
from maconav.eval.episode import (
    EpisodeFailure,
    EpisodeOutput,
    EpisodeResult,
    OracleViolation,
    Timing,
    episode_output,
    frozen_bank,
    run_episode,
)
from maconav.eval.llm_runtime import LLMRuntime, llm_runtime
from maconav.eval.metrics import SuiteMetrics, suite_metrics
from maconav.eval.preflight import RunError, preflight
from maconav.robots.base import Robot
from maconav.robots.proxy import RobotProxy
from maconav.tasks.suites import get_suite
from maconav.types import CallRecord, EpisodeRecord, Model, TraceEvent, Usage

__all__ = [
    "EpisodeFailure", "EpisodeOutput", "EpisodeResult", "OracleViolation", "RunError",
    "RunManifest", "RunWriter", "Timing", "compare_runs", "default_run_dir",
    "episode_instruction", "episode_output", "frozen_bank", "latest_run", "metrics_json",
    "metrics_record", "run_episode", "run_on_robot", "run_suite",
]


class RunManifest(Model):
    run_id: str
    created: str
    config: RunConfig
    seeds: list[int]
    versions: dict[str, str]
    git_sha: str | None
    backends: dict[str, str]
    platform: str = Field(default_factory=platform.platform)


def episode_instruction(config: RunConfig, index: int) -> str:
    """The instruction episode ``index`` of ``config.suite`` will give (its seed's mission)."""
    with get_suite(config.suite).make_robot(config.seed_offset + index) as robot:
        robot.reset()
        return str(robot.env.mission)


def run_on_robot(config: RunConfig, robot: Robot, instruction: str,
                 on_event: Callable[[TraceEvent], None] | None = None,
                 flight: Path | None = None) -> EpisodeRecord:
    """One episode of ``config.ablation``'s stack (LLM roles included) on any Robot, e.g.
    a real base: no suite, no judge, so no metrics; the record and the trace only.
    ``flight``: write the MCAP flight record there (:mod:`maconav.robots.recorder`)."""
    if flight is not None:
        from maconav.robots.recorder import FlightRecorder, RecordingRobot

        recorder = FlightRecorder(flight)
        try:
            with RecordingRobot(robot, recorder) as recording:
                def both(event: TraceEvent) -> None:
                    recorder.trace(event)
                    if on_event is not None:
                        on_event(event)

                record = run_on_robot(config, recording, instruction, both)
                recorder.episode(record)
                return record
        finally:
            recorder.close()
    get_ablation(config.ablation).check_agents_option(config)
    runtime = llm_runtime(config.llm)
    try:
        if runtime is not None and config.llm.check_servers:
            runtime.check()
        master = get_ablation(config.ablation).master_for(config, robot.step_m,
                                                          runtime=runtime)
        robot.reset()
        return master.run_episode(RobotProxy.of(robot), instruction, on_event=on_event)
    finally:
        if runtime is not None:
            runtime.close()


def _versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for name in ("maconav", "minigrid", "gymnasium", "numpy", "pydantic", "networkx"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def _git_sha() -> str | None:
    try:
        done = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                              cwd=Path(__file__).parent, timeout=5, check=False)
    except (OSError, subprocess.TimeoutExpired):
        return None
    if done.returncode != 0:
        return None
    return done.stdout.strip() or None


def default_run_dir(config: RunConfig, root: str | Path = "runs") -> Path:
    stamp = datetime.now(timezone.utc).strftime("%Y%m%d-%H%M%S")
    suite = re.sub(r"[^A-Za-z0-9.-]+", "_", config.suite)  # scene:PATH has slashes
    return Path(root) / f"{stamp}-{suite}-{config.ablation}"


def latest_run(config: RunConfig, root: str | Path = "runs") -> Path | None:
    """The most recently created run directory under ``root`` whose manifest holds
    ``config`` (the one a rerun of the same command resumes), or None."""
    found: list[tuple[str, Path]] = []
    for manifest_path in Path(root).glob("*/run.json"):
        try:
            manifest = RunManifest.model_validate_json(manifest_path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue  # not a run of this maconav: not a candidate
        if manifest.config == config:
            found.append((manifest.created, manifest_path.parent))
    return max(found)[1] if found else None


class RunWriter:
    """Owns a run directory: manifest, flushed episode lines, traces, summary."""

    def __init__(self, out: Path, config: RunConfig,
                 llm_backends: dict[str, str] | None = None,
                 custom: dict[str, str] | None = None) -> None:
        self.out = out
        self.config = config
        self.episodes_path = out / "episodes.jsonl"
        self.errors_path = out / "errors.jsonl"
        manifest_path = out / "run.json"
        if manifest_path.exists():
            try:
                old = RunManifest.model_validate_json(manifest_path.read_text(encoding="utf-8"))
            except (ValueError, UnicodeDecodeError):
                raise RunError(f"{manifest_path} is not a maconav run manifest") from None
            if old.config != config:
                raise RunError(f"{out} holds a run with another config; use a new --out")
        else:
            manifest = RunManifest(
                run_id=out.name, created=datetime.now(timezone.utc).isoformat(), config=config,
                seeds=get_suite(config.suite).seeds(config.episodes, config.seed_offset),
                versions=_versions(), git_sha=_git_sha(),
                backends={**get_ablation(config.ablation).backends, **(llm_backends or {}),
                          **(custom or {})},
            )
            manifest_path.write_text(manifest.model_dump_json(indent=2))
        (out / "traces").mkdir(exist_ok=True)
        # errors.jsonl names the failures of the latest attempt: this one retries them all
        self.errors_path.unlink(missing_ok=True)

    def finished(self) -> dict[int, EpisodeResult]:
        if not self.episodes_path.exists():
            return {}
        text = self.episodes_path.read_text(encoding="utf-8")
        lines = text.splitlines()
        done: dict[int, EpisodeResult] = {}
        kept: list[str] = []
        for n, line in enumerate(lines, 1):
            if not line.strip():
                continue
            try:
                result = EpisodeResult.model_validate_json(line)
            except ValueError:
                if n == len(lines):  # cut by a crash mid-write: drop it; the episode reruns
                    continue
                raise RunError(f"{self.episodes_path}:{n} is not an episode record") from None
            done[result.index] = result
            kept.append(line)
        clean = "".join(line + "\n" for line in kept)
        if clean != text:  # a dropped partial line, or a last record without its newline
            self.episodes_path.write_text(clean, encoding="utf-8")
        return done

    def trace_file(self, index: int) -> Path:
        return self.out / "traces" / f"episode-{index:05d}.jsonl"

    def map_file(self, index: int) -> Path:
        """The agents' final GeoTopoMap, node-link JSON (absent for baselines)."""
        return self.out / "traces" / f"episode-{index:05d}.map.json"

    def calls_file(self, index: int) -> Path:
        """The episode's LLM call records, one per line (absent without LLM calls)."""
        return self.out / "traces" / f"episode-{index:05d}.calls.jsonl"

    def append(self, result: EpisodeResult) -> None:
        with self.episodes_path.open("a", encoding="utf-8") as fh:
            fh.write(result.model_dump_json() + "\n")
            fh.flush()

    def write(self, output: EpisodeOutput) -> None:
        """An episode's trace files, then its line: a result, or a failure in
        errors.jsonl."""
        if output.failure is not None:
            with self.errors_path.open("a", encoding="utf-8") as fh:
                fh.write(output.failure.model_dump_json() + "\n")
            return
        assert output.result is not None
        self.trace_file(output.index).write_text(output.trace, encoding="utf-8")
        if output.calls:
            self.calls_file(output.index).write_text(output.calls, encoding="utf-8")
        if output.map:
            self.map_file(output.index).write_text(output.map, encoding="utf-8")
        self.append(output.result)

    def summary(self, metrics: SuiteMetrics) -> None:
        (self.out / "summary.json").write_text(metrics.model_dump_json(indent=2))


def run_suite(
    config: RunConfig,
    out: Path | None = None,
    progress: Callable[[EpisodeResult], None] | None = None,
    on_event: Callable[[int, TraceEvent], None] | None = None,
    workers: int = 1,
    backend: BackendName = "local",
    address: str | None = None,
    on_failure: Callable[[EpisodeFailure], None] | None = None,
) -> tuple[SuiteMetrics, list[EpisodeResult]]:
    """Run ``config.episodes`` episodes (resuming into ``out`` if given) and aggregate.

    ``workers`` processes (or Ray tasks with ``backend="ray"``, on the cluster at
    ``address`` or a local instance) run them; each finished episode is one flushed line
    of ``episodes.jsonl`` as it arrives. An episode that raises is recorded in
    ``errors.jsonl`` and left out of the metrics; a resumed run tries it again.
    ``on_event`` (live trace events) needs the in-process backend.
    """
    preflight(config, out)  # fail fast: nothing but the run directory is made
    check_parallel(config, workers, backend)
    custom = get_ablation(config.ablation).check_agents_option(config)
    runtime = llm_runtime(get_ablation(config.ablation).llm_config(config.llm))
    parallel = workers > 1 or backend != "local"
    if parallel and on_event is not None:
        raise RunError("live trace events need --workers 1 and the local backend")
    runner = None
    try:
        writer = RunWriter(out, config, runtime.describe() if runtime else None, custom) \
            if out is not None else None
        done = writer.finished() if writer else {}
        todo = [i for i in range(config.episodes) if i not in done]
        if on_event is not None:
            results = dict(done)
            for index in todo:
                try:
                    results[index] = _run_and_write(config, index, writer, runtime, on_event)
                except Exception as exc:  # an episode's failure is data, as in the backends
                    failed = EpisodeFailure.of(config, index, exc)
                    if writer is not None:
                        writer.write(EpisodeOutput(index, None, failed))
                    if on_failure is not None:
                        on_failure(failed)
                    continue
                if progress is not None:
                    progress(results[index])
        else:
            results = dict(done)
            for result in done.values():
                if progress is not None:
                    progress(result)
            runner = make_backend(backend, workers, runtime, address)
            for output in runner.run(config, todo):
                if writer is not None:
                    writer.write(output)
                if output.failure is not None:
                    if on_failure is not None:
                        on_failure(output.failure)
                    continue
                assert output.result is not None
                results[output.index] = output.result
                if progress is not None:
                    progress(output.result)
    finally:
        if runner is not None:
            runner.close()
        if runtime is not None:
            runtime.close()
    ordered = [results[i] for i in sorted(results)]
    metrics = suite_metrics([r.metrics for r in ordered])
    if writer is not None:
        writer.summary(metrics)
    return metrics, ordered


def _run_and_write(config: RunConfig, index: int, writer: RunWriter | None,
                   runtime: LLMRuntime | None,
                   on_event: Callable[[int, TraceEvent], None]) -> EpisodeResult:
    """One episode in this process with live events (``maconav run``)."""
    trace: list[TraceEvent] = []
    calls: list[CallRecord] = []

    def collect(event: TraceEvent) -> None:
        trace.append(event)
        on_event(index, event)

    records: list[EpisodeRecord] = []
    result = episode.run_episode(config, index, on_event=collect, runtime=runtime,
                                 on_calls=calls.extend, on_record=records.append)
    if writer is not None:
        writer.write(episode_output(index, result, trace, calls, records[0]))
    return result


def llm_by_role(results: Sequence[EpisodeResult]) -> dict[str, Usage]:
    """The run's LLM use per role, summed over its episodes."""
    out: dict[str, Usage] = {}
    for result in results:
        for role, usage in result.llm.items():
            out[role] = out.get(role, Usage()) + usage
    return out


def metrics_record(config: RunConfig, metrics: SuiteMetrics,
                   llm: Mapping[str, Usage] | None = None) -> dict[str, object]:
    """The object of ``maconav eval --json``: suite, episodes, seed offset and metrics;
    with ``llm`` (:func:`llm_by_role`), each role's calls, re-asks, ungrounded answers
    (``rejected``), fall-backs, guarded subtasks and calls answered while offline."""
    keys = ["NL", "NE", "SR", "OSR", "SPL", "KPA", "EDR", "RA", "RSR", "MRA", "hit_rate",
            "collisions", "llm_calls_per_step", "prompt_tokens", "completion_tokens",
            "cost_usd", "wall_s", "mission_s", "view_turns", "panoramas_per_action",
            "room_accuracy"]
    data: dict[str, object] = {"suite": config.suite, "episodes": metrics.episodes,
                               "seed_offset": config.seed_offset}
    dumped = metrics.model_dump()
    data.update({k: dumped[k] for k in keys})
    if llm:
        data["llm"] = {role: usage.model_dump(include={
            "calls", "reasks", "rejected", "fallbacks", "guarded", "offline", "cached"})
            for role, usage in llm.items()}
    return data


def metrics_json(config: RunConfig, metrics: SuiteMetrics,
                 llm: Mapping[str, Usage] | None = None) -> str:
    """The one-line JSON object of ``maconav eval --json``."""
    return json.dumps(metrics_record(config, metrics, llm))


def compare_runs(a: Path, b: Path) -> list[str]:
    """Differences between two run directories' episodes, timings ignored ([] = identical)."""
    left, right = _load_deterministic(a), _load_deterministic(b)
    diffs = [f"episode {i} only in {a if i in left else b}"
             for i in sorted(left.keys() ^ right.keys())]
    for i in sorted(left.keys() & right.keys()):
        if left[i] != right[i]:
            keys = [k for k in left[i] if left[i][k] != right[i].get(k)]
            diffs.append(f"episode {i} differs in {', '.join(keys)}")
    return diffs


def _load_deterministic(run_dir: Path) -> dict[int, dict[str, object]]:
    file = run_dir / "episodes.jsonl"
    if not file.exists():
        raise RunError(f"{run_dir} has no episodes.jsonl")
    results = [EpisodeResult.model_validate_json(line)
               for line in file.read_text(encoding="utf-8").splitlines() if line.strip()]
    return {r.index: r.deterministic() for r in results}
