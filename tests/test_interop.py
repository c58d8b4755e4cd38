"""The FMUs in importers nobody here wrote: libcosim, fmpy's simulate_fmu, a C host; SSP; metadata."""

import math
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from mamr_cosim.fmu.build import has_error_shim, model_hash, package_version
from mamr_cosim.model import Plant
from mamr_cosim.runner import run_scenario
from mamr_cosim.scenarios import get_scenario
from mamr_cosim.system import SystemDescription

EXP1 = get_scenario("exp1").runs[0]
H = 0.01


def _system(fmus, **kw):
    return SystemDescription(plant=fmus["plant"], controller=fmus["controller"], **kw)


def _xy_rms(a, b):
    return float(np.sqrt(np.mean((a[:, 0] - b[:, 0]) ** 2 + (a[:, 1] - b[:, 1]) ** 2)))


# ---------------------------------------------------------------- libcosim
def _libcosim_exp1(fmus, stop_time):
    """exp1's closed loop in libcosim (fixed step, Jacobi); rows (t, x, y, parked) after each step."""
    pytest.importorskip("libcosimpy")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.WARNING)
    ex = CosimExecution.from_step_size(round(H * 1e9))
    p = ex.add_local_slave(CosimLocalSlave(str(fmus["plant"]), "plant"))
    c = ex.add_local_slave(CosimLocalSlave(str(fmus["controller"]), "controller"))
    pv = {v.name.decode(): v.reference for v in ex.slave_variables(p)}
    cv = {v.name.decode(): v.reference for v in ex.slave_variables(c)}
    x0, y0, deg0 = EXP1.start
    assert ex.real_initial_value(p, pv["x0"], x0) and ex.real_initial_value(p, pv["y0"], y0)
    assert ex.real_initial_value(p, pv["theta0"], math.radians(deg0))
    assert ex.string_initial_value(c, cv["waypoints"], EXP1.waypoint_string())
    for n in ("x", "y", "theta"):
        assert ex.connect_real_variables(p, pv[n], c, cv[n]) == 0
    assert ex.connect_real_variables(c, cv["F_d"], p, pv["F_d"]) == 0
    for n in ("brake_1", "brake_2"):
        assert ex.connect_boolean_variables(c, cv[n], p, pv[n]) == 0
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    rows = []
    for _ in range(round(stop_time / H)):
        assert ex.step()
        x, y = obs.last_real_values(p, [pv["x"], pv["y"]])
        rows.append((ex.status().current_time * 1e-9, x, y, obs.last_boolean_values(c, [cv["parked"]])[0]))
    return np.array(rows, dtype=float)


def test_libcosim_matches_our_jacobi_master_on_exp1(fmus):
    """Same FMUs, same step, same (Jacobi) coupling: RMS position difference <= 1 mm."""
    ours_summary, ours = run_scenario(EXP1, _system(fmus, coupling="jacobi"))
    assert ours_summary["parked"]
    n = len(ours.rows) - 1
    lc = _libcosim_exp1(fmus, n * H)
    a = ours.as_arrays()
    mine = np.column_stack([a["plant.x"][1:], a["plant.y"][1:]])
    np.testing.assert_allclose(lc[:, 0], a["time"][1:], atol=1e-9)
    rms = _xy_rms(mine, lc[:, 1:3])
    assert rms <= 1e-3
    assert rms < 1e-9  # measured ~1e-14 m: the two masters do the same arithmetic
    assert lc[-1, 3] == 1.0  # libcosim's run parks at the same step as ours


