"""Run episodes of a suite, judge them, and write the run directory.

``runs/<run_id>/`` holds ``run.json`` (config, versions, git sha, seeds,
backends: never secrets), ``episodes.jsonl`` (one flushed line per episode),
``traces/<episode>.jsonl`` (every phase transition) and ``summary.json``.
Re-running into the same directory with the same config skips finished episodes.

>>> from maconav.config import RunConfig
>>> result = run_episode(RunConfig(suite="chain-3"), index=0)
>>> result.metrics.success, result.metrics.NL >= result.oracle_actions
(True, True)
"""

from __future__ import annotations

import json
import platform
import re
import subprocess
import time
from collections.abc import Callable
from contextlib import closing
from dataclasses import dataclass
from datetime import datetime, timezone
from functools import cache
from importlib import metadata
from pathlib import Path

from pydantic import Field

from maconav.config import RunConfig
from maconav.eval.ablations import encoder, get_ablation
from maconav.eval.llm_runtime import LLMRuntime, llm_runtime
from maconav.eval.metrics import EpisodeMetrics, SuiteMetrics, episode_metrics, suite_metrics
from maconav.eval.reflection import reflection_counts
from maconav.eval.room_accuracy import room_accuracy
from maconav.experience import ExperienceBank
from maconav.robots.base import Robot
from maconav.tasks.oracle import shortest_plan
from maconav.tasks.suites import get_suite
from maconav.types import CallRecord, EpisodeRecord, Model, TraceEvent, Usage


class RunError(RuntimeError):
    """A run directory that cannot be used (another config, unreadable lines)."""


class Timing(Model):
    """Wall-clock split of one episode; excluded from determinism comparisons."""

    env_s: float
    agents_s: float
    total_s: float


class EpisodeResult(Model):
    """One line of episodes.jsonl."""

    suite: str
    index: int
    seed: int
    instruction: str
    plan: list[str]
    final_phase: str
    reason: str
    actions: list[str]
    oracle_actions: int
    view_turns: int
    metrics: EpisodeMetrics
    timing: Timing
    llm: dict[str, Usage] = Field(default_factory=dict, description="LLM use by role")

    def deterministic(self) -> dict[str, object]:
        """Everything but the timings: equal across reruns of the same config and seed."""
        data = self.model_dump(mode="json", exclude={"timing"})
        data["metrics"].pop("wall_s", None)
        for usage in data["llm"].values():
            usage.pop("latency_s", None)
        return data


class EpisodeFailure(Model):
    """An episode that raised instead of finishing: one line of errors.jsonl."""

    suite: str
    index: int
    seed: int
    error: str
    where: str = ""


@dataclass
class EpisodeOutput:
    """What one episode produced: its result (or failure) and its trace files' text."""

    index: int
    result: EpisodeResult | None
    failure: EpisodeFailure | None = None
    trace: str = ""
    calls: str = ""
    map: str = ""
    """the agents' final map as node-link JSON (Master rows), for reports"""


class RunManifest(Model):
    run_id: str
    created: str
    config: RunConfig
    seeds: list[int]
    versions: dict[str, str]
    git_sha: str | None
    backends: dict[str, str]
    platform: str = Field(default_factory=platform.platform)


@cache
def frozen_bank(path: Path, encoder_name: str) -> ExperienceBank:
    """The stored bank at ``path``, opened read-only once per process (``config.bank``)."""
    return ExperienceBank.open(path, encoder(encoder_name), create=False, read_only=True)


class OracleViolation(AssertionError):
    """An agent succeeded in fewer actions than the oracle's minimum: the oracle is wrong."""


def run_episode(
    config: RunConfig,
    index: int,
    on_event: Callable[[TraceEvent], None] | None = None,
    bank: ExperienceBank | None = None,
    writable: bool = True,
    runtime: LLMRuntime | None = None,
    on_calls: Callable[[list[CallRecord]], None] | None = None,
    on_record: Callable[[EpisodeRecord], None] | None = None,
) -> EpisodeResult:
    """Run episode ``index`` of ``config.suite`` (seed = seed_offset + index) and judge it.

    ``bank`` carries experience across episodes (a fresh empty bank otherwise);
    ``writable=False`` keeps this episode's post-mortem out of it. ``runtime`` holds
    the run's LLM backends (built from ``config.llm`` for this episode alone if None);
    ``on_calls`` receives the episode's LLM call records, ``on_record`` the agents'
    whole record (steps, trace, and the map graph in ``extra["map"]`` for the Master).
    """
    if runtime is None:
        own = llm_runtime(get_ablation(config.ablation).llm_config(config.llm))
        if own is not None:
            with closing(own):
                return run_episode(config, index, on_event, bank, writable, own, on_calls,
                                   on_record)
    suite = get_suite(config.suite)
    seed = config.seed_offset + index
    if bank is None and config.bank is not None:
        bank, writable = frozen_bank(config.bank, config.encoder), False
    navigator = get_ablation(config.ablation).navigator_for(
        config, suite.cell_size, bank=bank, writable=writable, runtime=runtime)
    started = time.perf_counter()
    with suite.make_robot(seed, include_rgb=runtime is not None and config.llm.vision,
                          repeat=config.repeat) as robot:
        robot.reset()
        judge = robot.judge
        judge.oracle_actions = len(shortest_plan(judge))
        record = navigator.run_episode(robot, robot.env.mission, on_event=on_event)
        report = judge.report()
        reflection = reflection_counts(record, judge)
        rooms = room_accuracy(judge, record.extra.get("rooms"))
    total = time.perf_counter() - started
    usage = record.usage
    metrics = episode_metrics(report, radius=config.radius_m, wall_s=total,
                              llm_calls=usage.calls, prompt_tokens=usage.prompt_tokens,
                              completion_tokens=usage.completion_tokens,
                              cost_usd=usage.cost_usd, reflection=reflection, rooms=rooms)
    if on_calls is not None:
        on_calls(record.calls)
    if on_record is not None:
        on_record(record)
    if metrics.success and metrics.NL < judge.oracle_actions:
        raise OracleViolation(f"seed {seed}: success in {metrics.NL} < L* = "
                              f"{judge.oracle_actions} actions")
    plan = [s.landmark.phrase() for s in record.plan.subtasks] if record.plan else []
    return EpisodeResult(
        suite=config.suite, index=index, seed=seed, instruction=record.instruction, plan=plan,
        final_phase=record.final_phase, reason=record.reason, actions=report.actions,
        oracle_actions=judge.oracle_actions, view_turns=record.view_turns, metrics=metrics,
        timing=Timing(env_s=record.wall_env_s, agents_s=record.wall_agents_s, total_s=total),
        llm={role: runtime.ledger.totals([c for c in record.calls if c.role == role])
             for role in sorted({c.role for c in record.calls})} if runtime else {},
    )


