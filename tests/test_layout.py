"""The layout: no import cycle among the project's modules, no module reaching into another's
private names, and the model package on the standard library only (it runs inside the FMUs)."""

import ast
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("mamr_cosim", "fmu_src")


def _modules():
    out = {}
    for pkg in PACKAGES:
        for path in (ROOT / pkg).rglob("*.py"):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = path
    return out


def _imports(name, path, modules):
    """(imported project module, names taken from it) for every import statement, at any depth."""
    tree = ast.parse(path.read_text())
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                found.append((alias.name, []))
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            names = [a.name for a in node.names]
            # "from pkg import module" imports the module
            subs = [f"{target}.{n}" for n in names if f"{target}.{n}" in modules]
            found.append((target, [n for n in names if f"{target}.{n}" not in modules]))
            found.extend((s, []) for s in subs)
    return [(t, names) for t, names in found if t in modules]


def _graph():
    modules = _modules()
    return modules, {name: _imports(name, path, modules) for name, path in modules.items()}


def _cycles(graph):
    """Every cycle a depth-first walk meets (a package importing its own submodules is none)."""
    edges = {m: sorted({t for t, _ in deps if t != m and not m.startswith(t + ".")})
             for m, deps in graph.items()}
    cycles, state = [], {}

    def visit(m, stack):
        state[m] = "open"
        stack.append(m)
        for t in edges[m]:
            if state.get(t) == "open":
                cycles.append(stack[stack.index(t):] + [t])
            elif t not in state:
                visit(t, stack)
        stack.pop()
        state[m] = "done"

    for m in sorted(edges):
        if m not in state:
            visit(m, [])
    return cycles


def test_no_import_cycle_among_the_modules():
    _, graph = _graph()
    cycles = _cycles(graph)
    assert not cycles, "import cycles: " + "; ".join(" -> ".join(c) for c in cycles)


def test_the_walker_sees_a_cycle(tmp_path, monkeypatch):
    """The check is not vacuous: two modules importing each other (one inside a function) are a cycle."""
    pkg = tmp_path / "mamr_cosim"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from .b import x\n")
    (pkg / "b.py").write_text("def f():\n    from . import a\n")
    (pkg / "c.py").write_text("from .a import _hidden\n")
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    monkeypatch.setattr(sys.modules[__name__], "PACKAGES", ("mamr_cosim",))
    _, graph = _graph()
    assert _cycles(graph) == [["mamr_cosim.a", "mamr_cosim.b", "mamr_cosim.a"]]
    assert ("mamr_cosim.a", ["_hidden"]) in graph["mamr_cosim.c"]


def test_no_module_imports_another_modules_private_names():
    _, graph = _graph()
    bad = [f"{m} imports {n} from {t}" for m, deps in graph.items() for t, names in deps
           for n in names if n.startswith("_") and t != m]
    assert not bad, "; ".join(bad)


def test_the_model_package_uses_the_standard_library_only():
    modules, graph = _graph()
    model = {m: p for m, p in modules.items() if m.startswith("mamr_cosim.model")}
    for name, path in model.items():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level == 0:
                top = (node.module or "").split(".")[0]
                assert top in sys.stdlib_module_names, f"{name} imports {node.module}"
            elif isinstance(node, ast.Import):
                for a in node.names:
                    assert a.name.split(".")[0] in sys.stdlib_module_names, f"{name} imports {a.name}"
            elif isinstance(node, ast.ImportFrom) and node.level > 1:
                raise AssertionError(f"{name} imports from outside the model package")
