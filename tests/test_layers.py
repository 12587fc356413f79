"""The import structure, read from the source (ast, nothing imported): no circle, no upward
import between layers, no function-level import of a project module, no re-export from a leaf.

The layers, lowest first (a module may import its own layer and the ones below)::

    ground floor   systems/*.py (errors, box, validation, fileformat, weights, progress,
                   jit_modules, executors, ...)
    plants         systems.plants
    trajopt        systems.trajopt
    lqr | abcd     systems.lqr, systems.abcd (side by side: neither imports the other)
    estimation|mpc systems.estimation (output feedback), systems.mpc (MPC): both build on
                   systems.lqr, side by side
    certificates   systems.certificates (certified regions of the LQR's designs)
    diagrams       diagrams
    studies        studies

The module graph: ``import a.b`` is an edge to ``a.b``; ``from a import name`` an edge to
``a.name`` when that is a module, else to ``a`` (its ``__init__``). Every import counts, at
module level or inside a function (a function-level import only hides a circle until the
function runs), under ``if TYPE_CHECKING:`` too (the layering is the design, not only what
runs).
"""

from __future__ import annotations

import ast
import re
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("systems", "diagrams", "studies")

LAYERS = {
    "ground": 0,
    "systems.plants": 1,
    "systems.trajopt": 2,
    "systems.lqr": 3,
    "systems.abcd": 3,
    "systems.mpc": 3.5,
    "systems.estimation": 3.5,
    "systems.certificates": 3.5,
    "diagrams": 4,
    "studies": 5,
}
"""Rank of each layer; two layers of one rank never import each other."""

FUNCTION_LEVEL_ALLOWED: dict[tuple[str, str], str] = {}
"""(importing module, imported project module) -> why it is imported inside a function. Only
project modules that exist to wrap an optional dependency belong here (their import fails
without it); generated kernels are loaded by ``systems.jit_modules``, not imported."""

_NOQA_F401 = re.compile(r"#\s*noqa\s*:[^#\n]*\bF401\b")


@dataclass(frozen=True)
class Import:
    source: str
    target: str
    line: int
    function_level: bool

    def __str__(self) -> str:
        return f"{self.source} -> {self.target} ({_path(self.source)}:{self.line})"


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _path(module: str) -> str:
    return MODULES[module].relative_to(ROOT).as_posix()


def _find_modules() -> dict[str, Path]:
    found = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            if "__pycache__" not in path.parts:
                found[_module_name(path)] = path
    return found


MODULES = _find_modules()


def _resolve(module: str, node: ast.ImportFrom) -> str:
    """The absolute name of ``from ... import`` (relative imports resolved)."""
    if not node.level:
        return node.module or ""
    is_package = MODULES[module].name == "__init__.py"
    base = module.split(".")
    base = base[: len(base) - node.level + (1 if is_package else 0)]
    return ".".join(base + ([node.module] if node.module else []))


class _Collector(ast.NodeVisitor):
    def __init__(self, module: str):
        self.module = module
        self.depth = 0
        self.imports: list[Import] = []
        self.seen: set[tuple[str, int]] = set()

    def _add(self, target: str, line: int) -> None:
        if target in MODULES and (target, line) not in self.seen:  # one per line and target
            self.seen.add((target, line))
            self.imports.append(Import(self.module, target, line, self.depth > 0))

    def _function(self, node) -> None:
        self.depth += 1
        self.generic_visit(node)
        self.depth -= 1

    visit_FunctionDef = visit_AsyncFunctionDef = visit_Lambda = _function

    def visit_Import(self, node: ast.Import) -> None:
        for alias in node.names:
            self._add(alias.name, node.lineno)

    def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
        base = _resolve(self.module, node)
        for alias in node.names:
            submodule = f"{base}.{alias.name}"
            self._add(submodule if submodule in MODULES else base, node.lineno)


def _collect() -> list[Import]:
    imports = []
    for module, path in MODULES.items():
        collector = _Collector(module)
        collector.visit(ast.parse(path.read_text(), filename=str(path)))
        imports.extend(collector.imports)
    return imports


IMPORTS = _collect()


def _layer(module: str) -> str | None:
    parts = module.split(".")
    if parts[0] != "systems":
        return parts[0]
    if len(parts) == 1 or MODULES[module].parent == ROOT / "systems":
        return "ground"
    layer = ".".join(parts[:2])
    return layer if layer in LAYERS else None


def strongly_connected(graph: dict[str, set[str]]) -> list[list[str]]:
    """Tarjan's strongly connected components with more than one module (or a self-loop)."""
    index, low, on_stack, stack, found = {}, {}, set(), [], []
    counter = 0
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, successors = work[-1]
            advanced = False
            for succ in successors:
                if succ not in index:
                    index[succ] = low[succ] = counter
                    counter += 1
                    stack.append(succ)
                    on_stack.add(succ)
                    work.append((succ, iter(sorted(graph[succ]))))
                    advanced = True
                    break
                if succ in on_stack:
                    low[node] = min(low[node], index[succ])
            if advanced:
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                if len(component) > 1 or node in graph[node]:
                    found.append(sorted(component))
    return sorted(found)


