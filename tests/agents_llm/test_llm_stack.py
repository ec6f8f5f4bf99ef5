"""Building the stack: per-role backends, rule-based roles, fall-backs, a built Master."""

from __future__ import annotations

import pytest

from maconav.agents import (
    Executor,
    GlobalReflector,
    MapExecutor,
    Observer,
    Planner,
    RuleBasedPlanner,
    SemanticObserver,
)
from maconav.agents.llm import (
    LLM_ROLES,
    LLMExecutor,
    LLMGlobalReflector,
    LLMObserver,
    LLMPlanner,
    MirrorBackend,
    Schedule,
    build_llm_agents,
    install_llm_agents,
)
from maconav.agents.reflection import RuleBasedGlobalReflector
from maconav.config import RunConfig
from maconav.eval.ablation_rows import get_ablation
from maconav.llm.accounting import CallLedger


def test_roles_without_a_backend_stay_rule_based(ledger: CallLedger) -> None:
    agents = build_llm_agents({}, ledger)
    assert [type(agents[r]) for r in LLM_ROLES] == [
        RuleBasedPlanner, SemanticObserver, MapExecutor, RuleBasedGlobalReflector]


def test_each_role_asks_its_own_backend(ledger: CallLedger) -> None:
    backends = {role: MirrorBackend(model=f"model-{role}") for role in LLM_ROLES}
    agents = build_llm_agents(backends, ledger, schedule="economy", max_reasks=1)
    kinds = [LLMPlanner, LLMObserver, LLMExecutor, LLMGlobalReflector]
    for role, kind, protocol in zip(LLM_ROLES, kinds,
                                    [Planner, Observer, Executor, GlobalReflector], strict=True):
        agent = agents[role]
        assert isinstance(agent, kind) and isinstance(agent, protocol)
        assert agent.asker.backend is backends[role] and agent.asker.max_reasks == 1
        assert agent.asker.role == role
    assert agents["executor"].schedule is Schedule.ECONOMY


def test_given_rule_based_agents_are_the_fallbacks(ledger: CallLedger) -> None:
    guard = RuleBasedPlanner(evidence=1)
    agents = build_llm_agents({"planner": MirrorBackend(), "global_reflector": MirrorBackend()},
                              ledger, rule_based={"planner": guard, "global_reflector": None})
    assert agents["planner"].fallback is guard
    assert agents["global_reflector"] is None  # switched off stays off


def test_local_reflection_and_memory_are_not_llm_roles(ledger: CallLedger) -> None:
    with pytest.raises(ValueError, match="local_reflector.*rule-based"):
        build_llm_agents({"local_reflector": MirrorBackend()}, ledger)
    with pytest.raises(ValueError):
        build_llm_agents({"executor": MirrorBackend()}, ledger, schedule="thrifty")


def test_installing_into_a_built_master_wraps_its_agents(ledger: CallLedger) -> None:
    master = get_ablation("no-verification").build(RunConfig(), 1.0)
    planner, executor = master.planner, master.executor
    install_llm_agents(master, {"planner": MirrorBackend(), "executor": MirrorBackend()},
                       ledger)
    assert isinstance(master.planner, LLMPlanner) and master.planner.fallback is planner
    assert isinstance(master.executor, LLMExecutor) and master.executor.fallback is executor
    assert isinstance(master.observer, SemanticObserver)
