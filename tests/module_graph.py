"""The import graph of ``src/maconav``, read from source with ``ast`` (nothing is imported).

An edge ``a → b`` means module ``a`` imports ``b``, wherever the import sits (module level,
inside a function, under ``try``), except under ``if TYPE_CHECKING:``, which never runs.
Relative imports resolve against the importing module's package, and
``importlib.import_module("...")`` / ``__import__("...")`` calls with a literal name count
(an f-string whose tail is computed, like ``f"{__name__}.{name}"``, counts as an edge to
every direct submodule of the package its literal head names).

``from pkg import y`` is an edge to ``pkg.y`` when that is a module, and to ``pkg`` (the
namespace the name is read from) otherwise. ``import a.b.c`` is an edge to ``a.b.c`` alone:
Python initialises the parents first, but a submodule that imports a sibling while its
package's ``__init__`` runs is not a circle.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import networkx as nx

SRC = Path(__file__).resolve().parents[1] / "src" / "maconav"


@dataclass(frozen=True)
class Import:
    """One imported name, as written: ``target`` a dotted module or module.attribute."""

    target: str
    line: int
    #: ``from base import name``: the base (so ``target`` may be a name in it)
    base: str | None = None


def module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def module_paths() -> dict[str, Path]:
    """Every module of the maconav package, by dotted name."""
    return {module_name(p): p for p in sorted(SRC.rglob("*.py"))}


def resolve(module: str | None, level: int, package: str) -> str:
    """The absolute name of ``from <level dots><module> import ...`` inside ``package``."""
    if level == 0:
        return module or ""
    base = package.split(".")
    base = base[: len(base) - (level - 1)] if level > 1 else base
    return ".".join([*base, module] if module else base)


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _literal_head(node: ast.expr, module: str) -> tuple[str, bool] | None:
    """A constant module name, or the literal head of an f-string (``__name__`` known)
    and whether a computed part follows it."""
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return node.value, False
    if not isinstance(node, ast.JoinedStr):
        return None
    head = ""
    for part in node.values:
        if isinstance(part, ast.Constant) and isinstance(part.value, str):
            head += part.value
        elif (isinstance(part, ast.FormattedValue) and isinstance(part.value, ast.Name)
              and part.value.id == "__name__"):
            head += module
        else:
            return head, True
    return head, False


class _Collector(ast.NodeVisitor):
    def __init__(self, module: str, package: str, type_checking: bool) -> None:
        self.module, self.package, self.type_checking = module, package, type_checking
        self.found: list[Import] = []

    def visit_If(self, node: ast.If) -> None:
        if _is_type_checking(node.test) and not self.type_checking:
            for child in node.orelse:
                self.visit(child)
            return
        self.generic_visit(node)

    def visit_Import(self, node: ast.Import) -> None:
        self.found += [Import(alias.name, node.lineno) for alias in node.names]

    def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
        base = resolve(node.module, node.level, self.package)
        self.found += [Import(f"{base}.{alias.name}", node.lineno, base)
                       for alias in node.names if alias.name != "*"]
        if any(alias.name == "*" for alias in node.names):
            self.found.append(Import(base, node.lineno))

    def visit_Call(self, node: ast.Call) -> None:
        func = node.func
        called = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
        if called in ("import_module", "__import__") and node.args:
            head = _literal_head(node.args[0], self.module)
            if head is not None:
                name, computed = head
                self.found.append(Import(f"{name}*" if computed else name, node.lineno))
        self.generic_visit(node)


def imports(source: str, module: str, is_package: bool = False,
            type_checking: bool = False) -> list[Import]:
    """Every import in ``source`` read as the module ``module`` (``if TYPE_CHECKING:``
    blocks only with ``type_checking``). A target ending in ``*`` is a computed name
    under that literal prefix."""
    return list(_imports(source, module, is_package, type_checking))


@cache
def _imports(source: str, module: str, is_package: bool,
             type_checking: bool) -> tuple[Import, ...]:
    collector = _Collector(module, module if is_package else module.rpartition(".")[0],
                           type_checking)
    collector.visit(ast.parse(source))
    return tuple(collector.found)


def internal_targets(imp: Import, modules: set[str]) -> Iterator[str]:
    """The maconav modules one import loads (nothing for third-party imports)."""
    if imp.target.endswith("*"):
        prefix = imp.target[:-1]
        package = prefix.rpartition(".")[0] if not prefix.endswith(".") else prefix[:-1]
        yield from (m for m in modules if m.startswith(prefix) and
                    m.rpartition(".")[0] == package)
    elif imp.target in modules:
        yield imp.target
    elif imp.base is not None and imp.base in modules:
        yield imp.base  # a name read from the module or package ``base``


def graph_of(sources: dict[str, tuple[str, bool]], type_checking: bool = False) -> nx.DiGraph:
    """The import graph of modules given as name → (source, is_package); each edge keeps
    the line of its first import."""
    graph = nx.DiGraph()
    graph.add_nodes_from(sources)
    for module, (source, is_package) in sources.items():
        for imp in imports(source, module, is_package, type_checking):
            for target in internal_targets(imp, set(sources)):
                if target != module and not graph.has_edge(module, target):
                    graph.add_edge(module, target, line=imp.line)
    return graph


@cache
def _sources() -> dict[str, tuple[str, bool]]:
    return {name: (path.read_text(encoding="utf-8"), path.name == "__init__.py")
            for name, path in module_paths().items()}


def sources() -> dict[str, tuple[str, bool]]:
    """Every module of ``src/maconav``: name → (source, is_package)."""
    return dict(_sources())


def import_graph() -> nx.DiGraph:
    """The import graph of ``src/maconav``."""
    return graph_of(sources())


def circles(graph: nx.DiGraph) -> list[str]:
    """One circle per strongly connected group of modules, written ``a:LINE → b:LINE → a``."""
    found = []
    for group in nx.strongly_connected_components(graph):
        if len(group) < 2:
            continue
        cycle = nx.find_cycle(graph.subgraph(group))
        found.append(" → ".join(f"{a}:{graph.edges[a, b]['line']}" for a, b in cycle)
                     + f" → {cycle[0][0]}")
    return sorted(found)


def with_parents(modules: set[str]) -> set[str]:
    """Importing ``a.b.c`` runs ``a`` and ``a.b`` first: the modules and their packages."""
    out = set(modules)
    for name in modules:
        parts = name.split(".")
        out.update(".".join(parts[:i]) for i in range(1, len(parts)))
    return out


def external_imports(source: str, module: str, is_package: bool, modules: set[str],
                     type_checking: bool = False) -> list[Import]:
    """The imports of one module that name no maconav module (third-party, stdlib)."""
    return [imp for imp in imports(source, module, is_package, type_checking)
            if not any(internal_targets(imp, modules))]
