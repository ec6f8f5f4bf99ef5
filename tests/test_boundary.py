"""The boundary that keeps results honest (DESIGN.md): agents, the Master, the map, the
experience store, the LLM layer and the phrase grammar never load ground truth (tasks/,
scenes/, eval/), the simulator (minigrid, gymnasium) or a robot adapter, directly or
through anything they import.

The check reads source with ``ast`` (``tests/module_graph.py``) and follows imports
transitively: imports inside functions, under ``if TYPE_CHECKING:``, relative imports and
``importlib.import_module("...")`` calls all count, and so does every package whose
``__init__`` runs on the way. Only ``maconav.robots.base`` of the robots may be loaded.
"""

from __future__ import annotations

from collections import deque

import pytest
from module_graph import external_imports, graph_of, sources, with_parents

FORBIDDEN_ROOTS = ("maconav.tasks", "maconav.eval", "maconav.scenes", "minigrid", "gymnasium",
                   "gym")
ROBOTS = "maconav.robots"
ALLOWED_ROBOT_MODULES = {"maconav.robots", "maconav.robots.base"}
#: the agents' side: these modules and packages (a module or a package: experience)
GUARDED = ("maconav.agents", "maconav.master", "maconav.map", "maconav.experience",
           "maconav.llm", "maconav.phrases", "maconav.vocabulary")


def guarded_modules(modules: set[str] | None = None) -> set[str]:
    names = set(sources()) if modules is None else modules
    return {m for m in names if any(m == g or m.startswith(g + ".") for g in GUARDED)}


def _under(name: str, root: str) -> bool:
    return name == root or name.startswith(root + ".")


def _bad(name: str) -> bool:
    """A module (or a name imported from one) the agents' side must never load."""
    if any(_under(name, root) for root in FORBIDDEN_ROOTS):
        return True
    if _under(name, ROBOTS):
        return name not in ALLOWED_ROBOT_MODULES and not _under(name, ROBOTS + ".base")
    return False


def violations_in(modules: dict[str, tuple[str, bool]], roots: set[str]) -> list[str]:
    """Every forbidden module or third-party import that loading ``roots`` reaches, each
    with the chain of imports that reaches it (breadth first: a shortest one)."""
    graph = graph_of(modules, type_checking=True)
    names = set(modules)
    chain = {m: m for m in with_parents(roots) if m in names}
    queue = deque(sorted(chain))
    found = []
    while queue:
        module = queue.popleft()
        if _bad(module):
            found.append(f"{chain[module]} (forbidden)")
            continue  # what a forbidden module loads in turn is its own business
        source, is_package = modules[module]
        for imp in external_imports(source, module, is_package, names, type_checking=True):
            target = imp.target.rstrip("*")
            if _bad(target) or (imp.base is not None and _bad(imp.base)):
                found.append(f"{chain[module]}:{imp.line} imports {imp.base or target}")
        for nxt in sorted(graph.successors(module)):
            # importing a.b.c runs a and a.b first (a forbidden module stands for itself)
            for loaded in [nxt] if _bad(nxt) else sorted(with_parents({nxt})):
                if loaded not in chain and loaded in names:
                    chain[loaded] = f"{chain[module]}:{graph.edges[module, nxt]['line']} → " \
                        + loaded
                    queue.append(loaded)
    return found


def violations(source: str, module: str, is_package: bool = False) -> list[str]:
    """What ``source``, as the module ``module`` among the real ones, brings in."""
    return violations_in({**sources(), module: (source, is_package)}, {module})


def test_the_guarded_modules_exist() -> None:
    names = guarded_modules()
    assert {"maconav.master", "maconav.map", "maconav.phrases", "maconav.vocabulary",
            "maconav.agents", "maconav.agents.executor", "maconav.agents.planner",
            "maconav.agents.observer", "maconav.agents.reflection",
            "maconav.agents.memory", "maconav.agents.protocols", "maconav.llm",
            "maconav.llm.openai"} <= names
    assert any(_under(m, "maconav.experience") for m in names)


def test_the_agents_side_never_loads_ground_truth_a_simulator_or_an_adapter() -> None:
    found = violations_in(sources(), guarded_modules())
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
    "from . import planner",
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
    found = violations("import math\n\n\ndef f():\n    import minigrid\n", "maconav.planted")
    assert found == ["maconav.planted:5 imports minigrid"]


