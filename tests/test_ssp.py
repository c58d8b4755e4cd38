"""SSP export: fmpy's SSP reader accepts it, our master runs it, libcosim runs it too."""

import json
import math
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from mamr_cosim.errors import ConfigError
from mamr_cosim.runner import run_scenario
from mamr_cosim.scenarios import get_scenario
from mamr_cosim.ssp import read_ssp, write_ssp
from mamr_cosim.system import SystemDescription

EXP5 = get_scenario("exp5").runs[0]


@pytest.fixture(scope="module")
def ssp(fmus, tmp_path_factory):
    system = SystemDescription(plant=fmus["plant"], controller=fmus["controller"],
                               plant_parameters={"mu_k": 0.6}, controller_parameters={"Kp": 18.0},
                               stop_time=40.0)
    path = tmp_path_factory.mktemp("ssp") / "exp5.ssp"
    return write_ssp(path, EXP5, system), system


def test_fmpy_ssp_reader_reads_the_package(ssp):
    from fmpy.ssp.ssd import read_ssd

    path, _ = ssp
    ssd = read_ssd(str(path), validate=True)  # against the SSP 1.0 schema
    assert ssd.name == "exp5"
    comps = {c.name: c for c in ssd.system.elements}
    assert {n: c.source for n, c in comps.items()} == {"plant": "resources/MamrPlant.fmu",
                                                      "controller": "resources/SmcController.fmu"}
    values = {n: {p.name: p.value for b in c.parameterBindings for ps in b.parameterValues
                  for p in ps.parameters} for n, c in comps.items()}
    assert float(values["plant"]["mu_k"]) == 0.6 and float(values["plant"]["y0"]) == 1.0
    assert float(values["plant"]["theta0"]) == math.radians(30)
    assert values["controller"]["waypoints"] == EXP5.waypoint_string()
    assert float(values["controller"]["Kp"]) == 18.0
    links = {(c.startElement, c.startConnector, c.endElement, c.endConnector) for c in ssd.system.connections}
    assert ("plant", "theta", "controller", "theta") in links
    assert ("controller", "brake_2", "plant", "brake_2") in links
    assert len(links) == 6
    kinds = {k.name: k.kind for k in comps["plant"].connectors}
    assert kinds["F_d"] == "input" and kinds["x"] == "output" and kinds["m"] == "parameter"
    with zipfile.ZipFile(path) as z:
        assert {"resources/MamrPlant.fmu", "resources/SmcController.fmu"} <= set(z.namelist())


def test_our_master_runs_the_ssp_like_the_system_it_came_from(ssp, tmp_path):
    path, system = ssp
    direct, r1 = run_scenario(EXP5, system)
    loaded, run = read_ssp(path, tmp_path)
    assert (loaded.step, loaded.coupling, loaded.order, loaded.stop_time) == (0.01, "gauss-seidel",
                                                                             ("controller", "plant"), 40.0)
    again, r2 = run_scenario(run, loaded)
    assert direct["parked"] and again["parked"]
    assert np.array_equal(np.array(r1.rows, dtype=float), np.array(r2.rows, dtype=float))


def test_libcosim_runs_our_ssp(ssp, tmp_path):
    pytest.importorskip("libcosimpy")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    path, system = ssp
    log_output_level(CosimLogLevel.WARNING)
    unpacked = tmp_path / "unpacked"
    with zipfile.ZipFile(path) as z:
        z.extractall(unpacked)
    ex = CosimExecution.from_ssp_file(str(unpacked), step_size=round(0.01 * 1e9))
    p = ex.slave_index_from_instance_name("plant")
    pv = {v.name.decode(): v.reference for v in ex.slave_variables(p)}
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    jacobi = SystemDescription(**{**system.__dict__, "coupling": "jacobi", "stop_when": None,
                                  "stop_time": 15.0})
    _, ours = run_scenario(EXP5, jacobi)
    xy = []
    for _ in range(len(ours.rows) - 1):
        assert ex.step()
        xy.append(obs.last_real_values(p, [pv["x"], pv["y"]]))
    xy = np.array(xy)
    a = ours.as_arrays()
    rms = np.sqrt(np.mean((xy[:, 0] - a["plant.x"][1:]) ** 2 + (xy[:, 1] - a["plant.y"][1:]) ** 2))
    assert rms <= 1e-3  # the parameter sets (mu_k, Kp, start pose, waypoints) reached libcosim's FMUs
    assert np.ptp(xy[:, 0]) > 1.0


