"""Where a run's episodes execute: in this process, in local worker processes, or on a
Ray cluster. Every backend runs the same function, :func:`run_one`, on (config, index)
and yields its outputs as they finish; the driver writes them, so results are identical
whatever runs them (each episode depends on its config and seed alone).

An episode that raises does not stop the run: its output is an :class:`EpisodeFailure`
naming the error, written to ``errors.jsonl``, and a resumed run tries it again.

>>> from maconav.config import RunConfig
>>> out = run_one(RunConfig(suite="chain-3"), 0)
>>> out.result.metrics.success, out.trace.count("\\n") > 10
(True, True)
"""

from __future__ import annotations

import atexit
import multiprocessing
import os
import sys
from collections.abc import Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Literal, Protocol

from maconav.config import RunConfig
from maconav.eval import episode
from maconav.eval.ablation_rows import get_ablation
from maconav.eval.episode import EpisodeFailure, EpisodeOutput, episode_output
from maconav.eval.llm_runtime import LLMRuntime, llm_runtime
from maconav.eval.preflight import RunError
from maconav.llm.errors import LLMRunError
from maconav.tasks.suites import get_suite
from maconav.types import CallRecord, EpisodeRecord, TraceEvent

BackendName = Literal["local", "ray"]


_RUNTIMES: dict[str, LLMRuntime | None] = {}


def _worker_runtime(config: RunConfig) -> LLMRuntime | None:
    """One LLM runtime per worker process and config (connections span its episodes)."""
    llm = get_ablation(config.ablation).llm_config(config.llm)
    key = llm.model_dump_json()
    if key not in _RUNTIMES:
        runtime = _RUNTIMES[key] = llm_runtime(llm)
        if runtime is not None:
            atexit.register(runtime.close)
    return _RUNTIMES[key]


def run_one(config: RunConfig, index: int, runtime: LLMRuntime | None = None,
            own_runtime: bool = True) -> EpisodeOutput:
    """Run episode ``index``; never raises for an episode's own error.

    ``runtime``: the run's LLM backends when the caller owns them; otherwise (worker
    processes) one is built per process on first use.
    """
    trace: list[TraceEvent] = []
    calls: list[CallRecord] = []
    records: list[EpisodeRecord] = []
    try:
        if runtime is None and own_runtime:
            runtime = _worker_runtime(config)
        result = episode.run_episode(config, index, on_event=trace.append, runtime=runtime,
                                     on_calls=calls.extend, on_record=records.append)
    except LLMRunError:  # the run cannot go on with its models: stop it
        raise
    except Exception as exc:  # an episode's failure is data; the run goes on
        return EpisodeOutput(index, None, EpisodeFailure.of(config, index, exc))
    return episode_output(index, result, trace, calls, records[0])


class EpisodeBackend(Protocol):
    """Runs episodes of one config; yields outputs in completion order."""

    def run(self, config: RunConfig, indices: Sequence[int]) -> Iterator[EpisodeOutput]: ...

    def close(self) -> None: ...


class InProcessBackend:
    """Episodes one after another in this process, with the run's LLM runtime."""

    def __init__(self, runtime: LLMRuntime | None = None) -> None:
        self.runtime = runtime

    def run(self, config: RunConfig, indices: Sequence[int]) -> Iterator[EpisodeOutput]:
        for index in indices:
            yield run_one(config, index, self.runtime, own_runtime=False)

    def close(self) -> None:
        pass


class ProcessPoolBackend:
    """``workers`` local processes (spawned, so nothing of this process leaks in)."""

    def __init__(self, workers: int) -> None:
        if workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        self.workers = workers
        self._pool = ProcessPoolExecutor(max_workers=workers,
                                         mp_context=multiprocessing.get_context("spawn"))

    def run(self, config: RunConfig, indices: Sequence[int]) -> Iterator[EpisodeOutput]:
        pending: set[Future[EpisodeOutput]] = set()
        todo = iter(indices)
        try:
            # keep two episodes queued per worker: enough to stay busy, little to cancel
            for index in todo:
                pending.add(self._pool.submit(run_one, config, index))
                if len(pending) >= 2 * self.workers:
                    break
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for future in done:
                    try:
                        output = future.result()
                    except BrokenProcessPool:
                        raise RunError(
                            "a worker process died (killed, out of memory, or it could not "
                            "import the main module: run scripts from a file, under if "
                            "__name__ == '__main__'); finished episodes are kept, and the "
                            "same command resumes") from None
                    yield output
                    nxt = next(todo, None)
                    if nxt is not None:
                        pending.add(self._pool.submit(run_one, config, nxt))
        finally:
            for future in pending:
                future.cancel()

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


class RayBackend:
    """The same episodes as Ray tasks: on the cluster at ``address``, or on a local Ray
    instance (``workers`` CPUs) when no address is given."""

    def __init__(self, address: str | None = None, workers: int | None = None) -> None:
        try:
            import ray
        except ImportError:
            raise RunError("--backend ray needs Ray: pip install 'maconav[ray]'") from None
        self._ray = ray
        self._started = not ray.is_initialized()
        if self._started:
            options: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False,
                                       "configure_logging": False}
            if address is None:
                # a local instance's workers import what this process can (``--agents``
                # modules in the current directory too); a cluster needs them installed
                options["num_cpus"] = workers
                options["runtime_env"] = {"env_vars": {"PYTHONPATH": os.pathsep.join(
                    [os.getcwd(), *(p for p in sys.path if p)])}}
            ray.init(address=address, **options)
        self._task = ray.remote(num_cpus=1)(run_one)

    def run(self, config: RunConfig, indices: Sequence[int]) -> Iterator[EpisodeOutput]:
        refs = [self._task.remote(config, index) for index in indices]
        try:
            while refs:
                done, refs = self._ray.wait(refs, num_returns=1)
                yield self._ray.get(done[0])
        finally:
            for ref in refs:
                self._ray.cancel(ref, force=True)

    def close(self) -> None:
        if self._started:
            self._ray.shutdown()


def make_backend(name: BackendName, workers: int, runtime: LLMRuntime | None = None,
                 address: str | None = None) -> EpisodeBackend:
    """``local`` with one worker runs in this process (with ``runtime``); more workers
    are processes; ``ray`` is Ray tasks."""
    if name == "ray":
        return RayBackend(address, workers)
    if name != "local":
        raise RunError(f"unknown backend {name!r}: use local or ray")
    return InProcessBackend(runtime) if workers == 1 else ProcessPoolBackend(workers)


def check_parallel(config: RunConfig, workers: int, backend: BackendName) -> None:
    """Refuse what parallel workers cannot share: one cassette file being recorded."""
    get_suite(config.suite)
    if (workers > 1 or backend == "ray") and config.llm.cassette is not None and \
            config.llm.cassette_mode != "replay":
        raise RunError("a cassette is recorded by one process: use --workers 1, or "
                       "--cassette-mode replay")
