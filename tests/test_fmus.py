"""The FMUs themselves: validation, self-containment, several instances in one process."""

import subprocess
import sys
import textwrap
import xml.etree.ElementTree as ET
import zipfile

import pytest

from mamr_cosim.fmu.build import model_hash, validate

PLANT_VARS = {
    "F_d": ("input", "Real", "N"), "brake_1": ("input", "Boolean", None),
    "brake_2": ("input", "Boolean", None), "x": ("output", "Real", "m"), "y": ("output", "Real", "m"),
    "theta": ("output", "Real", "rad"), "u": ("output", "Real", "m/s"),
    "omega": ("output", "Real", "rad/s"), "wheel_speed_1": ("output", "Real", "m/s"),
    "wheel_speed_2": ("output", "Real", "m/s"),
    **{p: ("parameter", "Real", None) for p in ("m", "I", "alpha", "b", "mu_k", "mu_s", "g", "F_max",
                                                "F_deadzone", "x0", "y0", "theta0", "substep")},
    "v_noload": ("parameter", "Real", "m/s"), "tau_motor": ("parameter", "Real", "s"),
    "brake_delay_on": ("parameter", "Real", "s"), "brake_delay_off": ("parameter", "Real", "s"),
    **{p: ("parameter", "Real", None) for p in ("mu_k_1", "mu_s_1", "mu_k_2", "mu_s_2", "c_roll")},
}
CONTROLLER_VARS = {
    "x": ("input", "Real", "m"), "y": ("input", "Real", "m"), "theta": ("input", "Real", "rad"),
    "F_d": ("output", "Real", "N"), "brake_1": ("output", "Boolean", None),
    "brake_2": ("output", "Boolean", None), "phase": ("output", "Integer", None),
    "S": ("output", "Real", None), "waypoint": ("output", "Integer", None),
    "parked": ("output", "Boolean", None), "x_f": ("parameter", "Real", "m"),
    "y_f": ("parameter", "Real", "m"), "theta_f": ("parameter", "Real", "rad"),
    "waypoints": ("parameter", "String", None),
    **{p: ("parameter", "Real", None) for p in ("lambda1", "lambda2", "Kp", "Kd", "K1", "K2",
                                                "F_slide", "F_min")},
}


def _model_description(path):
    with zipfile.ZipFile(path) as z:
        return ET.fromstring(z.read("modelDescription.xml"))


@pytest.mark.parametrize("name", ["plant", "controller"])
def test_fmu_validates_with_zero_problems(fmus, name):
    assert validate(fmus[name]) == []


@pytest.mark.parametrize("name,expected", [("plant", PLANT_VARS), ("controller", CONTROLLER_VARS)])
def test_variable_names_units_and_descriptions(fmus, name, expected):
    root = _model_description(fmus[name])
    svs = {sv.get("name"): sv for sv in root.iter("ScalarVariable")}
    for var, (causality, typ, unit) in expected.items():
        sv = svs[var]
        assert sv.get("causality") == causality, var
        assert sv.find(typ) is not None, var
        if unit:
            assert sv.find(typ).get("unit") == unit, var
    for var, sv in svs.items():
        assert sv.get("description"), f"{var} has no description"
        real = sv.find("Real")
        if real is not None and real.get("unit") in ("rad", "rad/s"):
            assert real.get("displayUnit", "").startswith("deg"), var
    # outputs depend on no input directly: no algebraic loop for the importer
    for unknown in root.find("ModelStructure/Outputs"):
        assert unknown.get("dependencies") == ""
    assert root.get("version").endswith("+" + model_hash())
    assert root.find("DefaultExperiment").get("stepSize") == "0.01"


def test_phase_enumeration_is_documented(fmus):
    root = _model_description(fmus["controller"])
    phase = next(sv for sv in root.iter("ScalarVariable") if sv.get("name") == "phase")
    for text in ("1=REACH_S1", "2=SLIDE_S1", "3=REACH_S2", "4=STOP_S2", "5=PARKED"):
        assert text in phase.get("description")