def test_cli_export_and_run_system(fmu_dir, tmp_path):
    out = tmp_path / "exp1.ssp"
    cli = [sys.executable, "-m", "mamr_cosim.cli"]
    subprocess.run(cli + ["export-ssp", "exp1", "--fmu-dir", str(fmu_dir), "--out", str(out),
                          "--set", "plant.mu_k=0.65", "--coupling", "jacobi"],
                   check=True, capture_output=True)
    res = subprocess.run(cli + ["run", "--system", str(out), "--json", "--out", str(tmp_path / "run")],
                         check=True, capture_output=True, text=True)
    summary = json.loads(res.stdout)
    assert summary["parked"] and summary["position_error"] < 0.02
    # the record is in OUT/RUN and names FMUs that are still there (unpacked into the run folder)
    system = json.loads((tmp_path / "run" / "exp1" / "system.json").read_text())["system"]
    assert system["coupling"] == "jacobi" and system["parameters"]["plant"]["mu_k"] == 0.65
    assert all(Path(p).is_file() and Path(p).is_relative_to(tmp_path / "run" / "exp1")
               for p in system["units"].values())


def test_cli_run_system_honours_every_option(fmu_dir, tmp_path):
    out = tmp_path / "x.ssp"
    cli = [sys.executable, "-m", "mamr_cosim.cli"]
    subprocess.run(cli + ["export-ssp", "--fmu-dir", str(fmu_dir), "--out", str(out)], check=True,
                   capture_output=True)
    res = subprocess.run(cli + ["run", "--system", str(out), "--coupling", "jacobi", "--step", "0.005",
                                "--t-stop", "5", "--set", "plant.m=6", "--json",
                                "--out", str(tmp_path / "r")], capture_output=True, text=True)
    summary = json.loads(res.stdout)
    assert summary["system"]["coupling"] == "jacobi" and summary["system"]["step"] == 0.005
    assert summary["system"]["stop_time"] == 5.0 and summary["system"]["parameters"]["plant"]["m"] == 6.0
    assert summary["sim_time"] == pytest.approx(5.0)
    rows = (tmp_path / "r" / "exp1" / "trajectory.csv").read_text().splitlines()
    assert len(rows) == 1 + 1001 and rows[2].startswith("0.005,")
    bad = subprocess.run(cli + ["run", "--system", str(out), "--plant", "model"],
                         capture_output=True, text=True)
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "--plant" in bad.stderr
    missing = tmp_path / "missing.ssp"
    bad = subprocess.run(cli + ["run", "--system", str(missing)], capture_output=True, text=True)
    assert bad.returncode == 2
    assert bad.stderr.strip() == f"mamr-cosim: error: SSP file not found: {missing}"


def test_read_ssp_rejects_other_files(tmp_path):
    junk = tmp_path / "junk.ssp"
    junk.write_text("not a zip")
    with pytest.raises(ConfigError, match="not an SSP archive"):
        read_ssp(junk, tmp_path)


def test_a_malformed_ssp_is_a_one_line_error(tmp_path):
    import subprocess
    import sys
    import zipfile

    bad = tmp_path / "bad.ssp"
    with zipfile.ZipFile(bad, "w") as z:
        z.writestr("SystemStructure.ssd",
                   '<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/'
                   'SystemStructureDescription"/>')
    out = subprocess.run([sys.executable, "-m", "mamr_cosim.cli", "run", "--system", str(bad)],
                         capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "is not an SSP package this tool can run" in lines[0]


def test_export_ssp_checks_parameters_before_it_writes_anything(fmu_dir, tmp_path):
    cli = [sys.executable, "-m", "mamr_cosim.cli", "export-ssp", "exp1", "--fmu-dir", str(fmu_dir)]
    out = tmp_path / "x.ssp"
    bad = subprocess.run(cli + ["--out", str(out), "--set", "plant.mu_kk=2"], capture_output=True, text=True)
    assert bad.returncode == 2 and "'mu_kk' is not a parameter" in bad.stderr
    assert list(tmp_path.iterdir()) == []          # no package, no temporary file
    bound = subprocess.run(cli + ["--out", str(out), "--set", "plant.m=-1"], capture_output=True, text=True)
    assert bound.returncode == 2 and "parameter m must be positive" in bound.stderr
    assert list(tmp_path.iterdir()) == []
    # a good export over an old file replaces it whole; a failing one leaves it as it was
    good = subprocess.run(cli + ["--out", str(out)], capture_output=True, text=True)
    assert good.returncode == 0, good.stderr
    before = out.read_bytes()
    again = subprocess.run(cli + ["--out", str(out), "--set", "plant.mu_kk=2"], capture_output=True,
                           text=True)
    assert again.returncode == 2
    assert out.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == ["x.ssp"]
    assert read_ssp(out, None)[1].name == "exp1"
