"""Assemble LLM-driven agents for a :class:`~maconav.master.Master`.

Each role may have its own backend (and model); a role without one stays
rule-based. The rule-based agents are also the fall-backs of the LLM ones, so
an ablation's configured agents (``rule_based``) keep their switches: e.g.
``RuleBasedPlanner(evidence=1)`` remains the verification guard. Memory and
local reflection stay rule-based: memory is retrieval by embedding, not
generation, and local reflection is a threshold check on sensor facts at every
step, where a model would add latency and make vetoes non-deterministic
without knowing more than the rule does.

>>> from maconav.llm.accounting import CallLedger
>>> from maconav.agents.llm.mirror import MirrorBackend
>>> agents = build_llm_agents({"executor": MirrorBackend()}, CallLedger())
>>> type(agents["executor"]).__name__, type(agents["planner"]).__name__
('LLMExecutor', 'RuleBasedPlanner')
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any, TypedDict

from maconav.agents.executor import MapExecutor
from maconav.agents.llm.executor import LLMExecutor
from maconav.agents.llm.observer import LLMObserver
from maconav.agents.llm.planner import LLMPlanner
from maconav.agents.llm.reflection import LLMGlobalReflector
from maconav.agents.llm.schedule import Schedule
from maconav.agents.observer import SemanticObserver
from maconav.agents.planner import RuleBasedPlanner
from maconav.agents.protocols import Executor, GlobalReflector, Observer, Planner
from maconav.agents.reflection import RuleBasedGlobalReflector
from maconav.llm.accounting import CallLedger
from maconav.llm.backend import LLMBackend
from maconav.llm.types import Decoding

if TYPE_CHECKING:
    from maconav.master import Master

#: The roles an LLM can take, as ``backends`` keys (the names of ``maconav.llm.types.ROLES``).
LLM_ROLES = ("planner", "observer", "executor", "global_reflector")


class Agents(TypedDict):
    """Keyword arguments for ``Master``; ``global_reflector`` None = switched off."""

    planner: Planner
    observer: Observer
    executor: Executor
    global_reflector: GlobalReflector | None


def rule_based_agents(step: float = 1.0) -> Agents:
    """The default rule-based agents, for a lattice step of ``step`` metres."""
    return Agents(planner=RuleBasedPlanner(step=step), observer=SemanticObserver(step=step),
                  executor=MapExecutor(step=step), global_reflector=RuleBasedGlobalReflector())


def build_llm_agents(
    backends: Mapping[str, LLMBackend],
    ledger: CallLedger,
    step: float = 1.0,
    schedule: Schedule | str = Schedule.PAPER,
    max_reasks: int = 2,
    rule_based: Mapping[str, Any] | None = None,
    vision: bool = False,
    decoding: Decoding | None = None,
    guard_steps: int = 8,
) -> Agents:
    """Planner, observer, executor and global reflector: LLM-driven for each role in
    ``backends``, rule-based otherwise. ``rule_based`` replaces default rule-based agents
    (None switches a role off); ``vision`` sends the observer's model the camera images;
    ``guard_steps`` idle steps call the executor's progress guard."""
    unknown = sorted(set(backends) - set(LLM_ROLES))
    if unknown:
        raise ValueError(f"no LLM agent for {', '.join(unknown)}; LLM roles are "
                         f"{', '.join(LLM_ROLES)} (memory and local reflection are rule-based)")
    agents: dict[str, Any] = {**rule_based_agents(step), **(rule_based or {})}
    asking: dict[str, Any] = {"max_reasks": max_reasks, "decoding": decoding}
    scheduled: dict[str, Any] = {**asking, "schedule": schedule}
    make: dict[str, Callable[[LLMBackend, Any], Any]] = {
        "planner": lambda b, f: LLMPlanner(b, ledger, f, **scheduled),
        "observer": lambda b, f: LLMObserver(b, ledger, f, vision=vision, **scheduled),
        "executor": lambda b, f: LLMExecutor(b, ledger, f, guard_steps=guard_steps,
                                             **scheduled),
        "global_reflector": lambda b, f: LLMGlobalReflector(b, ledger, f, **asking),
    }
    for role, backend in backends.items():
        if agents[role] is not None:
            agents[role] = make[role](backend, agents[role])
    return Agents(**agents)  # type: ignore[typeddict-item]


def install_llm_agents(master: Master, backends: Mapping[str, LLMBackend], ledger: CallLedger,
                       **options: Any) -> Agents:
    """Put LLM agents into a built Master, with its own agents as their fall-backs.

    ``options`` are those of :func:`build_llm_agents`. This is how an ablation's Master
    (``Ablation.build``) gets an LLM stack without rebuilding memory or reflection.
    """
    agents = build_llm_agents(backends, ledger, rule_based={
        role: getattr(master, role) for role in LLM_ROLES}, **options)
    for role, agent in agents.items():
        setattr(master, role, agent)
    return agents
