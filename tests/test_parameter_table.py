"""One parameter table: each parameter declared once (model/params.py), everything else made from it.

The FMU variable tables, the parameter-file and ``--set`` checks and docs/parameters.md
come from the declarations; a walk over the package finds a parameter's name written as a
string literal anywhere else (``{"mu_k": 0.2}``, ``values["m"]``, ``("x0", "y0")``), where
a table attribute (``PLANT.mu_k.name``) or a field (``p.mu_k``) says the same and is checked.
"""

import ast
import math
import re
from dataclasses import asdict, fields
from pathlib import Path

import pytest

from mamr_cosim.errors import ConfigError
from mamr_cosim.model import ParameterError, PlantParams, SensorParams
from mamr_cosim.model.controller import DEFAULT_TARGET
from mamr_cosim.model.interface import CONTROLLER_PARAMETERS, PLANT_PARAMETERS, SENSOR_PARAMETERS
from mamr_cosim.model.params import (
    CONTROLLER,
    MONITOR,
    MOVERS,
    OBSTACLES,
    PLANT,
    POSE,
    SENSOR,
    TARGET,
    WAYPOINTS,
    MonitorParams,
)
from mamr_cosim.params_file import check_settings

ROOT = Path(__file__).resolve().parent.parent
ROOTS = ("mamr_cosim", "fmu_src")
DECLARATION = "mamr_cosim/model/params.py"
TABLES = (PLANT, POSE, CONTROLLER, TARGET, (WAYPOINTS, OBSTACLES, MOVERS), SENSOR, MONITOR)
NAMES = frozenset(p.name for table in TABLES for p in table)

#: literals spelled like a parameter that mean something else there
OTHER_MEANINGS = {
    ("mamr_cosim/fmu/build.py", "m"): "the unit metre in the SI unit table",
    ("mamr_cosim/model/interface.py", "m"): "the unit metre of an input or output",
    ("mamr_cosim/parking/schedule_unit.py", "m"): "the unit metre of an input",
    ("mamr_cosim/model/interface.py", "fault"): "the controller's output: the fault it concluded (a code)",
    ("mamr_cosim/model/interface.py", "fault_time"): "the controller's output: when it concluded it",
    ("mamr_cosim/sweep.py", "fault"): "a sweep row's column: the fault the controller concluded",
    ("mamr_cosim/sweep.py", "seed"): "the seed of a sweep file's Monte Carlo sample",
    ("mamr_cosim/cli/sweep.py", "fault"): "a sweep row's column",
    ("mamr_cosim/cli/run.py", "fault"): "a run summary's key: the fault concluded",
    ("mamr_cosim/cli/run.py", "fault_time"): "a run summary's key: when it was concluded",
    ("mamr_cosim/doc_numbers.py", "fault_time"): "a run summary's key and a docs marker's field",
    ("mamr_cosim/parking/outcome.py", "fault"): "a summary key and sweep column: the fault concluded",
    ("mamr_cosim/parking/outcome.py", "fault_time"): "a summary key and sweep column: when it was concluded",
    ("mamr_cosim/parking/manoeuvre.py", "waypoints"): "the run record's list of waypoints",
    ("mamr_cosim/run_view.py", "waypoints"): "the run record's list of waypoints, not the FMU's string",
    ("mamr_cosim/run_view.py", "obstacles"): "the run record's list of obstacle specs",
    ("mamr_cosim/run_view.py", "fault"): "a run summary's key: the fault the controller concluded",
    ("mamr_cosim/run_view.py", "fault_time"): "a run summary's key: when the controller concluded it",
    ("mamr_cosim/hil/adapter.py", "latency"): "the serial link's latency statistics",
    ("mamr_cosim/hil/natnet_tracker.py", "latency"): "the NatNet stream's latency statistics",
    ("mamr_cosim/hil/cli.py", "latency"): "an option of the simulated NatNet server",
    ("mamr_cosim/hil/cli.py", "seed"): "an option of the simulated NatNet server",
    ("mamr_cosim/hil/protocol_vrobot.py", "seed"): "an option of a vrobot:// URL",
    ("mamr_cosim/model/waypoints.py", "b"): "the waypoint direction 'b' (back)",
    ("mamr_cosim/model/state.py", "window"): "the controller state's pose window, a field of its estimates",
    ("mamr_cosim/model/fault_monitor.py", "fault"): "a key of the monitor's saved state",
    ("mamr_cosim/model/fault_monitor.py", "fault_time"): "a key of the monitor's saved state",
    ("mamr_cosim/parking/manoeuvre.py", "obstacles"): "the run record's list of obstacle specs",
    ("mamr_cosim/sweep.py", "obstacles"): "the sweep's [[obstacle]] specs in a worker's job",
    ("mamr_cosim/parking/movers.py", "movers"): "the movers unit's name in a system (MOVERS_UNIT)",
    ("mamr_cosim/hil/cli.py", "obstacles"): "NatNetServer's keyword of the obstacle bodies it streams",
    ("mamr_cosim/hil/natnet_url.py", "obstacles"): "the natnet:// URL's option naming the obstacle bodies",
    ("mamr_cosim/course.py", "movers"): "a [[course]] table's key: how many movers a draw has",
    ("mamr_cosim/course_report.py", "obstacles"): "the course rows' column of a draw's obstacle specs",
    ("mamr_cosim/optimal/benchmark.py", "obstacles"): "the optimal result's list of obstacle specs",
    ("mamr_cosim/optimal/plot.py", "obstacles"): "the optimal result's list of obstacle specs",
}

