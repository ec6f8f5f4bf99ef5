"""``maconav ablate``: the rows of the paper's ablation tables on one suite.

Every row is a run of the same episodes (same suite, count and seeds) with one
:mod:`~maconav.eval.ablations` configuration, in its own run directory
``<out>/<row>/`` (so each row resumes on its own). Each metric gets a 95% bootstrap
interval across episodes, and each row says which metrics moved beyond the intervals
of the ``full`` row. Models rows without LLM backends are reported as not applicable.

>>> rows = expand_rows("planner,full")
>>> rows
['no-decomposition', 'no-verification', 'full']
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from maconav.config import RunConfig
from maconav.eval.ablations import (
    ABLATIONS,
    TABLES,
    AblationNotApplicable,
    get_ablation,
    table,
)
from maconav.eval.metrics import SuiteMetrics
from maconav.eval.runner import EpisodeFailure, EpisodeResult, run_suite
from maconav.eval.stats import METRICS, Interval, bootstrap_intervals, separated


@dataclass
class AblationRow:
    """One row of the table: its metrics and intervals, or why it could not run."""

    name: str
    description: str
    metrics: SuiteMetrics | None = None
    intervals: dict[str, Interval | None] = field(default_factory=dict)
    results: list[EpisodeResult] = field(default_factory=list)
    failures: int = 0
    not_applicable: str | None = None


def expand_rows(text: str | None) -> list[str]:
    """Row names from ``--rows``: ablation names or table names, in the order given;
    the default is the framework-level table."""
    if not text:
        return [a.name for a in table("framework")]
    out: list[str] = []
    for item in (part.strip() for part in text.split(",")):
        if not item:
            continue
        names = [a.name for a in table(item)] if item in TABLES else [get_ablation(item).name]
        out.extend(n for n in names if n not in out)
    return out


def run_ablations(config: RunConfig, rows: Sequence[str], out: Path | None = None,
                  workers: int = 1, backend: str = "local", address: str | None = None,
                  progress: Callable[[str, EpisodeResult], None] | None = None,
                  on_failure: Callable[[str, EpisodeFailure], None] | None = None,
                  ) -> list[AblationRow]:
    """Run every row on ``config``'s suite, episodes and seeds."""
    table_rows = []
    for name in rows:
        ablation = ABLATIONS[name]
        row = AblationRow(name, ablation.description)
        row_config = config.model_copy(update={"ablation": name})
        try:
            ablation.llm_config(config.llm)
        except AblationNotApplicable as exc:
            row.not_applicable = str(exc)
            table_rows.append(row)
            continue
        failures: list[EpisodeFailure] = []

        def failed(failure: EpisodeFailure, name: str = name,
                   failures: list[EpisodeFailure] = failures) -> None:
            failures.append(failure)
            if on_failure is not None:
                on_failure(name, failure)

        metrics, results = run_suite(
            row_config, out / name if out is not None else None,
            progress=(lambda r, name=name: progress(name, r)) if progress else None,
            workers=workers, backend=backend, address=address, on_failure=failed)
        row.metrics, row.results, row.failures = metrics, results, len(failures)
        row.intervals = bootstrap_intervals([r.metrics for r in results])
        table_rows.append(row)
    return table_rows


def moved_beyond(row: AblationRow, reference: AblationRow) -> list[str]:
    """The metrics whose intervals do not overlap the reference row's."""
    return [m for m in METRICS
            if separated(row.intervals.get(m), reference.intervals.get(m))]