def test_the_checker_follows_imports_transitively() -> None:
    # the agent module itself is clean; a helper it imports reaches the simulator
    modules = {**sources(),
               "maconav.agents.planted": ("from maconav.helper import f", False),
               "maconav.helper": ("\nfrom maconav.tasks.oracle import shortest_plan", False)}
    assert violations_in(modules, {"maconav.agents.planted"}) == [
        "maconav.agents.planted:1 → maconav.helper:2 → maconav.tasks.oracle (forbidden)"]
    modules["maconav.helper"] = ("def f():\n    import gymnasium\n", False)
    assert violations_in(modules, {"maconav.agents.planted"}) == [
        "maconav.agents.planted:1 → maconav.helper:2 imports gymnasium"]


def test_relative_imports_resolve_from_a_package_init() -> None:
    # in maconav/agents/__init__.py, "from ..tasks import x" is maconav.tasks
    assert violations("from ..tasks import x", "maconav.agents", is_package=True)
    assert violations("from .executor import MapExecutor", "maconav.agents",
                      is_package=True) == []


# --------------------------------------------------------------------------- the robot handed over


def public_reach(obj: object, depth: int = 3) -> dict[str, object]:
    """Every value reachable from ``obj`` through public attributes (``a.b.c``), by path."""
    seen: dict[str, object] = {}
    frontier: list[tuple[str, object]] = [("robot", obj)]
    for _ in range(depth):
        nxt = []
        for path, value in frontier:
            for name in dir(value):
                if name.startswith("_"):
                    continue
                try:
                    attr = getattr(value, name)
                except Exception:  # a property that needs a reset robot, say
                    continue
                seen[f"{path}.{name}"] = attr
                nxt.append((f"{path}.{name}", attr))
        frontier = nxt
    return seen


@pytest.fixture
def handed(monkeypatch: pytest.MonkeyPatch) -> list[object]:
    """The robots the harness hands to the agents of the episodes run in the test."""
    from maconav.eval.ablation_rows import Ablation

    got: list[object] = []
    build = Ablation.navigator_for

    class Recording:
        def __init__(self, inner: object) -> None:
            self.inner = inner

        def run_episode(self, robot: object, *args: object, **kwargs: object) -> object:
            got.append(robot)
            return self.inner.run_episode(robot, *args, **kwargs)  # type: ignore[attr-defined]

    def recording(self: Ablation, *args: object, **kwargs: object) -> object:
        return Recording(build(self, *args, **kwargs))  # type: ignore[arg-type]

    monkeypatch.setattr(Ablation, "navigator_for", recording)
    return got


@pytest.mark.parametrize("ablation", ["full", "no-master", "navgpt-rules"])
def test_agents_receive_a_robot_without_judge_or_env(ablation: str, handed: list[object]) -> None:
    from maconav.config import RunConfig
    from maconav.eval.episode import run_episode
    from maconav.robots.base import Robot
    from maconav.robots.minigrid import MiniGridJudge

    result = run_episode(RunConfig(suite="chain-3", ablation=ablation), index=0)
    assert result.actions and len(handed) == 1
    robot = handed[0]
    assert isinstance(robot, Robot) and robot.step_m == 1.0
    reach = public_reach(robot)
    names = {path.rsplit(".", 1)[-1] for path in reach}
    assert not names & {"judge", "env", "unwrapped", "grid"}, sorted(names)
    assert not [p for p, v in reach.items() if isinstance(v, MiniGridJudge)]


def test_only_the_privileged_reference_gets_the_adapter(handed: list[object]) -> None:
    from maconav.config import RunConfig
    from maconav.eval.episode import run_episode
    from maconav.robots.minigrid import MiniGridRobot

    run_episode(RunConfig(suite="chain-3", ablation="babyai-bot"), index=0)
    assert isinstance(handed[0], MiniGridRobot)  # it reads the grid, and its row says so


def test_the_reach_check_sees_a_judge_behind_an_attribute() -> None:
    from maconav.tasks.suites import get_suite

    with get_suite("chain-3").make_robot(0) as robot:
        robot.reset()
        assert "robot.judge" in public_reach(robot) and "robot.env" in public_reach(robot)


def test_the_proxy_doctest() -> None:
    import doctest

    import maconav.robots.proxy

    assert doctest.testmod(maconav.robots.proxy).failed == 0
