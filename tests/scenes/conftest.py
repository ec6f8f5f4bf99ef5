"""Shared helpers for the scene tests."""

from __future__ import annotations

from pathlib import Path

import pytest

from maconav.scenes.format import Scene, read_scene

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "scenes"


@pytest.fixture
def my_lab() -> Scene:
    return read_scene(EXAMPLES / "my_lab.toml")
