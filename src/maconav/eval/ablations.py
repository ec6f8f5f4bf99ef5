"""The ablation registry: one named configuration of the agent stack per table row.

Each entry builds a ``Master`` from a ``RunConfig``; later issues add the
paper's rows (no-planner, no-memory, …) here.

>>> sorted(ABLATIONS)
['full']
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from maconav.agents import (
    MapExecutor,
    MemoryAgent,
    RuleBasedLocalReflector,
    RuleBasedPlanner,
    SemanticObserver,
)
from maconav.config import RunConfig
from maconav.master import Master


class UnknownAblationError(KeyError):
    def __str__(self) -> str:
        return str(self.args[0])


@dataclass(frozen=True)
class Ablation:
    name: str
    description: str
    build: Callable[[RunConfig, float], Master]
    backends: dict[str, str]


def build_full(config: RunConfig, step: float) -> Master:
    """The complete rule-based stack: planner, observer, executor, memory, local reflection."""
    ex = config.executor
    return Master(
        planner=RuleBasedPlanner(step=step),
        observer=SemanticObserver(step=step),
        executor=MapExecutor(step=step, gain_cap=ex.gain_cap, gain_weight=ex.gain_weight,
                             commitment=ex.commitment),
        memory=MemoryAgent(),
        local=RuleBasedLocalReflector(),
        config=config.master,
    )


_RULE_BASED = {role: "rule-based" for role in
               ("planner", "observer", "executor", "memory", "local_reflection")}

ABLATIONS: dict[str, Ablation] = {
    "full": Ablation("full", "the complete MA-CoNav stack, rule-based agents", build_full,
                     _RULE_BASED),
}


def get_ablation(name: str) -> Ablation:
    try:
        return ABLATIONS[name]
    except KeyError:
        raise UnknownAblationError(
            f"unknown ablation {name!r}; known: {', '.join(sorted(ABLATIONS))}") from None
