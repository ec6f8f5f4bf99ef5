"""The examples in the docstrings of the scenes modules and of the language they share with
the rule-based agents run."""

from __future__ import annotations

import doctest
import importlib

import pytest

MODULES = [
    "maconav.scenes.objects", "maconav.scenes.format", "maconav.scenes.layout",
    "maconav.scenes.refer", "maconav.scenes.validate", "maconav.scenes.load",
    "maconav.scenes.instructions", "maconav.scenes.judge", "maconav.scenes.suites",
    "maconav.scenes.render", "maconav.scenes.generators", "maconav.scenes.generators.office",
    "maconav.scenes.generators.lab", "maconav.scenes.generators.home",
    "maconav.scenes.generators.gym", "maconav.vocabulary", "maconav.phrases",
    "maconav.agents.planner", "maconav.agents.observer",
]


@pytest.mark.parametrize("name", MODULES)
def test_module_doctests(name: str) -> None:
    result = doctest.testmod(importlib.import_module(name))
    assert result.failed == 0 and result.attempted > 0
