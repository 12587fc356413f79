"""systems/abcd's own imports, read with ast: no circle, no facade, none inside a function."""

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[2] / "systems" / "abcd"


def _modules() -> dict[str, Path]:
    modules = {}
    for path in PACKAGE.rglob("*.py"):
        parts = path.relative_to(PACKAGE.parents[1]).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        modules[name] = path
    return modules


def _imports(name: str, path: Path):
    """(line, imported module, inside a function) of every import of a project module."""
    tree = ast.parse(path.read_text())
    functions = [f for f in ast.walk(tree) if isinstance(f, ast.FunctionDef | ast.AsyncFunctionDef)]
    inside = {id(node) for f in functions for node in ast.walk(f)}
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module:
            base = node.module
            if node.level:
                package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
                base = ".".join(package[:len(package) - node.level + 1] + [node.module])
            targets = [base] + [f"{base}.{a.name}" for a in node.names]
        else:
            continue
        for target in targets:
            if target.split(".")[0] in ("systems", "diagrams", "studies"):
                yield node.lineno, target, id(node) in inside


def test_no_circle_no_facade_and_no_function_level_import_in_systems_abcd():
    modules = _modules()
    edges, problems = {}, []
    for name, path in modules.items():
        for line, target, in_function in _imports(name, path):
            where = f"{path.relative_to(PACKAGE.parents[1])}:{line}"
            if in_function:
                problems.append(f"{where} imports {target} inside a function")
            if target in modules and target != name:
                edges.setdefault(name, set()).add(target)
                if modules[target].name == "__init__.py" and name.startswith(target + "."):
                    problems.append(f"{where} imports its own package's __init__ ({target})")
    assert not problems, "\n".join(problems)
    state: dict[str, int] = {}  # 1 on the path, 2 done

    def visit(node, path):
        state[node] = 1
        for nxt in sorted(edges.get(node, ())):
            assert state.get(nxt) != 1, f"import circle: {' -> '.join(path + [nxt])}"
            if nxt not in state:
                visit(nxt, path + [nxt])
        state[node] = 2

    for name in sorted(modules):
        if name not in state:
            visit(name, [name])