def test_jacobi_and_gauss_seidel_differ_by_one_step_of_delay(fmus):
    """Gauss-Seidel (controller, then plant) applies a command in the step it is computed;
    Jacobi one step later.  On exp1 that moves the path by centimetres, not by rounding."""
    gs_summary, gs = run_scenario(EXP1, _system(fmus, coupling="gauss-seidel"))
    jc_summary, jc = run_scenario(EXP1, _system(fmus, coupling="jacobi"))
    assert gs_summary["parked"] and jc_summary["parked"]
    g, j = gs.as_arrays(), jc.as_arrays()
    n = min(len(g["time"]), len(j["time"]))
    rms = _xy_rms(np.column_stack([g["plant.x"][:n], g["plant.y"][:n]]),
                  np.column_stack([j["plant.x"][:n], j["plant.y"][:n]]))
    assert 1e-3 < rms < 0.1
    # Jacobi: the plant's first step sees the controller's initial outputs (both brakes, no drive)
    assert j["controller.F_d"][0] == 0.0 and j["plant.x"][1] == EXP1.start[0]
    # Gauss-Seidel: the first command already moves the robot in the first step
    assert g["plant.theta"][1] != math.radians(EXP1.start[2])


# ---------------------------------------------------------------- fmpy simulate_fmu alone
def test_each_fmu_alone_in_fmpy_simulate_fmu_with_recorded_inputs(fmus):
    from fmpy import simulate_fmu

    _, res = run_scenario(EXP1, _system(fmus, stop_time=10.0, stop_when=None))
    a = res.as_arrays()
    t = a["time"]
    # Gauss-Seidel, controller first: over [t_k, t_k+1] the plant gets row k+1's commands,
    # and the controller reads row k's pose
    plant_in = np.zeros(len(t) - 1, dtype=[("time", float), ("F_d", float), ("brake_1", bool),
                                           ("brake_2", bool)])
    plant_in["time"] = t[:-1]
    plant_in["F_d"] = a["controller.F_d"][1:]
    plant_in["brake_1"] = a["controller.brake_1"][1:] > 0.5
    plant_in["brake_2"] = a["controller.brake_2"][1:] > 0.5
    x0, y0, deg0 = EXP1.start
    out = simulate_fmu(str(fmus["plant"]), start_values={"x0": x0, "y0": y0, "theta0": math.radians(deg0)},
                       input=plant_in, output=["x", "y", "theta"], step_size=H, output_interval=H,
                       stop_time=t[-1])
    assert len(out) == len(t)
    for k in ("x", "y", "theta"):
        np.testing.assert_allclose(out[k], a[f"plant.{k}"], rtol=0, atol=1e-9)

    ctrl_in = np.zeros(len(t) - 1, dtype=[("time", float), ("x", float), ("y", float), ("theta", float)])
    ctrl_in["time"] = t[:-1]
    for k in ("x", "y", "theta"):
        ctrl_in[k] = a[f"plant.{k}"][:-1]
    out = simulate_fmu(str(fmus["controller"]), start_values={"waypoints": EXP1.waypoint_string()},
                       input=ctrl_in, output=["F_d", "brake_1", "brake_2", "phase"], step_size=H,
                       output_interval=H, stop_time=t[-1])
    assert len(out) == len(t)
    np.testing.assert_allclose(out["F_d"], a["controller.F_d"], rtol=0, atol=1e-9)
    assert np.array_equal(out["phase"], a["controller.phase"].astype(int))
    assert np.array_equal(out["brake_1"], a["controller.brake_1"] > 0.5)
    assert len(set(out["phase"])) >= 4


# ---------------------------------------------------------------- a C host
def _fmu_env():
    out = subprocess.run([sys.executable, "-m", "mamr_cosim.cli", "fmu-env"], capture_output=True,
                         text=True, check=True).stdout
    lines = out.strip().splitlines()
    assert lines and all(line.startswith("export ") for line in lines)
    return lines


def test_fmu_env_prints_libpython_and_home():
    lines = _fmu_env()
    env = dict(line[len("export "):].split("=", 1) for line in lines)
    assert Path(env["PYTHONHOME"]).is_dir()
    if sys.platform.startswith("linux"):
        lib = Path(env["LD_PRELOAD"])
        assert lib.is_file() and lib.name.startswith(f"libpython{sys.version_info[0]}.{sys.version_info[1]}")


