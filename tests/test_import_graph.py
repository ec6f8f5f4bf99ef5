"""No import circles inside ``src/maconav``: every dependency between modules is one-way.

The graph comes from the source (``tests/module_graph.py``): imports at module level and
inside functions, relative imports, ``importlib.import_module`` calls and package
``__init__`` re-exports all count; ``if TYPE_CHECKING:`` blocks do not.
"""

from __future__ import annotations

import pytest
from module_graph import circles, graph_of, import_graph


def test_there_are_no_import_circles() -> None:
    graph = import_graph()
    assert "maconav.eval.runner" in graph and graph.number_of_edges() > 100
    found = circles(graph)
    assert not found, "import circles:\n" + "\n".join(found)


# --------------------------------------------------------------------------- the checker

PKG = "import maconav.pkg.a\n"


@pytest.mark.parametrize("a, b", [
    ("import maconav.b", "import maconav.a"),
    ("from maconav.b import f", "from maconav.a import g"),
    ("from maconav import b", "from maconav import a"),
    ("from . import b", "from .a import g"),
    ("def f():\n    from maconav.b import f", "from maconav.a import g"),
    ("import importlib\nimportlib.import_module('maconav.b')", "import maconav.a"),
    ("from importlib import import_module\nimport_module(f'maconav.{x}')", "import maconav.a"),
    ("try:\n    import maconav.b\nexcept ImportError:\n    pass", "import maconav.a"),
    ("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    pass\nelse:\n"
     "    import maconav.b", "import maconav.a"),
])
def test_the_checker_finds_a_planted_circle(a: str, b: str) -> None:
    graph = graph_of({"maconav": ("", True), "maconav.a": (a, False),
                      "maconav.b": (b, False)})
    assert circles(graph) == [circles(graph)[0]]
    assert "maconav.a:" in circles(graph)[0] and "maconav.b:" in circles(graph)[0]


def test_a_circle_through_a_package_reexport_counts() -> None:
    # the package re-exports a; a reads a name from the package: a real circle
    graph = graph_of({"maconav": ("", True), "maconav.pkg": (PKG, True),
                      "maconav.pkg.a": ("from maconav.pkg import name", False)})
    assert circles(graph) == ["maconav.pkg.a:1 → maconav.pkg:1 → maconav.pkg.a"] or \
        circles(graph) == ["maconav.pkg:1 → maconav.pkg.a:1 → maconav.pkg"]


@pytest.mark.parametrize("a", [
    "from maconav.pkg import b",  # a sibling module, not a name of the package
    "import maconav.pkg.b",
    "from . import b",
    "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from maconav.pkg import name",
    "x = 'import maconav.pkg'",
])
def test_one_way_imports_are_no_circle(a: str) -> None:
    graph = graph_of({"maconav": ("", True), "maconav.pkg": (PKG, True),
                      "maconav.pkg.a": (a, False), "maconav.pkg.b": ("", False)})
    assert circles(graph) == []


def test_the_circle_names_its_lines() -> None:
    graph = graph_of({"maconav": ("", True), "maconav.a": ("\n\nimport maconav.b", False),
                      "maconav.b": ("def f():\n    import maconav.a", False)})
    assert circles(graph) in (["maconav.a:3 → maconav.b:2 → maconav.a"],
                              ["maconav.b:2 → maconav.a:3 → maconav.b"])
