"""95% bootstrap intervals of a suite's metrics, resampling episodes.

Each resample draws the suite's episodes with replacement and recomputes the metric
exactly as :func:`maconav.eval.metrics.suite_metrics` does (means over episodes; KPA as
Σ reached / Σ key points), so an interval is about the same number the table prints.
Resamples come from a fixed seed: the same episodes give the same intervals.

>>> from maconav.eval.metrics import EpisodeMetrics
>>> eps = [EpisodeMetrics(NL=10 + i, NE=0.0, success=i % 2 == 0, oracle_success=True,
...        spl=0.5, key_points=2, key_points_reached=2 - i % 2, collisions=0)
...        for i in range(40)]
>>> lo, hi = bootstrap_intervals(eps)["SR"]
>>> 0.3 < lo < 0.5 < hi < 0.7
True
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from maconav.eval.metrics import EpisodeMetrics

Interval = tuple[float, float]
#: The metrics that get an interval: the paper's table plus collisions.
METRICS = ("NL", "NE", "SR", "OSR", "SPL", "KPA", "collisions")


def _columns(episodes: Sequence[EpisodeMetrics]) -> dict[str, np.ndarray]:
    def col(values: list[float | None]) -> np.ndarray:
        return np.array([np.nan if v is None else v for v in values], dtype=float)

    return {
        "NL": col([e.NL for e in episodes]), "NE": col([e.NE for e in episodes]),
        "SR": col([float(e.success) for e in episodes]),
        "OSR": col([float(e.oracle_success) for e in episodes]),
        "SPL": col([e.spl for e in episodes]),
        "collisions": col([e.collisions for e in episodes]),
        "reached": col([e.key_points_reached for e in episodes]),
        "key_points": col([e.key_points for e in episodes]),
    }


def bootstrap_intervals(episodes: Sequence[EpisodeMetrics], resamples: int = 2000,
                        seed: int = 0, level: float = 0.95) -> dict[str, Interval | None]:
    """Percentile intervals per metric; None where the metric is undefined (a None in
    any episode, as in the suite mean, or no key points)."""
    if not episodes:
        return dict.fromkeys(METRICS)
    cols = _columns(episodes)
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, len(episodes), size=(resamples, len(episodes)))
    tail = (1 - level) / 2 * 100
    out: dict[str, Interval | None] = {}
    for name in METRICS:
        if name == "KPA":
            total = cols["key_points"][picks].sum(axis=1)
            if not cols["key_points"].sum():
                out[name] = None
                continue
            stats = cols["reached"][picks].sum(axis=1) / np.where(total == 0, np.nan, total)
        else:
            column = cols[name]
            if np.isnan(column).any():
                out[name] = None
                continue
            stats = column[picks].mean(axis=1)
        lo, hi = np.nanpercentile(stats, [tail, 100 - tail])
        out[name] = (float(lo), float(hi))
    return out


def separated(a: Interval | None, b: Interval | None) -> bool:
    """Do two intervals not overlap?"""
    return a is not None and b is not None and (a[1] < b[0] or b[1] < a[0])
