"""``maconav ablate``: the rows of the paper's ablation tables on one suite.

Every row is a run of the same episodes (same suite, count and seeds) with one
:mod:`~maconav.eval.ablation_rows` configuration, in its own run directory
``<out>/<row>/`` (so each row resumes on its own). Each metric gets a 95% bootstrap
interval across episodes, and each row says which metrics moved beyond the intervals
of the ``full`` row. Models rows without LLM backends are reported as not applicable.
With ``warmup`` each row with memory first fills its own experience bank on warm-up
episodes, and its test episodes read it frozen (the memory table).

>>> rows = expand_rows("planner,full")
>>> rows
['no-decomposition', 'no-verification', 'full']
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

from maconav.config import RunConfig
from maconav.eval.ablation_rows import (
    ABLATIONS,
    TABLES,
    AblationNotApplicable,
    encoder,
    get_ablation,
    table,
)
from maconav.eval.backends import BackendName
from maconav.eval.metrics import SuiteMetrics
from maconav.eval.runner import EpisodeFailure, EpisodeResult, run_episode, run_suite
from maconav.eval.stats import METRICS, Interval, bootstrap_intervals, separated
from maconav.experience import ExperienceBank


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


def warm_bank(config: RunConfig, episodes: int, path: Path,
              progress: Callable[[EpisodeResult], None] | None = None) -> Path:
    """Fill the experience bank at ``path`` with ``episodes`` warm-up episodes of
    ``config``'s row, one after another (each post-mortem stores what it learned), on the
    seeds after the test episodes'. A bank already warmed (``warmup.json``) is reused."""
    done = path / "warmup.json"
    if done.exists():
        return path
    if path.exists():
        shutil.rmtree(path)  # a warm-up cut short: start it again
    warm = config.model_copy(update={"seed_offset": config.seed_offset + config.episodes,
                                     "bank": None})
    bank = ExperienceBank.open(path, encoder(config.encoder))
    try:
        for index in range(episodes):
            result = run_episode(warm, index, bank=bank, writable=True)
            if progress is not None:
                progress(result)
        size = len(bank)
    finally:
        bank.close()
    done.write_text(json.dumps({"episodes": episodes, "seed_offset": warm.seed_offset,
                                "experiences": size}), encoding="utf-8")
    return path


def run_ablations(config: RunConfig, rows: Sequence[str], out: Path | None = None,
                  workers: int = 1, backend: BackendName = "local", address: str | None = None,
                  progress: Callable[[str, EpisodeResult], None] | None = None,
                  on_failure: Callable[[str, EpisodeFailure], None] | None = None,
                  warmup: int = 0) -> list[AblationRow]:
    """Run every row on ``config``'s suite, episodes and seeds.

    ``warmup`` > 0 (needs ``out``): each row with memory first fills its own bank with
    that many warm-up episodes (its own reflection and refinement), and its test episodes
    all read that bank, frozen: the paper's memory table. Without it every episode
    starts with an empty bank.
    """
    if warmup and out is None:
        raise ValueError("a warm-up bank is kept in the run directory: give out")
    for name in rows:  # --agents on a baseline row fails before any row runs
        ABLATIONS[name].check_agents_option(config.model_copy(update={"ablation": name}))
    table_rows = []
    for name in rows:
        ablation = ABLATIONS[name]
        row = AblationRow(name, ablation.description)
        row_progress = partial(progress, name) if progress is not None else None
        row_config = config.model_copy(update={"ablation": name})
        if warmup and ablation.navigator is None and ablation.switches.memory and \
                not ablation.requires_llm:
            assert out is not None
            bank = warm_bank(row_config, warmup, out / name / "bank", row_progress)
            row_config = row_config.model_copy(update={"bank": bank})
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
            progress=row_progress, workers=workers, backend=backend, address=address,
            on_failure=failed)
        row.metrics, row.results, row.failures = metrics, results, len(failures)
        row.intervals = bootstrap_intervals([r.metrics for r in results])
        table_rows.append(row)
    return table_rows


#: Fewer episodes than this per row and a bootstrap interval says little about the
#: suite (one episode gives an interval like [155, 155]): rows are not compared.
MIN_EPISODES_TO_COMPARE = 20


def too_few_to_compare(row: AblationRow, reference: AblationRow) -> str | None:
    """Why ``row`` cannot be compared with ``reference`` (too few finished episodes in
    either), or None when it can."""
    n = min(len(row.results), len(reference.results))
    if n >= MIN_EPISODES_TO_COMPARE:
        return None
    return (f"not compared with {reference.name}: {n} episode{'s' * (n != 1)} per row, too few "
            f"for the intervals to mean much (at least {MIN_EPISODES_TO_COMPARE})")


def moved_beyond(row: AblationRow, reference: AblationRow) -> list[str]:
    """The metrics whose intervals do not overlap the reference row's."""
    return [m for m in METRICS
            if separated(row.intervals.get(m), reference.intervals.get(m))]
