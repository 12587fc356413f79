"""studies/ by study: no study imports another study or a benchmark, at most a dozen
top-level modules (circles, layers and function-level imports: tests/test_layers.py)."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2] / "studies"
PROJECT = ("studies", "systems", "diagrams")
OPTIONAL = ("casadi", "dask", "distributed", "numba")
STUDY_PACKAGES = ("chapter2", "chapter3", "chapter4", "beyond", "compare", "bench")


def _modules() -> dict[str, Path]:
    modules = {}
    for path in ROOT.rglob("*.py"):
        parts = ("studies",) + path.relative_to(ROOT).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        modules[name] = path
    return modules


def _imports(path: Path, top_level: bool):
    tree = ast.parse(path.read_text())
    nodes = tree.body if top_level else [n for n in ast.walk(tree)
                                         if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef)]
    found = []
    for node in nodes:
        for sub in ([node] if top_level else ast.walk(node)):
            if isinstance(sub, ast.ImportFrom) and sub.module:
                found += [sub.module] + [f"{sub.module}.{a.name}" for a in sub.names]
            elif isinstance(sub, ast.Import):
                found += [a.name for a in sub.names]
    return found



def test_no_study_imports_another_study_or_a_benchmark():
    for name, path in _modules().items():
        own = name.split(".")[1] if name.count(".") else None
        for imported in _imports(path, True):
            parts = imported.split(".")
            if parts[0] == "studies" and len(parts) > 1 and parts[1] in STUDY_PACKAGES:
                assert parts[1] == own, f"{name} imports {imported}"



def test_at_most_a_dozen_top_level_modules():
    entries = [p for p in ROOT.iterdir() if p.suffix == ".py" or (p / "__init__.py").exists()]
    assert len(entries) <= 12, sorted(p.name for p in entries)
