"""Baselines the paper compares against, on MA-CoNav's observation and action interface.

Each runs one episode as a :class:`~maconav.agents.baselines.base.Navigator`; the
harness (``maconav.eval.ablation_rows``, table ``baselines``) judges them like the Master.
"""

from maconav.agents.baselines.base import EpisodeLog, Navigator

__all__ = ["EpisodeLog", "Navigator"]