@pytest.mark.skipif(shutil.which("gcc") is None or not sys.platform.startswith("linux"),
                    reason="needs gcc on Linux")
def _c_host_command(fmus, tmp_path, steps):
    """Compile the C host, unpack the plant FMU; the host's command line for ``steps`` steps."""
    from fmpy import read_model_description

    host = tmp_path / "fmi2_host"
    src = Path(__file__).parent / "c_host" / "fmi2_host.c"
    subprocess.run(["gcc", "-std=c99", "-Wall", "-Werror", "-O1", "-o", str(host), str(src), "-ldl"],
                   check=True)
    unpacked = tmp_path / "MamrPlant"
    with zipfile.ZipFile(fmus["plant"]) as z:
        z.extractall(unpacked)
    md = read_model_description(str(fmus["plant"]))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    return [str(host), str(unpacked), "MamrPlant", md.guid,
            *(str(vr[n]) for n in ("F_d", "brake_1", "brake_2", "x", "y", "theta")), str(steps)]


def test_c_host_steps_the_plant_through_the_fmi2_c_api(fmus, tmp_path):
    steps = 40
    args = _c_host_command(fmus, tmp_path, steps)
    # an otherwise empty environment plus what `mamr-cosim fmu-env` prints
    script = "\n".join(_fmu_env() + ['exec "$@"'])
    run = subprocess.run(["env", "-i", "/bin/sh", "-c", script, "sh", *args], capture_output=True, text=True,
                         timeout=60)
    assert run.returncode == 0, run.stderr
    lines = run.stdout.splitlines()
    got = np.array([[float(v) for v in line.split()[1:]] for line in lines if line.startswith("step ")])
    assert got.shape == (steps, 4)
    plant = Plant(None, 0.0, 0.0, 0.0)
    expected = []
    for k in range(steps):
        plant.step(6.0, k < steps // 2, False, H)
        expected.append((plant.x, plant.y, plant.theta))
    assert np.array_equal(got[:, 1:], np.array(expected))  # bit for bit: same code, printed with %.17g
    assert any(line.startswith("state ") and line.endswith("repeat identical") for line in lines)
    # NaN input: the FMU logs an error and refuses the step with fmi2Error (the shim; pythonfmu
    # alone returns fmi2Discard and, with loggingOn false, logs nothing); the host carries on and frees it
    assert has_error_shim(fmus["plant"])  # gcc is here, so the build compiled the shim
    assert "nan doStep error then error, errors logged 2" in lines
    assert any("F_d must be finite (got nan)" in line for line in lines if line.startswith("log plant error"))
    assert lines[-1] == "terminate ok, freed"


@pytest.mark.skipif(shutil.which("gcc") is None or not sys.platform.startswith("linux"),
                    reason="needs gcc on Linux")
def test_a_c_host_with_a_wrong_pythonhome_gets_null_and_the_reason(fmus, tmp_path):
    """Without the shim's check the host dies in Py_Initialize ('No module named encodings')."""
    args = _c_host_command(fmus, tmp_path, 5)
    wrong = tmp_path / "not-a-python"
    wrong.mkdir()
    lines = [line for line in _fmu_env() if not line.startswith("export PYTHONHOME=")]
    script = "\n".join(lines + [f"export PYTHONHOME={wrong}", 'exec "$@"'])
    run = subprocess.run(["env", "-i", "/bin/sh", "-c", script, "sh", *args], capture_output=True, text=True,
                         timeout=60)
    assert run.returncode == 1 and run.stderr.strip() == "fmi2Instantiate failed"   # the host's own exit
    assert "Fatal Python error" not in run.stderr
    version = f"{sys.version_info.major}.{sys.version_info.minor}"
    [log] = [line for line in run.stdout.splitlines() if line.startswith("log plant fatal")]
    assert f"PYTHONHOME={wrong} is not a Python {version} home" in log and "encodings" in log


# ---------------------------------------------------------------- a C host with nothing set up
# (constant inputs per FMU, by variable name; the outputs printed after each step)
_EMPTY_ENV_CASES = {
    "MamrPlant": ({"F_d": 6.0, "brake_1": True}, ["x", "y", "theta", "u", "omega"]),
    "SmcController": ({"x": 0.0, "y": 1.0, "theta": 0.5}, ["F_d", "brake_1", "brake_2", "phase", "S"]),
    "MocapSensor": ({"x_true": 0.3, "y_true": -0.2, "theta_true": 0.1}, ["x", "y", "theta", "frame_age"]),
}
_SPEC = {("input", "Real"): "r", ("input", "Boolean"): "b",
         ("output", "Real"): "R", ("output", "Boolean"): "B", ("output", "Integer"): "I"}


def _compile_host(tmp_path, name):
    host = tmp_path / name
    src = Path(__file__).parent / "c_host" / f"{name}.c"
    subprocess.run(["gcc", "-std=c99", "-Wall", "-Werror", "-O1", "-o", str(host), str(src), "-ldl"],
                   check=True)
    return host


def _unpack(fmu, dest):
    with zipfile.ZipFile(fmu) as z:
        z.extractall(dest)
    return dest


def _fmpy_steps(fmu, inputs, outputs, steps):
    """The same constant-input stepping in fmpy, printed as the C host prints it."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(fmu))
    var = {v.name: v for v in md.modelVariables}
    slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmu)),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="fmpy")
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    lines = []
    for k in range(steps):
        for name, value in inputs.items():
            vr = [var[name].valueReference]
            (slave.setBoolean if var[name].type == "Boolean" else slave.setReal)(vr, [value])
        slave.doStep(k * H, H)
        row = []
        for name in outputs:
            vr = [var[name].valueReference]
            kind = var[name].type
            get = {"Real": slave.getReal, "Boolean": slave.getBoolean, "Integer": slave.getInteger}[kind]
            got = get(vr)[0]
            row.append(f"{got:.17g}" if kind == "Real" else str(int(got)))
        lines.append(" ".join(row))
    slave.terminate()
    slave.freeInstance()
    return lines


@pytest.mark.skipif(shutil.which("gcc") is None or not sys.platform.startswith("linux"),
                    reason="needs gcc on Linux")
@pytest.mark.parametrize("name", sorted(_EMPTY_ENV_CASES))
def test_a_c_host_with_an_empty_environment_steps_each_fmu_as_fmpy_does(fmu_dir, tmp_path, name):
    """No LD_PRELOAD, no PYTHONHOME: the FMU's shim loads the Python runtime itself (issue 20)."""
    from fmpy import read_model_description

    fmu = fmu_dir / f"{name}.fmu"
    assert has_error_shim(fmu)
    md = read_model_description(str(fmu))
    var = {v.name: v for v in md.modelVariables}
    inputs, outputs = _EMPTY_ENV_CASES[name]
    specs = [f"{_SPEC['input', var[n].type]}:{var[n].valueReference}={float(v)}" for n, v in inputs.items()]
    specs += [f"{_SPEC['output', var[n].type]}:{var[n].valueReference}" for n in outputs]
    steps = 30
    host = _compile_host(tmp_path, "fmi2_steps")
    unpacked = _unpack(fmu, tmp_path / name)
    command = [str(host), str(unpacked), name, md.guid, str(steps), *specs]
    run = subprocess.run(["env", "-i", "PATH=/usr/bin:/bin", *command], capture_output=True, text=True,
                         timeout=60)
    assert run.returncode == 0, run.stdout + run.stderr
    got = [line.split(" ", 2)[2] for line in run.stdout.splitlines() if line.startswith("step ")]
    assert len(got) == steps
    assert got == _fmpy_steps(fmu, inputs, outputs, steps)  # bit for bit (%.17g)
    assert run.stdout.splitlines()[-1] == "terminate ok, freed"


@pytest.mark.skipif(shutil.which("gcc") is None or not sys.platform.startswith("linux"),
                    reason="needs gcc on Linux")
def test_a_shim_that_finds_no_python_runtime_names_each_one_it_tried(fmus, tmp_path):
    """The shim compiled with a libpython that is gone and a soname no loader finds, and an
    override that does not exist: instantiation fails with one line naming all three."""
    from fmpy import read_model_description

    from mamr_cosim.fmu.build import PYTHONFMU_SUFFIX, shim_source

    unpacked = _unpack(fmus["plant"], tmp_path / "MamrPlant")
    version = f"{sys.version_info.major}.{sys.version_info.minor}"
    shim = unpacked / "binaries" / "linux64" / "MamrPlant.so"
    subprocess.run(["gcc", "-std=c99", "-O2", "-Wall", "-Werror", "-fPIC", "-shared", "-fvisibility=hidden",
                    f'-DPYTHONFMU_LIBRARY="MamrPlant{PYTHONFMU_SUFFIX}"', f'-DPYTHON_VERSION="{version}"',
                    f'-DPYTHON_LIBRARY="{tmp_path}/gone/libpython{version}.so.1.0"',
                    '-DPYTHON_SONAME="libpython-nowhere.so.1.0"', f'-DPYTHON_HOME="{tmp_path}/gone"',
                    "-o", str(shim), str(shim_source()), "-ldl", "-lpthread"], check=True)
    host = _compile_host(tmp_path, "fmi2_steps")
    md = read_model_description(str(fmus["plant"]))
    run = subprocess.run(["env", "-i", "PATH=/usr/bin:/bin", f"MAMR_COSIM_LIBPYTHON={tmp_path}/no/lib.so",
                          str(host), str(unpacked), "MamrPlant", md.guid, "1"],
                         capture_output=True, text=True, timeout=60)
    assert run.returncode == 1 and run.stderr.strip() == "fmi2Instantiate failed"
    [log] = [line for line in run.stdout.splitlines() if line.startswith("log MamrPlant fatal")]
    assert f"cannot load the Python {version} runtime" in log
    assert f"$MAMR_COSIM_LIBPYTHON {tmp_path}/no/lib.so:" in log
    assert f"built with {tmp_path}/gone/libpython{version}.so.1.0:" in log
    assert "loader search libpython-nowhere.so.1.0:" in log
    assert "set MAMR_COSIM_LIBPYTHON" in log


# ---------------------------------------------------------------- model description and metadata
def test_model_descriptions_are_honest(fmus):
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    for path in fmus.values():
        assert validate_fmu(str(path)) == []
        md = read_model_description(str(path))
        assert float(md.defaultExperiment.stepSize) == H and float(md.defaultExperiment.stopTime) == 60.0
        outputs = [v for v in md.modelVariables if v.causality == "output"]
        assert [u.variable for u in md.outputs] == outputs
        assert all(u.dependencies == [] for u in md.outputs)  # no direct feedthrough
        assert [u.variable for u in md.initialUnknowns] == outputs
        assert all(v.description for v in md.modelVariables)
        units = {u.name: u for u in md.unitDefinitions}
        for v in md.modelVariables:
            if v.unit == "rad":
                assert v.displayUnit == "deg"
                assert units["rad"].displayUnits[0].factor == pytest.approx(180 / math.pi)
    md = read_model_description(str(fmus["plant"]))
    deps = {u.variable.name: [d.name for d in u.dependencies] for u in md.initialUnknowns}
    assert deps["x"] == ["x0"] and deps["theta"] == ["theta0"] and deps["u"] == []


def test_metadata_names_package_version_and_model_hash(fmus):
    summary, _ = run_scenario(EXP1, _system(fmus, stop_time=1.0))
    version = f"{package_version()}+{model_hash()}"
    for slot in ("plant", "controller"):
        assert summary["units"][slot]["version"] == version
        assert summary["units"][slot]["model_hash"] == model_hash()
    assert summary["model_hash"] == model_hash() and len(model_hash()) == 12
