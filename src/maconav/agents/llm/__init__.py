"""LLM-driven agents: each role asks a model, re-asks on unusable answers, and falls back to
its rule-based twin; every attempt is booked in a :class:`~maconav.llm.accounting.CallLedger`.

Build a stack with :func:`build_llm_agents` (or put one into a built Master with
:func:`install_llm_agents`); choose when roles are asked with :class:`Schedule`.
Prompt templates are the files ``maconav/prompts/*.md``.
"""

from maconav.agents.llm.asking import Asker
from maconav.agents.llm.executor import LLMExecutor
from maconav.agents.llm.mirror import MirrorBackend
from maconav.agents.llm.observer import LLMObserver
from maconav.agents.llm.planner import LLMPlanner
from maconav.agents.llm.reflection import LLMGlobalReflector
from maconav.agents.llm.schedule import Schedule
from maconav.agents.llm.stack import (
    LLM_ROLES,
    Agents,
    build_llm_agents,
    install_llm_agents,
    rule_based_agents,
)

__all__ = [
    "LLM_ROLES", "Agents", "Asker", "LLMExecutor", "LLMGlobalReflector", "LLMObserver",
    "LLMPlanner", "MirrorBackend", "Schedule", "build_llm_agents", "install_llm_agents",
    "rule_based_agents",
]