def _graph() -> dict[str, set[str]]:
    graph = {module: set() for module in MODULES}
    for edge in IMPORTS:
        graph[edge.source].add(edge.target)
    return graph


def _cycle_report(component: list[str]) -> str:
    members = set(component)
    edges = sorted({str(e) for e in IMPORTS if e.source in members and e.target in members})
    return (f"circle of {len(component)}: {', '.join(component)}\n    "
            + "\n    ".join(edges))


def test_the_module_graph_has_no_circle():
    circles = strongly_connected(_graph())
    if circles:
        pytest.fail(f"{len(circles)} import circle(s) (every edge inside each listed):\n"
                    + "\n".join(_cycle_report(c) for c in circles), pytrace=False)


def test_every_module_has_a_layer():
    unplaced = sorted(m for m in MODULES if _layer(m) is None)
    assert not unplaced, f"modules in no layer (add their package to LAYERS): {unplaced}"


def against_layers(imports: list[Import]) -> list[str]:
    """The imports that go up a layer, or across between two layers of one rank."""
    wrong = []
    for edge in imports:
        a, b = _layer(edge.source), _layer(edge.target)
        if a is None or b is None or a == b:
            continue
        if LAYERS[b] >= LAYERS[a]:
            kind = "upward" if LAYERS[b] > LAYERS[a] else "across"
            wrong.append(f"{kind} {a} -> {b}: {edge}")
    return sorted(wrong)


def test_no_import_goes_up_a_layer_or_across_lqr_and_abcd():
    wrong = against_layers(IMPORTS)
    if wrong:
        pytest.fail(f"{len(wrong)} import(s) against the layers:\n" + "\n".join(wrong),
                    pytrace=False)


def test_no_function_level_import_of_a_project_module():
    hidden = [e for e in IMPORTS
              if e.function_level and (e.source, e.target) not in FUNCTION_LEVEL_ALLOWED]
    if hidden:
        pytest.fail(f"{len(hidden)} function-level import(s) of project modules (import at the "
                    "top; a circle they hide shows in test_the_module_graph_has_no_circle):\n"
                    + "\n".join(sorted(map(str, hidden))), pytrace=False)



def test_no_submodule_imports_its_own_package_facade():
    """(``__main__`` is the package's entry point, run after its ``__init__``: it may.)"""
    wrong = [e for e in IMPORTS
             if MODULES[e.source].name not in ("__init__.py", "__main__.py")
             and MODULES[e.target].name == "__init__.py" and e.source.startswith(e.target + ".")]
    if wrong:
        pytest.fail(f"{len(wrong)} import(s) of a module's own package __init__ (import the "
                    "submodule that defines the name):\n" + "\n".join(sorted(map(str, wrong))),
                    pytrace=False)


def _noqa_re_exports(module: str) -> list[str]:
    """``from ... import`` statements at the top of ``module`` that carry ``noqa: F401`` (on
    any of their lines): names imported for others to import from here."""
    text = MODULES[module].read_text()
    lines = text.splitlines()
    found = []
    for node in ast.parse(text).body:
        if isinstance(node, ast.ImportFrom):
            span = lines[node.lineno - 1:node.end_lineno]
            if any(_NOQA_F401.search(line) for line in span):
                found.append(f"{module} ({_path(module)}:{node.lineno}): {span[0].strip()}")
    return found


def test_no_leaf_module_re_exports_with_noqa_f401():
    found = [line for module, path in MODULES.items() if path.name != "__init__.py"
             for line in _noqa_re_exports(module)]
    if found:
        pytest.fail(f"{len(found)} re-export(s) with noqa: F401 outside __init__ files (import "
                    "from the defining module; __init__ files are the only facades):\n"
                    + "\n".join(found), pytrace=False)


def test_the_graph_reader_finds_circles_and_reads_imports():
    """The reader itself, on a small graph and on this file's own kind of imports."""
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}, "e": {"e"}, "f": set()}
    assert strongly_connected(graph) == [["a", "b", "c"], ["e"]]
    tree = ast.parse("from systems import box\nfrom systems.abcd import UniformGrid\n"
                     "def f():\n    import systems.plants.plant\n")
    collector = _Collector("studies.harness.console")
    collector.visit(tree)
    assert [(i.target, i.function_level) for i in collector.imports] == [
        ("systems.box", False), ("systems.abcd", False), ("systems.plants.plant", True)]
    assert [_layer(m) for m in ("systems", "systems.errors", "systems.plants.plant",
                                "systems.abcd.grid", "diagrams.closed_loop", "studies")] == [
        "ground", "ground", "systems.plants", "systems.abcd", "diagrams", "studies"]
    made_up = [Import("systems.box", "systems.plants.plant", 1, False),
               Import("systems.lqr.tracker", "systems.abcd.grid", 2, False),
               Import("diagrams.closed_loop", "systems.lqr.tracker", 3, False)]
    assert [w.split(":")[0] for w in against_layers(made_up)] == [
        "across systems.lqr -> systems.abcd", "upward ground -> systems.plants"]
