"""The paper's protocol: every instruction run K times, reported as per-instruction means
and the spread across repeats.

Repeat ``r`` runs the same episodes (same seeds: same scenes and instructions) with
``RunConfig.repeat = r``, which reseeds the perception noise (repeat 0 is the plain
run), into ``OUT/repeat-<r>``. Rule-based agents are deterministic, so on a suite
without noise the repeats agree exactly. LLM runs sample with decoding seed ``r`` in
repeat ``r`` (``Decoding.seed``; repeat 0 keeps seed 0, so its cassettes replay as a
plain run's), which a server honours when the temperature is above 0.
"""

from __future__ import annotations

import statistics
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from pydantic import Field

from maconav.config import RunConfig
from maconav.eval.metrics import SuiteMetrics
from maconav.eval.runner import EpisodeResult, run_suite
from maconav.types import Model


class InstructionStats(Model):
    """One instruction over the repeats."""

    index: int
    seed: int
    instruction: str
    runs: int
    SR: float = Field(description="share of repeats that succeeded")
    SPL: float
    KPA: float = Field(description="key points reached / key points, over the repeats")
    SR_std: float = Field(description="population standard deviation of success")


class RepeatSummary(Model):
    """Per-instruction means, and each suite metric's mean and spread across repeats."""

    suite: str
    repeats: int
    episodes: int
    instructions: list[InstructionStats]
    per_repeat: list[dict[str, float | None]]
    mean: dict[str, float | None]
    std: dict[str, float | None] = Field(description="sample standard deviation across repeats")
    instruction_sr_std: float | None = Field(
        description="mean over instructions of the spread of their success")


_KEYS = ("SR", "SPL", "KPA", "OSR", "NL", "room_accuracy")


def summarise(suite: str, runs: Sequence[tuple[SuiteMetrics, list[EpisodeResult]]]
              ) -> RepeatSummary:
    """Aggregate the repeats' metrics and results (same episodes in each)."""
    by_index: dict[int, list[EpisodeResult]] = {}
    for _, results in runs:
        for r in results:
            by_index.setdefault(r.index, []).append(r)
    rows = []
    for index, results in sorted(by_index.items()):
        wins = [float(r.metrics.success) for r in results]
        rows.append(InstructionStats(
            index=index, seed=results[0].seed, instruction=results[0].instruction,
            runs=len(results), SR=statistics.fmean(wins),
            SPL=statistics.fmean(r.metrics.spl or 0.0 for r in results),
            KPA=sum(r.metrics.key_points_reached for r in results)
            / max(1, sum(r.metrics.key_points for r in results)),
            SR_std=statistics.pstdev(wins)))
    per_repeat = [{k: getattr(m, k) for k in _KEYS} for m, _ in runs]
    mean: dict[str, float | None] = {}
    std: dict[str, float | None] = {}
    for k in _KEYS:
        values = [v for v in (p[k] for p in per_repeat) if v is not None]
        mean[k] = statistics.fmean(values) if values else None
        std[k] = statistics.stdev(values) if len(values) > 1 else None
    return RepeatSummary(
        suite=suite, repeats=len(runs), episodes=len(by_index), instructions=rows,
        per_repeat=per_repeat, mean=mean, std=std,
        instruction_sr_std=statistics.fmean(r.SR_std for r in rows) if rows else None)


def run_repeats(config: RunConfig, out: Path, repeats: int,
                progress: Callable[[EpisodeResult], None] | None = None,
                **options: Any) -> RepeatSummary:
    """Run ``config`` ``repeats`` times into ``out/repeat-<r>`` (``options`` go to
    :func:`~maconav.eval.runner.run_suite`), then summarise."""
    if repeats < 1:
        raise ValueError(f"repeats must be at least 1, got {repeats}")
    runs = [run_suite(config.model_copy(update={"repeat": r}), out / f"repeat-{r}",
                      progress=progress, **options) for r in range(repeats)]
    return summarise(config.suite, runs)


def format_summary(summary: RepeatSummary) -> str:
    """A table: each metric's mean ± spread across repeats, and the instructions whose
    outcome changed between repeats."""
    lines = [f"{summary.suite}: {summary.episodes} instructions x {summary.repeats} repeats"]
    for k in _KEYS:
        m, s = summary.mean[k], summary.std[k]
        if m is not None:
            lines.append(f"  {k:14} {m:8.3f}" + (f" ± {s:.3f}" if s is not None else ""))
    unstable = [r for r in summary.instructions if 0 < r.SR < 1]
    lines.append(f"  instructions whose success varies across repeats: {len(unstable)}"
                 + (f" (mean spread {summary.instruction_sr_std:.3f})"
                    if summary.instruction_sr_std is not None else ""))
    for r in unstable[:10]:
        lines.append(f"    episode {r.index} (seed {r.seed}): SR {r.SR:.2f}, KPA {r.KPA:.2f}")
    return "\n".join(lines)
