"""The paper's transfer protocol: accumulate experience, freeze it, test on new episodes.

Warm-up episodes ``0..W-1`` (seeds ``seed_offset + i``) run with a shared,
writable bank: each post-mortem (global reflection) stores its experiences.
The bank is then frozen, and test episodes ``W..W+T-1`` run twice: once with
the frozen warm bank ("warm") and once with an empty bank ("cold"). No test
episode writes to either bank.

>>> from maconav.config import RunConfig
>>> result = transfer(RunConfig(suite="hazard-glass", encoder="hashing"), warmup=1, test=1)
>>> sorted(result)
['bank_size', 'cold', 'warm']
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from maconav.config import RunConfig
from maconav.eval.ablation_rows import encoder, get_ablation
from maconav.eval.metrics import suite_metrics
from maconav.eval.runner import EpisodeResult, run_episode
from maconav.experience import ExperienceBank


def transfer(
    config: RunConfig,
    warmup: int,
    test: int,
    bank_dir: Path | None = None,
    out: Path | None = None,
    progress: Callable[[str, EpisodeResult], None] | None = None,
) -> dict[str, Any]:
    """Run the protocol; returns ``{"warm": SuiteMetrics, "cold": SuiteMetrics, "bank_size"}``."""
    if warmup < 0 or test < 0:
        raise ValueError("warmup and test must be non-negative")
    get_ablation(config.ablation).check_agents_option(config)
    enc = encoder(config.encoder)
    bank = ExperienceBank.open(bank_dir, enc) if bank_dir is not None else ExperienceBank(enc)
    phases: dict[str, list[EpisodeResult]] = {"warmup": [], "warm": [], "cold": []}
    try:
        for index in range(warmup):
            phases["warmup"].append(_run(config, index, bank, True, "warmup", progress))
        bank.freeze()
        for index in range(warmup, warmup + test):
            phases["warm"].append(_run(config, index, bank, False, "warm", progress))
            phases["cold"].append(_run(config, index, ExperienceBank(enc), False, "cold",
                                       progress))
        size = len(bank)
    finally:
        if bank_dir is not None:
            bank.close()
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        for name, results in phases.items():
            (out / f"{name}.jsonl").write_text(
                "".join(r.model_dump_json() + "\n" for r in results), encoding="utf-8")
    result: dict[str, Any] = {
        "warm": suite_metrics([r.metrics for r in phases["warm"]]),
        "cold": suite_metrics([r.metrics for r in phases["cold"]]),
        "bank_size": size,
    }
    return result


def _run(config: RunConfig, index: int, bank: ExperienceBank, writable: bool, phase: str,
         progress: Callable[[str, EpisodeResult], None] | None) -> EpisodeResult:
    result = run_episode(config, index, bank=bank, writable=writable)
    if progress is not None:
        progress(phase, result)
    return result
