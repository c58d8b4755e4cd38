"""Every way of starting a run goes through the same execution: the command line, the Python
API, verify, a branch from a saved point and the sweep worker give bit-identical results, and
a sweep on the in-process model units gives the FMUs' results bit for bit."""

import csv
import subprocess
import sys

import pytest

import mamr_cosim as mc
import mamr_cosim.verify as verify_module
from mamr_cosim import sweep as sw
from mamr_cosim.cosim.branch import BranchingRun
from mamr_cosim.runner import build_execution, run_parameters
from mamr_cosim.scenarios import SCENARIOS

EXP1 = SCENARIOS["exp1"].runs[0]


def _rows_of_csv(path):
    with open(path) as f:
        reader = csv.reader(f)
        header = next(reader)
        return header, [[float(v) if v not in ("True", "False") else v == "True" for v in r] for r in reader]


@pytest.fixture(scope="module")
def api_run(fmu_dir):
    system = mc.default_system(fmu_dir, build=False)
    [sim] = mc.simulate(EXP1, system)
    return system, sim


def test_cli_api_verify_branch_and_sweep_worker_agree_bit_for_bit(fmu_dir, tmp_path, api_run, monkeypatch):
    system, sim = api_run
    columns, rows = sim.result.columns, sim.result.rows

    # the command line
    subprocess.run([sys.executable, "-m", "mamr_cosim.cli", "run", "exp1", "--fmu-dir", str(fmu_dir),
                    "--out", str(tmp_path / "cli")], check=True, capture_output=True, timeout=300)
    header, cli_rows = _rows_of_csv(tmp_path / "cli" / "exp1" / "trajectory.csv")
    assert header == columns and cli_rows == rows

    # verify (its runs, as it makes them)
    seen = {}
    real = verify_module.execute

    def spy(run, system_):
        outcome, result = real(run, system_)
        seen[run.name] = result
        return outcome, result
    monkeypatch.setattr(verify_module, "execute", spy)
    verify_module.verify_scenarios(fmu_dir=fmu_dir)
    assert seen["exp1"].rows == rows

    # a branch of a point saved at 5 s
    with BranchingRun(build_execution(system), run_parameters(EXP1, system)) as run:
        run.advance(5.0)
        here = run.save()
        branch = run.branch(here, system.stop_time, stop_when=system.stop_when)
    k = round(5.0 / system.step)
    assert branch.rows == rows[k:]

    # the sweep worker (its row holds the final pose and time to park)
    m = {"id": 0, "sample": 0, "start_x": 0.0, "start_y": 1.0, "start_deg": 30.0,
         "target_x": 2.0, "target_y": 0.0, "target_deg": 0.0}
    units = {"controller": str(fmu_dir / "SmcController.fmu"), "plant": str(fmu_dir / "MamrPlant.fmu")}
    job = {"units": units, "step": system.step, "coupling": system.coupling, "stop_time": system.stop_time,
           "wall_limit": 120.0}
    row = sw.run_manoeuvre(m, job)
    assert row["error"] == ""
    assert [row["final_x"], row["final_y"], row["final_deg"]] == sim.summary["final_pose"]
    assert row["time_to_park"] == sim.summary["time_to_park"]


def test_a_sweep_on_model_units_gives_the_fmu_results(fmu_dir):
    base = {"step": 0.01, "coupling": "gauss-seidel", "stop_time": 60.0, "wall_limit": 120.0}
    fmu = dict(base, units={"controller": str(fmu_dir / "SmcController.fmu"),
                            "plant": str(fmu_dir / "MamrPlant.fmu")})
    model = dict(base, units={"controller": "model", "plant": "model"})
    keys = ("parked", "position_error", "heading_error_deg", "time_to_park", "final_x", "final_y",
            "final_deg", "brake_switches", "phases")
    for i, (start, extra) in enumerate([((0.0, 1.0, 30.0), {}), ((0.3, -0.4, -70.0), {"plant.mu_k": 0.5}),
                                        ((-0.5, 0.5, 120.0), {"controller.Kp": 20.0, "plant.m": 4.0})]):
        m = {"id": i, "sample": 0, "start_x": start[0], "start_y": start[1], "start_deg": start[2],
             "target_x": 2.0, "target_y": 0.0, "target_deg": 0.0, **extra}
        a, b = sw.run_manoeuvre(m, fmu), sw.run_manoeuvre(m, model)
        assert a["error"] == b["error"] == ""
        assert {k: a[k] for k in keys} == {k: b[k] for k in keys}


def test_sweep_units_setting_is_checked():
    with pytest.raises(mc.ConfigError, match="sweep.units must be fmu or model"):
        sw.parse_sweep('[sweep]\nunits = "python"\n')
    assert sw.parse_sweep('[sweep]\nunits = "model"\n').units == "model"