#: literals in modules that other changes restructure at the same time (issue 19: the
#: controller's parts, the fault rules, the co-simulation core, the CLI package); each is
#: to become a table attribute there, and this list is to shrink to nothing
PENDING = {}
#: classes outside the declaration that still declare parameter fields (PENDING likewise)
PENDING_DECLARATIONS = set()


def literal_names(source, names=NAMES):
    """(line, name) of every string literal in ``source`` that is exactly a parameter's name.

    Docstrings, f-string text and format specs (``f"{v:g}"``) are prose, not names.
    """
    tree = ast.parse(source)
    prose = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                prose.add(id(body[0].value))
        elif isinstance(node, ast.JoinedStr):
            prose.update(id(n) for n in ast.walk(node))
    return sorted((node.lineno, node.value) for node in ast.walk(tree)
                  if isinstance(node, ast.Constant) and isinstance(node.value, str)
                  and node.value in names and id(node) not in prose)


def parameter_classes(source, names=NAMES):
    """Names of the classes in ``source`` whose name ends in ``Params`` and that declare a parameter field."""
    return sorted(node.name for node in ast.walk(ast.parse(source))
                  if isinstance(node, ast.ClassDef) and node.name.endswith("Params")
                  and any(isinstance(s, ast.AnnAssign) and isinstance(s.target, ast.Name)
                          and s.target.id in names for s in node.body))


def _sources(root=ROOT):
    for top in ROOTS:
        for path in sorted((root / top).rglob("*.py")):
            rel = path.relative_to(root).as_posix()
            if rel != DECLARATION:
                yield rel, path.read_text(encoding="utf-8")


def find_literals(root=ROOT):
    """{(path, name): [lines]} of the parameter-name literals outside the declaration."""
    out = {}
    for rel, text in _sources(root):
        for line, name in literal_names(text):
            out.setdefault((rel, name), []).append(line)
    return out


def unexplained(found):
    return {k: v for k, v in found.items() if k not in OTHER_MEANINGS and k[1] not in PENDING.get(k[0], ())}


def test_no_parameter_name_is_written_as_a_literal_outside_its_declaration():
    bad = unexplained(find_literals())
    assert not bad, "use the table (PLANT.mu_k.name, POSE.names, ...) instead of: " + "; ".join(
        f"{path}:{','.join(map(str, lines))} '{name}'" for (path, name), lines in sorted(bad.items()))


def test_every_allowed_literal_is_still_there():
    found = find_literals()
    stale = [k for k in OTHER_MEANINGS if k not in found]
    stale += [(path, name) for path, names in PENDING.items() for name in names if (path, name) not in found]
    assert not stale, f"remove from the lists: {stale}"


def test_no_other_class_declares_parameters():
    found = {(rel, cls) for rel, text in _sources() for cls in parameter_classes(text)}
    assert found == PENDING_DECLARATIONS


