"""The boundary that keeps results honest (DESIGN.md): agents, the Master and the map never
import ground truth (tasks/, eval/), the simulator (minigrid, gymnasium) or a robot adapter.

The check parses source with ``ast``, so imports inside functions, under ``if
TYPE_CHECKING:``, relative imports and ``importlib.import_module("...")`` calls all count.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "maconav"
FORBIDDEN_ROOTS = ("maconav.tasks", "maconav.eval", "maconav.scenes", "minigrid", "gymnasium",
                   "gym")
ROBOTS = "maconav.robots"
ALLOWED_ROBOT_MODULES = {"maconav.robots", "maconav.robots.base"}


def guarded_modules() -> list[Path]:
    agents = sorted((SRC / "agents").rglob("*.py"))
    return [*agents, SRC / "master.py", SRC / "map.py", SRC / "phrases.py", SRC / "vocabulary.py"]


def module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def robots_exports() -> set[str]:
    """Names the ``maconav.robots`` package itself defines (its ``__all__``)."""
    tree = ast.parse((SRC / "robots" / "__init__.py").read_text(encoding="utf-8"))
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(
                isinstance(t, ast.Name) and t.id == "__all__" for t in node.targets):
            return {ast.literal_eval(e) for e in node.value.elts}  # type: ignore[attr-defined]
    return set()


def _resolve(module: str | None, level: int, package: str) -> str:
    if level == 0:
        return module or ""
    base = package.split(".")
    base = base[: len(base) - (level - 1)] if level > 1 else base
    return ".".join([*base, module] if module else base)


def _bad(name: str) -> bool:
    if any(name == root or name.startswith(root + ".") for root in FORBIDDEN_ROOTS):
        return True
    if name == ROBOTS or name.startswith(ROBOTS + "."):
        # maconav.robots.base and names imported from it are fine; any other module is not
        return name not in ALLOWED_ROBOT_MODULES and not name.startswith(ROBOTS + ".base.")
    return False


def violations(source: str, module: str, is_package: bool = False) -> list[str]:
    """Every forbidden import in ``source`` (as the module ``module``), with line numbers."""
    package = module if is_package else module.rpartition(".")[0]
    exports = robots_exports()
    found = []
    for node in ast.walk(ast.parse(source)):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = _resolve(node.module, node.level, package)
            names = [base]
            for alias in node.names:
                # `from maconav import tasks`, `from maconav.robots import minigrid`
                if base == ROBOTS and alias.name in exports:
                    continue
                names.append(f"{base}.{alias.name}")
        elif isinstance(node, ast.Call):
            func = node.func
            called = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
            if called in ("import_module", "__import__") and node.args and isinstance(
                    node.args[0], ast.Constant) and isinstance(node.args[0].value, str):
                names = [node.args[0].value]
        for name in names:
            if _bad(name):
                found.append(f"{module}:{node.lineno}: imports {name}")
    return found


def test_the_guarded_modules_exist() -> None:
    names = [module_name(p) for p in guarded_modules()]
    assert "maconav.master" in names and "maconav.map" in names
    assert {"maconav.agents", "maconav.agents.executor", "maconav.agents.planner",
            "maconav.agents.observer", "maconav.agents.reflection",
            "maconav.agents.memory", "maconav.agents.protocols"} <= set(names)


@pytest.mark.parametrize("path", guarded_modules(), ids=lambda p: str(p.relative_to(SRC)))
def test_agents_master_and_map_never_touch_ground_truth(path: Path) -> None:
    found = violations(path.read_text(encoding="utf-8"), module_name(path),
                       is_package=path.name == "__init__.py")
    assert not found, "\n".join(found)


# --------------------------------------------------------------------------- the checker


@pytest.mark.parametrize("source", [
    "import maconav.tasks",
    "import maconav.tasks.judge as judge",
    "from maconav.tasks.oracle import shortest_plan",
    "from maconav import tasks",
    "from maconav import eval as ev",
    "from maconav.eval import metrics",
    "import maconav.eval.runner",
    "import minigrid",
    "from minigrid.core.world_object import Door",
    "import gymnasium as gym",
    "from gymnasium import spaces",
    "import maconav.robots.minigrid",
    "from maconav.robots.minigrid import MiniGridRobot",
    "from maconav.robots import minigrid",
    "from maconav.robots import limo",
    "from maconav.robots.limo.serial import LimoRobot",
    "def f():\n    from maconav.tasks.judge import JudgeReport\n    return JudgeReport",
    "class A:\n    def m(self):\n        import minigrid\n",
    "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from maconav.eval import runner\n",
    "try:\n    import gymnasium\nexcept ImportError:\n    pass\n",
    "from ..tasks import suites",
    "from ..eval.metrics import episode_metrics",
    "from .. import tasks",
    "from ..robots import minigrid",
    "import importlib\nimportlib.import_module('maconav.tasks.judge')",
    "from importlib import import_module\nimport_module('minigrid')",
    "__import__('maconav.eval')",
])
def test_the_checker_catches_planted_violations(source: str) -> None:
    assert violations(source, "maconav.agents.planted"), source


@pytest.mark.parametrize("source", [
    "import math\nfrom collections import deque",
    "from maconav.types import Pose, Views",
    "from maconav.map import GeoTopoMap",
    "from maconav.robots.base import Robot",
    "from maconav.robots import Robot, RobotError",
    "from maconav.robots import base",
    "import maconav.robots",
    "import maconav.robots.base",
    "from . import planning",
    "from .protocols import Retrieved",
    "from ..types import Pose",
    "from ..robots.base import Robot",
    "import maconav.taskset",  # a prefix is not the package
    "import gymnastics",
    "x = 'import maconav.tasks'",
])
def test_the_checker_allows_clean_imports(source: str) -> None:
    assert violations(source, "maconav.agents.planted") == []


def test_the_checker_reports_where() -> None:
    found = violations("import math\n\n\ndef f():\n    import minigrid\n", "maconav.map")
    assert found == ["maconav.map:5: imports minigrid"]


def test_relative_imports_resolve_from_a_package_init() -> None:
    # in maconav/agents/__init__.py, "from ..tasks import x" is maconav.tasks
    assert violations("from ..tasks import x", "maconav.agents", is_package=True)
    assert violations("from .execution import MapExecutor", "maconav.agents",
                      is_package=True) == []