STANDALONE = textwrap.dedent("""
    import importlib.abc, math, os, sys

    class Block(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] == "mamr_cosim":
                raise ImportError("mamr_cosim must not be needed by the FMUs")
            return None

    sys.meta_path.insert(0, Block())
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    def load(path, name):
        md = read_model_description(path)
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path),
                        modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        vr = {v.name: v.valueReference for v in md.modelVariables}
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        return fmu, vr

    def loop(plant_path, ctrl_path, tag, start, target):
        plant, pv = load(plant_path, "plant" + tag)
        ctrl, cv = load(ctrl_path, "controller" + tag)
        plant.setReal([pv["x0"], pv["y0"], pv["theta0"]], [start[0], start[1], math.radians(start[2])])
        ctrl.setString([cv["waypoints"]], [target])
        for f in (plant, ctrl):
            f.exitInitializationMode()
        return plant, pv, ctrl, cv

    p_path, c_path = sys.argv[1], sys.argv[2]
    loops = [loop(p_path, c_path, "A", (0, 1, 30), "2,0,0"), loop(p_path, c_path, "B", (0, 0, -50), "2,1,45")]
    done = [None, None]
    for k in range(6000):
        t = k * 0.01
        for i, (plant, pv, ctrl, cv) in enumerate(loops):
            if done[i] is not None:
                continue
            pose = plant.getReal([pv["x"], pv["y"], pv["theta"]])
            ctrl.setReal([cv["x"], cv["y"], cv["theta"]], pose)
            ctrl.doStep(t, 0.01)
            F, = ctrl.getReal([cv["F_d"]])
            b1, b2, parked = ctrl.getBoolean([cv["brake_1"], cv["brake_2"], cv["parked"]])
            plant.setReal([pv["F_d"]], [F])
            plant.setBoolean([pv["brake_1"], pv["brake_2"]], [b1, b2])
            plant.doStep(t, 0.01)
            if parked:
                done[i] = plant.getReal([pv["x"], pv["y"], pv["theta"]])
        if all(d is not None for d in done):
            break
    for plant, _, ctrl, _ in loops:          # a host ends what it instantiated
        for f in (ctrl, plant):
            f.terminate()
            f.freeInstance()
    print(repr(done))
    # pythonfmu's library is C++ with STB_GNU_UNIQUE symbols, so glibc never unloads it; its static
    # destructors then run at exit, after this interpreter finalized, and now and then corrupt the
    # heap there ("corrupted double-linked list"; README, FMUs in other tools). The run itself is over.
    sys.stdout.flush()
    os._exit(0)
""")


def test_fmus_run_without_the_project_two_instances_each(fmus, tmp_path):
    script = tmp_path / "standalone.py"
    script.write_text(STANDALONE)
    out = subprocess.run([sys.executable, str(script), str(fmus["plant"]), str(fmus["controller"])],
                         capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    a, b = eval(out.stdout.strip().splitlines()[-1])
    assert a is not None and b is not None, out.stdout
    assert abs(a[0] - 2.0) < 0.02 and abs(a[1]) < 0.02
    assert abs(b[0] - 2.0) < 0.02 and abs(b[1] - 1.0) < 0.02


def test_fmus_are_rebuilt_when_older_than_their_sources(tmp_path):
    import os

    from mamr_cosim.fmu.build import ensure_fmus, fmu_paths, fmus_stale

    assert fmus_stale(tmp_path)
    paths = ensure_fmus(tmp_path)
    assert not fmus_stale(tmp_path)
    os.utime(paths["MamrPlant"], (0, 0))               # older than every source
    assert fmus_stale(tmp_path)
    ensure_fmus(tmp_path)
    assert not fmus_stale(tmp_path)
    assert set(paths) == set(fmu_paths(tmp_path))
