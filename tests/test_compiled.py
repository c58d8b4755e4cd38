"""The model compiled by Cython (mamr_cosim.compiled): served only for its own sources, and
giving the pure-Python build's results to the last bit, in process and inside the FMUs."""

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from mamr_cosim import compiled

ROOT = Path(__file__).resolve().parents[1]

#: one run in-process (the three-point parking: every phase of the nominal controller) and
#: exp1 through freshly built FMUs; prints the build, the FMUs' compiled modules, the outcomes,
#: and whether every field of the controller's and the monitor's parameter sets is a C slot of
#: its base (params.pxd declares them; a field missing there would live in a dict)
SCRIPT = r"""
import json, sys, types, zipfile
from dataclasses import fields
from pathlib import Path
from mamr_cosim import compiled
from mamr_cosim.model import params as P
from mamr_cosim.fmu.build import build_all
from mamr_cosim.parking.run import run_scenario
from mamr_cosim.parking.scenarios import SCENARIOS
from mamr_cosim.parking.system import SystemDescription

out = Path(sys.argv[1])
summary, _ = run_scenario(SCENARIOS["exp5"].runs[0], SystemDescription(plant="model", controller="model"),
                          out / "inproc")
fmus = build_all(out / "fmus")
in_fmu = sorted(n for n in zipfile.ZipFile(fmus["SmcController"]).namelist() if n.endswith(".so")
                and "/mamr_model_" in n)
fmu_summary, _ = run_scenario(SCENARIOS["exp1"].runs[0],
                              SystemDescription(plant=fmus["MamrPlant"], controller=fmus["SmcController"]),
                              out / "fmu")
slots = [isinstance(vars(base).get(f.name), (types.GetSetDescriptorType, types.MemberDescriptorType))
         for base, cls in ((P.ControllerFields, P.ControllerParams), (P.MonitorFields, P.MonitorParams))
         for f in fields(cls)]
print(json.dumps({"build": compiled.active(), "in_fmu": len(in_fmu), "inproc": summary, "fmu": fmu_summary,
                  "slots": [all(slots), any(slots)]}))
"""

#: summary fields that are timings of this machine or paths of this run, not results
NOT_RESULTS = ("wall_time", "setup_time", "run_time", "cpu_time", "real_time_factor", "csv", "units")


def _run(out, cache, compiled_on):
    env = dict(os.environ, MAMR_COSIM_CACHE=str(cache), MAMR_COSIM_COMPILED="1" if compiled_on else "0",
               PYTHONPATH=str(ROOT))
    run = subprocess.run([sys.executable, "-c", SCRIPT, str(out)], env=env, capture_output=True, text=True,
                         timeout=900)
    assert run.returncode == 0, run.stderr[-3000:]
    result = json.loads(run.stdout.strip().splitlines()[-1])
    for key in ("inproc", "fmu"):
        result[key] = {k: v for k, v in result[key].items() if k not in NOT_RESULTS}
    return result


def test_a_set_is_keyed_by_the_bytes_of_its_sources_and_its_package(tmp_path):
    src = tmp_path / "model"
    shutil.copytree(compiled.source_dir(), src, ignore=shutil.ignore_patterns("__pycache__"))
    key = compiled.source_key(src)
    assert key == compiled.source_key(compiled.source_dir())
    assert compiled.source_key(src, "mamr_model_0123") != key          # classes carry the package name
    plant = src / "plant.py"
    plant.write_text(plant.read_text() + "\n# a comment moves the line numbers a traceback shows\n")
    assert compiled.source_key(src) != key
    assert set(compiled.sources(src)) == {p.stem for p in src.glob("*.py")} - {"__init__"}


def test_nothing_compiled_means_the_python_sources_and_the_switch_turns_it_off(tmp_path, monkeypatch):
    monkeypatch.setenv("MAMR_COSIM_CACHE", str(tmp_path))
    assert compiled.available() == {}
    assert compiled.for_fmu(compiled.source_dir(), "mamr_model_0123") == {}
    monkeypatch.setenv(compiled.COMPILED_ENV, "0")
    assert not compiled.enabled()
    monkeypatch.setenv(compiled.COMPILED_ENV, "1")
    assert compiled.enabled()


def test_without_cython_compiling_is_a_one_line_error(tmp_path, monkeypatch):
    monkeypatch.setenv("MAMR_COSIM_CACHE", str(tmp_path))
    monkeypatch.setattr(compiled, "cython_version", lambda: None)
    with pytest.raises(compiled.CompileError, match=r"needs Cython: pip install 'mamr-cosim\[fast\]'"):
        compiled.compile_package()


@pytest.mark.slow
@pytest.mark.skipif(compiled.cython_version() is None or shutil.which("gcc") is None,
                    reason="needs Cython and gcc")
def test_the_compiled_model_gives_the_python_results_bit_for_bit(tmp_path):
    cache = tmp_path / "cache"
    pure = _run(tmp_path / "pure", cache, compiled_on=True)         # nothing compiled yet
    assert pure["build"] == "python" and pure["in_fmu"] == 0 and pure["slots"] == [False, False]
    env = dict(os.environ, MAMR_COSIM_CACHE=str(cache), PYTHONPATH=str(ROOT))
    done = subprocess.run([sys.executable, "-m", "mamr_cosim.cli", "compile", "--jobs", "2"], env=env,
                          capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-3000:]
    fast = _run(tmp_path / "fast", cache, compiled_on=True)
    assert fast["build"] == "compiled" and fast["slots"] == [True, True]
    assert fast["in_fmu"] == len(compiled.sources())                # every model module, in the FMU
    assert fast["inproc"] == pure["inproc"] and fast["fmu"] == pure["fmu"]
    assert fast["inproc"]["parked"] and fast["fmu"]["parked"]
    for run in ("inproc", "fmu"):                                   # every recorded value, every step
        a = (tmp_path / "pure" / run / "trajectory.csv").read_bytes()
        assert a == (tmp_path / "fast" / run / "trajectory.csv").read_bytes()
    off = _run(tmp_path / "off", cache, compiled_on=False)          # the switch: the sources again
    assert off["build"] == "python" and off["in_fmu"] == 0 and off["inproc"] == pure["inproc"]
    with zipfile.ZipFile(tmp_path / "fast" / "fmus" / "MamrPlant.fmu") as z:
        assert any(n.endswith(compiled.SUFFIX) for n in z.namelist())
