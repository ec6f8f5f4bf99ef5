"""Fixtures for the LLM agents: a ledger, a real chain-3 scene, the calls benchmark module."""

from __future__ import annotations

import importlib.util
from pathlib import Path
from types import ModuleType

import pytest
from llm_helpers import Scene

from maconav.llm.accounting import CallLedger

BENCHMARK = Path(__file__).resolve().parents[2] / "benchmarks" / "llm_calls.py"


@pytest.fixture
def ledger() -> CallLedger:
    return CallLedger()


@pytest.fixture
def scene() -> Scene:
    return Scene()


@pytest.fixture(scope="session")
def llm_calls() -> ModuleType:
    """``benchmarks/llm_calls.py``: its episode runner is the one these tests use too."""
    spec = importlib.util.spec_from_file_location("llm_calls", BENCHMARK)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
