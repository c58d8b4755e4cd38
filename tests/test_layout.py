"""The layout: the layers import downwards only (model <- FMU slaves <- cosim <- parking <- hil,
studies, API, CLI), no import cycle among the project's modules, no module reaching into another's
private names, the model package on the standard library only (it runs inside the FMUs), and a
co-simulation core that names no role or variable of this robot."""

import ast
import os
import re
import subprocess
import sys
from pathlib import Path

from mamr_cosim.model import Plant, PlantParams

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


_GRAPHS = {}


def _graph():
    key = (ROOT, PACKAGES)      # the walker's own tests point ROOT at a planted package
    if key not in _GRAPHS:
        modules = _modules()
        _GRAPHS[key] = modules, {name: _imports(name, path, modules) for name, path in modules.items()}
    return _GRAPHS[key]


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


def _optional_cython(tree):
    """The import statements of the one optional package the model may name: Cython.

    An optional compiled build types the plant's loop and the sensor (model/plant.pxd,
    model/sensor.pxd); the source stays
    the pure-Python model.  Allowed: ``import cython`` in a ``try`` that catches
    ImportError (the FMUs and the pure build run without Cython), and ``from
    cython.cimports... import`` under ``if cython.compiled:`` (Cython resolves that branch
    when it compiles; Python never runs it).
    """
    allowed = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Try) and any(isinstance(h.type, ast.Name) and h.type.id == "ImportError"
                                             for h in node.handlers):
            allowed |= {id(n) for n in node.body
                        if isinstance(n, ast.Import) and [a.name for a in n.names] == ["cython"]}
        elif isinstance(node, ast.If) and ast.unparse(node.test) == "cython.compiled":
            allowed |= {id(n) for n in node.body
                        if isinstance(n, ast.ImportFrom) and (n.module or "").startswith("cython.cimports.")}
    return allowed


def test_the_model_package_uses_the_standard_library_only():
    modules, graph = _graph()
    model = {m: p for m, p in modules.items() if m.startswith("mamr_cosim.model")}
    for name, path in model.items():
        tree = ast.parse(path.read_text())
        optional = _optional_cython(tree)
        for node in ast.walk(tree):
            if id(node) in optional:
                continue
            if isinstance(node, ast.ImportFrom) and node.level == 0:
                top = (node.module or "").split(".")[0]
                assert top in sys.stdlib_module_names, f"{name} imports {node.module}"
            elif isinstance(node, ast.Import):
                for a in node.names:
                    assert a.name.split(".")[0] in sys.stdlib_module_names, f"{name} imports {a.name}"
            elif isinstance(node, ast.ImportFrom) and node.level > 1:
                raise AssertionError(f"{name} imports from outside the model package")


def test_the_optional_cython_import_is_only_that_form():
    tree = ast.parse("try:\n    import cython\nexcept ImportError:\n    cython = None\n"
                     "if cython.compiled:\n    from cython.cimports.libc.math import sin\n"
                     "import cython\nfrom cython.cimports.libc.math import cos\n")
    imports = sorted((n for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom))),
                     key=lambda n: n.lineno)
    assert [id(n) in _optional_cython(tree) for n in imports] == [True, True, False, False]


def test_the_model_runs_without_cython():
    code = ("import sys; sys.modules['cython'] = None\n"
            "from mamr_cosim.model import Plant, PlantParams\n"
            "plant = Plant(PlantParams()); plant.step(6.0, False, False, 0.01); print(repr(plant.u))")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    plant = Plant(PlantParams())
    plant.step(6.0, False, False, 0.01)
    assert out.stdout.strip() == repr(plant.u) and plant.u > 0.0


# ---------------------------------------------------------------------------- the layers
#: each layer (lowest first) by module-name prefixes; a module may import its own layer and those below
LAYERS = (
    ("model", ("mamr_cosim.model", "mamr_cosim.errors", "mamr_cosim.record", "mamr_cosim.defaults",
               # where things are: the per-user cache, the shipped firmware and references (stdlib only)
               "mamr_cosim.cache", "mamr_cosim.shipped",
               # the model compiled by Cython and the import hook that serves it (stdlib only)
               "mamr_cosim.compiled",
               # values computed from files, remembered while the files are unchanged (stdlib only)
               "mamr_cosim.file_memo")),
    ("fmu slaves", ("fmu_src", "mamr_cosim.fmu")),
    ("cosim", ("mamr_cosim.cosim",)),
    ("parking", ("mamr_cosim.parking", "mamr_cosim.params_file",
                 # compatibility modules that re-export the parking layer's names
                 "mamr_cosim.system", "mamr_cosim.runner", "mamr_cosim.scenarios", "mamr_cosim.identify")),
    ("top", ("mamr_cosim.hil", "mamr_cosim.sweep", "mamr_cosim.sweep_plots", "mamr_cosim.envelope",
             "mamr_cosim.course", "mamr_cosim.course_report",
             "mamr_cosim.fault_check", "mamr_cosim.calibrate", "mamr_cosim.calibration",
             "mamr_cosim.parameter_docs", "mamr_cosim.planning", "mamr_cosim.optimal",
             "mamr_cosim.verify", "mamr_cosim.doc_numbers", "mamr_cosim.ssp", "mamr_cosim.plots",
             "mamr_cosim.run_view", "mamr_cosim.path_plot", "mamr_cosim.api", "mamr_cosim.cli")),
)
#: the package itself only names its exports (imported on first use)
LAYER_FREE = ("mamr_cosim",)


