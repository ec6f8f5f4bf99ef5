"""The four sub-agents and local reflection: protocols and rule-based implementations."""

from maconav.agents.executor import MapExecutor
from maconav.agents.memory import MemoryAgent
from maconav.agents.observer import SemanticObserver
from maconav.agents.planner import InstructionError, RuleBasedPlanner
from maconav.agents.protocols import (
    Executor,
    GlobalReflector,
    LocalReflector,
    Memory,
    Observer,
    Planner,
)
from maconav.agents.reflection import RuleBasedLocalReflector

__all__ = [
    "Executor", "GlobalReflector", "InstructionError", "LocalReflector", "MapExecutor",
    "Memory", "MemoryAgent", "Observer", "Planner", "RuleBasedLocalReflector",
    "RuleBasedPlanner", "SemanticObserver",
]
