"""The paper's transfer protocol: accumulate experience, freeze it, test on new episodes.

Warm-up episodes ``0..W-1`` (seeds ``seed_offset + i``) run with a shared,
writable bank: each post-mortem (global reflection) stores its experiences.
The bank is then frozen, and test episodes ``W..W+T-1`` run twice: once with
the frozen warm bank ("warm") and once with an empty bank ("cold"). No test
episode writes to either bank.

>>> from maconav.config import RunConfig
>>> result = transfer(RunConfig(suite="hazard-glass", encoder="hashing"), warmup=1, test=1)
>>> sorted(result)
['bank_size', 'cold', 'failures', 'warm']
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from maconav.config import RunConfig
from maconav.eval.ablation_rows import encoder, get_ablation
from maconav.eval.metrics import suite_metrics
from maconav.eval.runner import EpisodeFailure, EpisodeResult, run_episode
from maconav.experience import ExperienceBank


def transfer(
    config: RunConfig,
    warmup: int,
    test: int,
    bank_dir: Path | None = None,
    out: Path | None = None,
    progress: Callable[[str, EpisodeResult], None] | None = None,
) -> dict[str, Any]:
    """Run the protocol; returns ``{"warm": SuiteMetrics, "cold": SuiteMetrics, "bank_size",
    "failures"}``. An episode that raises is left out (listed in ``failures``, and in
    ``out/errors.jsonl``); the others go on."""
    if warmup < 0 or test < 0:
        raise ValueError("warmup and test must be non-negative")
    get_ablation(config.ablation).check_agents_option(config)
    enc = encoder(config.encoder)
    bank = ExperienceBank.open(bank_dir, enc) if bank_dir is not None else ExperienceBank(enc)
    phases: dict[str, list[EpisodeResult]] = {"warmup": [], "warm": [], "cold": []}
    failures: list[EpisodeFailure] = []

    def run(index: int, bank: ExperienceBank, writable: bool, phase: str) -> None:
        try:
            result = run_episode(config, index, bank=bank, writable=writable)
        except Exception as exc:  # an episode's failure is data; the protocol goes on
            failures.append(EpisodeFailure.of(config, index, exc))
            return
        phases[phase].append(result)
        if progress is not None:
            progress(phase, result)

    try:
        for index in range(warmup):
            run(index, bank, True, "warmup")
        bank.freeze()
        for index in range(warmup, warmup + test):
            run(index, bank, False, "warm")
            run(index, ExperienceBank(enc), False, "cold")
        size = len(bank)
    finally:
        if bank_dir is not None:
            bank.close()
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        for name, results in phases.items():
            (out / f"{name}.jsonl").write_text(
                "".join(r.model_dump_json() + "\n" for r in results), encoding="utf-8")
        if failures:
            (out / "errors.jsonl").write_text(
                "".join(f.model_dump_json() + "\n" for f in failures), encoding="utf-8")
    result: dict[str, Any] = {
        "warm": suite_metrics([r.metrics for r in phases["warm"]]),
        "cold": suite_metrics([r.metrics for r in phases["cold"]]),
        "bank_size": size,
        "failures": failures,
    }
    return result