def _layer(module):
    """Index of the layer ``module`` belongs to (the longest matching prefix), None when none."""
    best = None
    for i, (_, prefixes) in enumerate(LAYERS):
        for p in prefixes:
            if (module == p or module.startswith(p + ".")) and (best is None or len(p) > best[1]):
                best = (i, len(p))
    return None if best is None else best[0]


def _upward_imports(graph):
    bad = []
    for m, deps in graph.items():
        if m in LAYER_FREE:
            continue
        for t, _ in deps:
            if t == m or m.startswith(t + ".") or t in LAYER_FREE:
                continue
            if _layer(t) > _layer(m):
                bad.append(f"{m} ({LAYERS[_layer(m)][0]}) imports {t} ({LAYERS[_layer(t)][0]})")
    return sorted(set(bad))


def test_every_module_belongs_to_a_layer():
    modules, _ = _graph()
    loose = sorted(m for m in modules if m not in LAYER_FREE and _layer(m) is None)
    assert not loose, f"modules in no layer of LAYERS: {loose}"


def test_the_layers_import_downwards_only():
    _, graph = _graph()
    bad = _upward_imports(graph)
    assert not bad, "; ".join(bad)


def test_the_command_line_runs_through_the_parking_layer_not_the_api():
    """``mamr-cosim run`` goes cli -> parking run -> cosim: no CLI module imports the API module,
    and nothing outside the CLI imports the CLI."""
    _, graph = _graph()
    cli_to_api = [m for m, deps in graph.items() if m.startswith("mamr_cosim.cli")
                  for t, _ in deps if t == "mamr_cosim.api"]
    assert not cli_to_api, cli_to_api
    into_cli = [m for m, deps in graph.items() if not m.startswith("mamr_cosim.cli")
                for t, _ in deps if t == "mamr_cosim.cli" or t.startswith("mamr_cosim.cli.")]
    assert not into_cli, into_cli
    run_imports = graph["mamr_cosim.cli.run"]
    assert any(t == "mamr_cosim.parking.run" and "execute" in names for t, names in run_imports)


def test_the_layer_check_sees_an_upward_import(tmp_path, monkeypatch):
    """The check is not vacuous: the core importing the parking layer (inside a function) is caught."""
    pkg = tmp_path / "mamr_cosim"
    for sub in ("cosim", "parking"):
        (pkg / sub).mkdir(parents=True)
        (pkg / sub / "__init__.py").write_text("")
    (pkg / "__init__.py").write_text("")
    (pkg / "cosim" / "core.py").write_text("def f():\n    from ..parking.run import execute\n")
    (pkg / "parking" / "run.py").write_text("from ..cosim.core import f\n")
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    monkeypatch.setattr(sys.modules[__name__], "PACKAGES", ("mamr_cosim",))
    _, graph = _graph()
    assert _upward_imports(graph) == [
        "mamr_cosim.cosim.core (cosim) imports mamr_cosim.parking.run (parking)"]


#: what would name a role or a variable of this robot (the issue's grep of cosim/)
ROBOT_WORDS = re.compile(r"parked|phase|brake_1|plant\.|controller\.")


def _robot_words(folder):
    return [f"{path.relative_to(folder)}:{n}: {line.strip()}" for path in sorted(folder.rglob("*.py"))
            for n, line in enumerate(path.read_text().splitlines(), 1) if ROBOT_WORDS.search(line)]


def test_the_cosim_core_names_no_role_or_variable_of_the_robot():
    """``grep -rn "parked\\|phase\\|brake_1\\|plant\\.\\|controller\\." mamr_cosim/cosim/`` finds nothing,
    docstrings included; nor does the core tell unit kinds by their spec strings."""
    core = ROOT / "mamr_cosim" / "cosim"
    assert _robot_words(core) == []
    for path in core.rglob("*.py"):
        text = path.read_text()
        for spec in ('== "model"', 'endswith(".fmu")', '"replay:'):
            assert spec not in text, f"{path.name} tells a unit kind by its spec ({spec})"


def test_the_robot_word_check_sees_a_role(tmp_path):
    (tmp_path / "a.py").write_text('"""Feeds a.y to b.u."""\nSTOP = "controller.parked"\n')
    assert _robot_words(tmp_path) == ['a.py:2: STOP = "controller.parked"']


def test_the_cosim_core_does_not_import_the_fmu_builder():
    _, graph = _graph()
    bad = [m for m, deps in graph.items() if m.startswith("mamr_cosim.cosim")
           for t, _ in deps if t.startswith("mamr_cosim.fmu")]
    assert not bad, bad


def test_the_cosim_core_imports_nothing_of_the_robots_model():
    """Its Variable is its own: the model's tables are turned into it by the parking layer
    (``parking.model_units.unit_variables``)."""
    _, graph = _graph()
    bad = [(m, t) for m, deps in graph.items() if m.startswith("mamr_cosim.cosim")
           for t, _ in deps if t.startswith("mamr_cosim.model")]
    assert not bad, bad


# ---------------------------------------------------------------------------- sizes (issue 19)
#: the controller's parts whose functions stay short enough to read at once
CONTROLLER_PARTS = ("planner", "tracker", "supervisor", "primitives", "phases", "stuck_brake", "degraded",
                    "yielding", "fault_monitor", "monitor_rules", "monitor_stall", "monitor_verdict",
                    "monitor_windows")


def test_the_controller_loop_is_small_and_its_parts_functions_short():
    model = ROOT / "mamr_cosim" / "model"
    assert len((model / "controller.py").read_text().splitlines()) < 250
    long = []
    for part in CONTROLLER_PARTS:
        for node in ast.walk(ast.parse((model / f"{part}.py").read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                lines = node.end_lineno - node.lineno + 1
                if lines > 60:
                    long.append(f"{part}.{node.name}: {lines} lines")
    assert not long, long