def test_the_walk_catches_a_planted_literal_and_passes_attributes_and_prose(tmp_path):
    source = ('"""mu_k is documented here."""\n'
              'x = p.mu_k + PLANT.mu_s.default\n'
              'label = f"{x:g} m{x}"\n'
              'plant = {"mu_k": 0.2}\n'
              'def f(v):\n'
              '    """m"""\n'
              '    return v["m"]\n')
    assert literal_names(source) == [(4, "mu_k"), (7, "m")]
    assert parameter_classes("class FooParams:\n    mu_k: float = 1.0\n") == ["FooParams"]
    (tmp_path / "mamr_cosim").mkdir()
    (tmp_path / "fmu_src").mkdir()
    (tmp_path / "mamr_cosim" / "planted.py").write_text('GAINS = ("Kp", "Kd")\n')
    assert unexplained(find_literals(tmp_path)) == {("mamr_cosim/planted.py", "Kp"): [1],
                                                    ("mamr_cosim/planted.py", "Kd"): [1]}


# ------------------------------------------------------------------ what is made from the table
def test_the_fmu_parameters_are_the_declarations_in_order():
    assert [v.name for v in PLANT_PARAMETERS] == [*PLANT.names, *POSE.names]
    assert [v.name for v in CONTROLLER_PARAMETERS] == [*TARGET.names, WAYPOINTS.name, OBSTACLES.name,
                                                       MOVERS.name, *CONTROLLER.names]
    assert [v.name for v in SENSOR_PARAMETERS] == list(SENSOR.names)
    for v, p in zip(PLANT_PARAMETERS, (*PLANT, *POSE), strict=True):
        assert (v.unit, v.description, v.tunable, v.type) == (p.unit, p.description, p.tunable, p.type)
    tunable = {v.name for v in PLANT_PARAMETERS if v.tunable}
    assert tunable == {"mu_k", "mu_s", "mu_k_1", "mu_s_1", "mu_k_2", "mu_s_2", "c_roll", "F_max",
                       "F_deadzone"}
    assert all(v.tunable for v in CONTROLLER_PARAMETERS[6:]) and not any(v.tunable for v in SENSOR_PARAMETERS)
    assert all(v.description for v in (*PLANT_PARAMETERS, *CONTROLLER_PARAMETERS, *SENSOR_PARAMETERS))


def test_the_dataclass_defaults_are_the_declared_ones():
    assert asdict(PlantParams()) == PLANT.defaults()
    assert asdict(SensorParams()) == SENSOR.defaults()
    assert tuple(TARGET.defaults().values()) == DEFAULT_TARGET
    assert PlantParams().m == 3.0 and PLANT.m.unit == "kg" and PLANT["m"] is PLANT.m


def test_the_monitor_thresholds_in_use_are_the_declared_ones():
    from mamr_cosim.model import fault_monitor
    assert fault_monitor.MonitorParams is MonitorParams
    assert [f.name for f in fields(MonitorParams)] == list(MONITOR.names)


def test_the_docstrings_are_made_from_the_declarations():
    doc = PlantParams.__doc__
    assert "m : float\n    Total mass [kg]." in doc
    assert "fault : str\n" in doc and "seed : int\n" in SensorParams.__doc__


@pytest.mark.parametrize("table", [PLANT, CONTROLLER, SENSOR, MONITOR], ids=lambda t: t.names[0])
def test_each_bound_refuses_a_value_beyond_it_naming_the_parameter_and_the_bound(table):
    checked = 0
    for p in table:
        if p.type != "Real" or p.bounds.low is None:
            continue
        below = p.bounds.low if p.bounds.low_open else p.bounds.low - 0.5
        if p.bounds.special is not None and below == p.bounds.special:
            below -= 0.25
        with pytest.raises(ParameterError, match=rf"^parameter {p.name} must be {re.escape(p.bounds.text)} "):
            p.check(below)
        p.check(p.default)
        checked += 1
    assert checked >= len(table) // 2


def test_special_values_and_text_and_integers():
    PLANT.mu_k_1.check(-1.0)
    MONITOR.resolve_time.check(math.inf)
    with pytest.raises(ParameterError, match="mu_k_1 must be zero or positive, or -1 to use mu_k"):
        PLANT.mu_k_1.check(-0.5)
    with pytest.raises(ParameterError, match="drop_probability must be in \\[0, 1\\)"):
        SENSOR.drop_probability.check(1.0)
    with pytest.raises(ParameterError, match="fault must be one of none, brake_1_off"):
        PLANT.fault.check("brake")
    with pytest.raises(ParameterError, match="seed must be an integer"):
        SENSOR.seed.check(1.5)
    with pytest.raises(ParameterError, match="m must be a finite number"):
        PLANT.m.check(math.nan)
    with pytest.raises(AttributeError, match="no parameter named 'mass'"):
        PLANT.values(mass=3.0)


