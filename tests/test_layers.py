"""The house's rule, read from the source with the stdlib's ``ast``: hsmc_mj's imports form no
circle, and each floor imports only floors below it (docs/architecture.md draws them).

Which imports count: every ``import``/``from ... import`` of an hsmc_mj module, at module level
*and* inside functions (a lazy import is still a dependency: it only moves the moment it is
paid), but not those under ``if TYPE_CHECKING:`` (annotations only: nothing runs them). A
module that only stands for a moved one (its body sets ``sys.modules[__name__]`` to the new
module, so old import paths keep working) is left out: it is the new module under an old name.

Run it alone to see the floors and any arrow that runs up: ``python tests/test_layers.py``.
"""

from __future__ import annotations

import ast
import sys
from collections import defaultdict
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "hsmc_mj"

#: the floors from the ground up: a module belongs to the first floor one of whose prefixes it
#: starts with (a prefix is a module or a package); a floor may import its own and lower floors
FLOORS: list[tuple[str, tuple[str, ...]]] = [
    ("ground", ("hsmc_mj.base", "hsmc_mj.errors", "hsmc_mj.compilable", "hsmc_mj.palette")),
    ("plant", ("hsmc_mj.plant",)),
    ("controllers", ("hsmc_mj.controllers",)),
    ("loop", ("hsmc_mj.loop",)),
    ("analysis", ("hsmc_mj.analysis",)),
    ("kinds", ("hsmc_mj.kinds",)),
    ("scenario", ("hsmc_mj.scenario",)),
    ("recorders", ("hsmc_mj.recorders",)),
    ("studies", ("hsmc_mj.studies",)),
    ("viewing", ("hsmc_mj.viewing",)),
    ("drivers", ("hsmc_mj.api", "hsmc_mj.env")),
    ("cli", ("hsmc_mj.cli",)),
    ("top", ("hsmc_mj.reference", "hsmc_mj")),
]


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _alias_of(module: str, tree: ast.Module) -> str | None:
    """The module a moved module stands for (its body sets ``sys.modules[__name__]`` to the
    module it imports ``as _moved``), else None."""
    if not any(isinstance(n, ast.Assign) and "sys.modules[__name__]" in ast.unparse(n.targets[0])
               for n in tree.body):
        return None
    for n in tree.body:
        if isinstance(n, ast.ImportFrom) and n.names[0].asname == "_moved":
            base = module.split(".")[: -n.level]
            return ".".join(base + ([n.module] if n.module else []) + [n.names[0].name])
    raise AssertionError(f"{module} sets sys.modules[__name__] but imports no `... as _moved`")


def _imports(node: ast.AST):
    """The Import/ImportFrom nodes under ``node``, skipping ``if TYPE_CHECKING:`` bodies."""
    if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
        yield from (n for orelse in node.orelse for n in _imports(orelse))
        return
    if isinstance(node, (ast.Import, ast.ImportFrom)):
        yield node
        return
    for child in ast.iter_child_nodes(node):
        yield from _imports(child)


def _targets(module: str, is_package: bool, node: ast.AST, known: set[str]) -> set[str]:
    """The hsmc_mj modules an import node names (a name imported from a package that is a
    submodule counts as that submodule)."""
    if isinstance(node, ast.Import):
        names = [a.name for a in node.names]
    else:
        if node.level:
            base = module.split(".") if is_package else module.split(".")[:-1]
            base = base[: len(base) - (node.level - 1)]
            prefix = ".".join(base + ([node.module] if node.module else []))
        else:
            prefix = node.module or ""
        names = [f"{prefix}.{a.name}" if f"{prefix}.{a.name}" in known else prefix for a in node.names]
    out = set()
    for name in names:
        while name not in known and "." in name:
            name = name.rsplit(".", 1)[0]
        if name in known and name != module:
            out.add(name)
    return out


def import_graph() -> dict[str, set[str]]:
    """module -> the hsmc_mj modules it imports (the counted imports, see the module's doc)."""
    trees = {module_name(p): (p, ast.parse(p.read_text(encoding="utf-8"))) for p in PACKAGE.rglob("*.py")}
    known = set(trees)
    aliases = {m: a for m, (_, tree) in trees.items() if (a := _alias_of(m, tree))}
    graph: dict[str, set[str]] = defaultdict(set)
    for m, (path, tree) in trees.items():
        if m in aliases:
            continue
        graph[m]  # every module is a node
        for node in _imports(tree):
            # an import through an old path is an import of the module it stands for
            graph[m] |= {aliases.get(t, t) for t in _targets(m, path.name == "__init__.py", node, known)}
    return dict(graph)


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(found)


def floor_of(module: str) -> int:
    for i, (_, prefixes) in enumerate(FLOORS):
        # the bare package name is the top floor's own module (its __init__), never a prefix
        if any(module == p or (p != "hsmc_mj" and module.startswith(p + ".")) for p in prefixes):
            return i
    raise LookupError(f"{module} is on no floor: add it to FLOORS in tests/test_layers.py")


def upward(graph: dict[str, set[str]]) -> list[str]:
    """Each import from a floor to a floor above it, as ``a (floor) -> b (floor)``."""
    out = []
    for m in sorted(graph):
        for t in sorted(graph[m]):
            if floor_of(t) > floor_of(m):
                out.append(f"{m} ({FLOORS[floor_of(m)][0]}) -> {t} ({FLOORS[floor_of(t)][0]})")
    return out


def test_the_reader_sees_a_known_import():
    """The parser is not blind: known arrows of the code are found (and a TYPE_CHECKING one is not)."""
    graph = import_graph()
    assert "hsmc_mj.plant.model" in graph["hsmc_mj.loop.simulation"]
    assert "hsmc_mj.base.safe_input" in graph["hsmc_mj.plant.model_checks"]
    assert "hsmc_mj.plant.model_checks" in graph["hsmc_mj.plant.model"]
    assert "hsmc_mj.scenario.runner" in graph["hsmc_mj.api"]  # a function-local import counts
    # api.py's `if TYPE_CHECKING: from .recorders.readback import Recording` is left out
    assert "hsmc_mj.recorders.readback" in graph["hsmc_mj.api"]  # ...but load() imports it lazily


def test_no_import_circle_outside_the_loop():
    """No circle of imports among hsmc_mj's modules, except inside loop/ (being made one stepper)."""
    found = [c for c in circles(import_graph()) if not all(m.startswith("hsmc_mj.loop.") for m in c)]
    assert found == []


def test_no_import_circle():
    """No circle of imports at all, loop/ included (the one stepper removed its last two)."""
    assert circles(import_graph()) == []


def test_every_module_is_on_a_floor_and_imports_only_below():
    graph = import_graph()
    for m in graph:
        floor_of(m)
    assert upward(graph) == []


if __name__ == "__main__":
    g = import_graph()
    for i, (name, prefixes) in reversed(list(enumerate(FLOORS))):
        print(f"{i:2d} {name:12s} {', '.join(prefixes)}")
    print("circles:", *circles(g) or ["none"], sep="\n  ")
    print("upward imports:", *upward(g) or ["none"], sep="\n  ")
    sys.exit(1 if circles(g) or upward(g) else 0)