def run_on_robot(config: RunConfig, robot: Robot, instruction: str,
                 on_event: Callable[[TraceEvent], None] | None = None) -> EpisodeRecord:
    """One episode of ``config.ablation``'s stack (LLM roles included) on any Robot, e.g.
    a real base: no suite, no judge, so no metrics; the record and the trace only."""
    master = get_ablation(config.ablation).build(config, robot.step_m)
    runtime = llm_runtime(config.llm)
    try:
        if runtime is not None:
            runtime.install(master)
        robot.reset()
        return master.run_episode(robot, instruction, on_event=on_event)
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


class RunWriter:
    """Owns a run directory: manifest, flushed episode lines, traces, summary."""

    def __init__(self, out: Path, config: RunConfig,
                 llm_backends: dict[str, str] | None = None) -> None:
        self.out = out
        self.config = config
        self.episodes_path = out / "episodes.jsonl"
        self.errors_path = out / "errors.jsonl"
        (out / "traces").mkdir(parents=True, exist_ok=True)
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
                backends={**get_ablation(config.ablation).backends, **(llm_backends or {})},
            )
            manifest_path.write_text(manifest.model_dump_json(indent=2))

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


def episode_output(index: int, result: EpisodeResult, trace: list[TraceEvent],
                   calls: list[CallRecord], record: EpisodeRecord) -> EpisodeOutput:
    """What the run directory keeps of a finished episode."""
    graph = record.extra.get("map")
    return EpisodeOutput(index, result, None,
                         "".join(e.model_dump_json() + "\n" for e in trace),
                         "".join(c.model_dump_json() + "\n" for c in calls),
                         json.dumps(graph) if graph is not None else "")


def run_suite(
    config: RunConfig,
    out: Path | None = None,
    progress: Callable[[EpisodeResult], None] | None = None,
    on_event: Callable[[int, TraceEvent], None] | None = None,
    workers: int = 1,
    backend: str = "local",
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
    # the backends run episodes with this module's run_episode: imported here, not above
    from maconav.eval.backends import check_parallel, make_backend

    check_parallel(config, workers, backend)  # fail fast, before any file is written
    runtime = llm_runtime(get_ablation(config.ablation).llm_config(config.llm))
    parallel = workers > 1 or backend != "local"
    if parallel and on_event is not None:
        raise RunError("live trace events need --workers 1 and the local backend")
    runner = None
    try:
        writer = RunWriter(out, config, runtime.describe() if runtime else None) \
            if out is not None else None
        done = writer.finished() if writer else {}
        todo = [i for i in range(config.episodes) if i not in done]
        if on_event is not None:
            results = dict(done)
            for index in todo:
                results[index] = _run_and_write(config, index, writer, runtime, on_event)
                if progress is not None:
                    progress(results[index])
        else:
            results = dict(done)
            for result in done.values():
                if progress is not None:
                    progress(result)
            runner = make_backend(backend, workers, runtime, address)  # type: ignore[arg-type]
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
    result = run_episode(config, index, on_event=collect, runtime=runtime,
                         on_calls=calls.extend, on_record=records.append)
    if writer is not None:
        writer.write(episode_output(index, result, trace, calls, records[0]))
    return result


def metrics_record(config: RunConfig, metrics: SuiteMetrics) -> dict[str, object]:
    """The object of ``maconav eval --json``: suite, episodes, seed offset and metrics."""
    keys = ["NL", "NE", "SR", "OSR", "SPL", "KPA", "EDR", "RA", "RSR", "MRA", "hit_rate",
            "collisions", "llm_calls_per_step", "prompt_tokens", "completion_tokens",
            "cost_usd", "wall_s", "room_accuracy"]
    data: dict[str, object] = {"suite": config.suite, "episodes": metrics.episodes,
                               "seed_offset": config.seed_offset}
    dumped = metrics.model_dump()
    data.update({k: dumped[k] for k in keys})
    return data


def metrics_json(config: RunConfig, metrics: SuiteMetrics) -> str:
    """The one-line JSON object of ``maconav eval --json``."""
    return json.dumps(metrics_record(config, metrics))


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
