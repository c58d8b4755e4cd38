"""The public API: cheap import, building and locating FMUs, systems, runs, results, swapping units."""

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import mamr_cosim as mc
from mamr_cosim.cli import main


@pytest.fixture(scope="module")
def system(fmu_dir):
    return mc.default_system(fmu_dir, build=False)


@pytest.fixture(scope="module")
def exp1(system):
    [sim] = mc.simulate("exp1", system)
    return sim


def test_import_is_cheap_and_lazy():
    code = ("import sys, mamr_cosim, mamr_cosim.model; "
            "print(sorted(m for m in ('fmpy', 'numpy', 'matplotlib', 'pythonfmu') if m in sys.modules)); "
            "mamr_cosim.SystemDescription; print('fmpy' in sys.modules); "
            "mamr_cosim.FmuUnit; print('fmpy' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["[]", "False", "True"]


def test_every_public_name_resolves():
    import importlib

    for name in mc.__all__:
        value = getattr(mc, name)
        # the name is the object its module defines (or re-exports), not a stand-in
        assert value is getattr(importlib.import_module(f"mamr_cosim.{mc._EXPORTS[name]}"), name)
        assert name in dir(mc)
    with pytest.raises(AttributeError, match="no attribute 'simulat'"):
        mc.simulat  # noqa: B018


def test_fmu_paths_and_ensure(fmu_dir, fmus):
    assert mc.fmu_paths(fmu_dir) == fmus
    assert mc.ensure_fmus(fmu_dir) == fmus            # up to date: located, not rebuilt
    with pytest.raises(mc.ConfigError, match="FMU not found"):
        mc.simulate("exp1", mc.default_system(fmu_dir / "nowhere", build=False))


def test_build_fmus(tmp_path):
    paths = mc.build_fmus(tmp_path / "fmus")
    assert set(paths) == {"plant", "controller"} and all(p.stat().st_size > 10_000 for p in paths.values())


def test_result_as_arrays_and_csv(system, exp1, tmp_path):
    assert exp1.summary["parked"] and exp1.summary["position_error"] < 0.01
    d = exp1.as_arrays()
    n = len(exp1.result.rows)
    assert exp1.columns[0] == "time" and {"plant.x", "plant.theta", "controller.F_d"} <= set(d)
    assert all(isinstance(v, np.ndarray) and v.shape == (n,) for v in d.values())
    assert np.allclose(np.diff(d["time"]), system.step)
    assert d["time"][-1] == pytest.approx(exp1.summary["time_to_park"])
    assert exp1.column("plant.x")[-1] == exp1.summary["final_pose"][0]
    with pytest.raises(mc.ConfigError, match="no recorded column 'plant.z'"):
        exp1.column("plant.z")
    path = exp1.to_csv(tmp_path / "few.csv", columns=["plant.y", "plant.x"], every=10)
    back = mc.read_trajectory(path)
    assert list(back) == ["time", "plant.y", "plant.x"]
    assert len(back["time"]) == (n - 1) // 10 + 1 + ((n - 1) % 10 != 0)
    assert back["plant.x"][-1] == d["plant.x"][-1] and back["time"][1] == d["time"][10]
    with pytest.raises(mc.ConfigError, match="every must be a positive integer"):
        exp1.to_csv(tmp_path / "x.csv", every=0)


def test_out_dir_writes_record_as_the_cli_does(system, exp1, tmp_path):
    [sim] = mc.simulate("exp1", system, out_dir=tmp_path)
    assert sim.out_dir == tmp_path / "exp1" and sim.csv_path == tmp_path / "exp1" / "trajectory.csv"
    from_csv = mc.read_trajectory(sim.csv_path)
    assert np.array_equal(from_csv["plant.x"], exp1.column("plant.x"))
    summary = json.loads((sim.out_dir / "summary.json").read_text())
    assert summary["time_to_park"] == exp1.summary["time_to_park"]
    assert [p.name for p in mc.plot(sim)] == ["pose.png", "effort.png", "path.png"]
    with pytest.raises(mc.ConfigError, match="out_dir"):
        mc.plot(exp1)


def test_cli_run_is_the_api(fmu_dir, exp1, tmp_path, capsys):
    assert main(["run", "exp1", "--fmu-dir", str(fmu_dir), "--out", str(tmp_path), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    for key in ("final_pose", "time_to_park", "position_error", "brake_switches", "phases"):
        assert summary[key] == exp1.summary[key]
    with open(tmp_path / "exp1" / "trajectory.csv", newline="") as f:
        assert next(csv.reader(f)) == exp1.columns


def test_step_and_coupling(system, exp1):
    [coarse] = mc.simulate("exp1", mc.with_changes(system, step=0.02))
    assert np.allclose(np.diff(coarse.column("time")), 0.02)
    [jacobi] = mc.simulate("exp1", mc.with_changes(system, coupling="jacobi"))
    assert jacobi.system.to_json()["coupling"] == "jacobi"
    for sim in (coarse, jacobi):
        assert sim.summary["parked"]
        assert not np.array_equal(sim.column("plant.x")[:50], exp1.column("plant.x")[:50])
    with pytest.raises(mc.ConfigError, match="coupling must be one of"):
        mc.simulate("exp1", mc.with_changes(system, coupling="newton"))


def test_parameters_per_run(system, exp1):
    stiff = mc.with_changes(system, controller_parameters={"Kp": 24.0}, plant_parameters={"mu_k": 0.6})
    assert system.controller_parameters == {} and system.plant_parameters == {}
    both = mc.with_changes(stiff, controller_parameters={"Kd": 9.0})
    assert both.controller_parameters == {"Kp": 24.0, "Kd": 9.0} and both.plant_parameters == {"mu_k": 0.6}
    [a] = mc.simulate("exp1", mc.with_changes(system, controller_parameters={"Kp": 24.0}))
    # a stiffer pivot turns onto S1 and S2 sooner (9.33 s against 9.92 s)
    assert a.summary["time_to_park"] < exp1.summary["time_to_park"] - 0.3
    with pytest.raises(mc.ConfigError, match="no parameter named 'Kq'"):
        mc.simulate("exp1", mc.with_changes(system, controller_parameters={"Kq": 1.0}))
    with pytest.raises(mc.ConfigError, match="no field named stpe"):
        mc.with_changes(system, stpe=0.1)


def test_manoeuvres_and_scenarios(system):
    run = mc.manoeuvre((0, 0, -50), (2, 1, 45), name="mine")
    assert run.waypoint_string() == "2,1,45"
    [sim] = mc.simulate(run, system)
    x, y, deg = sim.summary["final_pose"]
    assert sim.run.name == "mine" and abs(x - 2) < 0.02 and abs(y - 1) < 0.02 and abs(deg - 45) < 1.5
    names = [r.name for r in mc.scenario_runs("exp2")]
    assert names == ["exp2_theta0_30", "exp2_theta0_0", "exp2_theta0_-60"]
    assert mc.scenario_runs(mc.SCENARIOS["exp5"]) == mc.SCENARIOS["exp5"].runs
    assert mc.scenario_runs([run, run]) == (run, run)
    assert mc.manoeuvre((0, 1, 30), (2, 0, 0, 1), (0, 0, 0, -1)).waypoint_string() == "2,0,0,fwd;0,0,0,back"
    for bad, match in (("exp9", "unknown scenario 'exp9'"), ([1, 2], "must be a name")):
        with pytest.raises(mc.ConfigError, match=match):
            mc.scenario_runs(bad)
    with pytest.raises(mc.ConfigError, match="direction"):
        mc.manoeuvre((0, 0, 0), (1, 1, 0, 2))
    with pytest.raises(mc.ConfigError, match="at least one waypoint"):
        mc.manoeuvre((0, 0, 0))


class CountingPlant(mc.ModelPlantUnit):
    """A user's own unit: the in-process model that also counts its steps."""

    def start(self, start_time, parameters):
        self.steps = 0
        super().start(start_time, parameters)

    def do_step(self, t, h):
        self.steps += 1
        super().do_step(t, h)


def test_swap_units(system, exp1, fmus):
    counting = CountingPlant()
    [own] = mc.simulate("exp1", mc.with_changes(system, plant=counting))
    assert counting.steps == len(own.result.rows) - 1
    assert own.summary["units"]["plant"]["kind"] == "in-process model"
    # the in-process model is the code the FMU runs: the same trajectory to the last bit
    assert np.array_equal(own.column("plant.theta"), exp1.column("plant.theta"))
    [fmu_obj] = mc.simulate("exp1", mc.with_changes(system, plant=mc.FmuUnit(fmus["plant"], "plant"),
                                                     controller="model"))
    assert fmu_obj.summary["units"]["plant"]["kind"] == "FMU"
    assert np.array_equal(fmu_obj.column("plant.x"), exp1.column("plant.x"))
    with pytest.raises(mc.ConfigError, match="neither an .fmu file nor 'model'"):
        mc.simulate("exp1", mc.with_changes(system, controller="robot.txt"))


def test_master_directly(fmus, exp1):
    units = {"plant": mc.FmuUnit(fmus["plant"], "plant"), "controller": mc.ModelControllerUnit()}
    master = mc.Execution(units, mc.CONNECTIONS, order=["controller", "plant"], step=0.01)
    result = master.run(60.0, {"plant": {"x0": 0.0, "y0": 1.0, "theta0": np.radians(30)},
                               "controller": {"waypoints": "2,0,0"}}, stop_when="controller.parked")
    assert isinstance(result, mc.RunResult) and result.stopped_by == "condition"
    assert np.array_equal(result.column("plant.y"), exp1.column("plant.y"))


def test_with_params_puts_the_rig_and_its_sensor_on_a_system(system):
    rig = mc.with_params(system, Path(__file__).resolve().parent.parent / "params" / "rig.toml")
    assert rig.order == ("sensor", "controller", "plant")
    assert str(rig.units["sensor"]).endswith("MocapSensor.fmu")
    assert rig.parameters["plant"]["tau_motor"] == 0.01 and rig.parameters["sensor"]["latency"] == 0.008
    assert system.parameters == {} and "sensor" not in system.units          # not modified
    [sim] = mc.simulate("exp1", rig)
    assert sim.summary["parked"] and sim.summary["position_error"] < 0.02
    assert "sensor.frame_age" in sim.columns


def test_a_bad_parameter_file_is_one_line(system, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[plant]\nmass = 3.0\n")
    with pytest.raises(mc.ConfigError, match=r"bad.toml: \[plant\] has no parameter 'mass'"):
        mc.with_params(system, bad)
