"""The examples in the docstrings of the contract modules run."""

from __future__ import annotations

import doctest
import importlib

import pytest

MODULES = [
    "maconav.master", "maconav.coordination", "maconav.agents.protocols",
    "maconav.agents.conformance", "maconav.agents.reflection", "maconav.eval.custom_agents",
    "maconav.robots.base", "maconav.robots.views", "maconav.testing",
]


@pytest.mark.parametrize("name", MODULES)
def test_module_doctests(name: str) -> None:
    result = doctest.testmod(importlib.import_module(name))
    assert result.failed == 0 and result.attempted > 0