def test_set_values_are_refused_naming_the_parameter_and_its_bound():
    with pytest.raises(ConfigError, match=r"^--set: \[plant\] parameter m must be positive \(got -1.0\)$"):
        check_settings({"plant": {"m": -1.0}})
    with pytest.raises(ConfigError, match=r"\[plant\] parameter x0 must be a finite number"):
        check_settings({"plant": {"x0": math.inf}})
    with pytest.raises(ConfigError, match=r"\[controller\] parameter Kp must be positive"):
        check_settings({"controller": {"Kp": 0.0, "waypoints": "1,0,0"}})
    with pytest.raises(ConfigError, match=r"parameter mu_s must be >= mu_k"):
        check_settings({"plant": {"mu_k": 0.95, "x0": 1.0}})
    # values that pass together, names the standard unit lacks (a user's FMU), other units
    check_settings({"plant": {"mu_k": 0.3, "mu_s": 0.4, "x0": 1.0}, "controller": {"Kp": 20.0},
                    "sensor": {"seed": 3.0}, "robot2": {"m": -1.0}})
    check_settings({"plant": {"mass": -1.0, "mu_k": 0.95}})


def test_the_cli_refuses_a_bad_set_before_any_unit_starts(tmp_path, capsys):
    from mamr_cosim.cli import main
    assert main(["run", "exp1", "--out", str(tmp_path), "--set", "plant.m=-1"]) == 2
    err = capsys.readouterr().err
    assert "parameter m must be positive (got -1.0)" in err and "fmi2" not in err
    assert not any(tmp_path.iterdir())


# ------------------------------------------------------------------ the docs
def test_the_parameter_page_is_generated_from_the_declarations():
    from mamr_cosim.parameter_docs import PAGE, render
    assert PAGE.read_text(encoding="utf-8") == render(), "run: python -m mamr_cosim.parameter_docs"
    for table in TABLES:
        for p in table:
            assert f"| `{p.name}` |" in render()


_DOC_UNITS = {"-": "", "N s/m": "N.s/m", "kg m^2": "kg.m2", "m/s^2": "m/s2"}


def _doc_rows(path):
    """(names, unit or None) of each row of the doc's parameter tables (header ``| name |`` or
    ``| parameter |``): ``| `a`, `b` [unit] | ...``, or ``| `a` | unit | ...`` when the second
    column is ``unit``."""
    rows, table, unit_column = [], False, False
    for line in path.read_text(encoding="utf-8").splitlines():
        if not line.startswith("|"):
            table = False
            continue
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if cells[0] in ("name", "parameter"):
            table, unit_column = True, len(cells) > 1 and cells[1] == "unit"
            continue
        names = re.findall(r"`(\w+)`", cells[0])
        if not table or not names:
            continue
        unit = re.search(r"\[([^\]]*)\]\s*$", cells[0])
        unit = unit.group(1) if unit else (cells[1] if unit_column else None)
        rows.append((names, unit))
    return rows


@pytest.mark.parametrize("page, tables", [("docs/physics.md", (PLANT,)),
                                          ("docs/rig-parameters.md", (PLANT, SENSOR))])
def test_the_docs_parameter_tables_name_declared_parameters_with_their_units(page, tables):
    rows = _doc_rows(ROOT / page)
    assert len(rows) >= 7
    for names, unit in rows:
        for name in names:
            p = next((t[name] for t in tables if name in t), None)
            assert p is not None, f"{page}: `{name}` is not a declared parameter"
            if unit is not None:
                assert _DOC_UNITS.get(unit, unit) == p.unit, f"{page}: `{name}` [{unit}], declared {p.unit!r}"


def test_the_fault_monitor_thresholds_in_the_docs_are_declared():
    text = (ROOT / "docs/faults.md").read_text(encoding="utf-8")
    table = text[text.index("| parameter | value | why |"):]
    table = table[:table.index("\n\n")]
    names = {n for line in table.splitlines()[2:] for n in re.findall(r"`(\w+)`", line.split("|")[1])}
    assert len(names) >= 25 and names <= set(MONITOR.names)
