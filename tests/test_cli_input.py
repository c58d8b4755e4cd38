"""Bad input is one line and exit 2, with a pointer to --help; names the user gave are kept or refused."""

import json
import subprocess
import sys

import pytest

from mamr_cosim.cli import error_text

CLI = [sys.executable, "-m", "mamr_cosim.cli"]


def _cli(*args, timeout=300, cwd=None):
    return subprocess.run(CLI + list(args), capture_output=True, text=True, timeout=timeout, cwd=cwd)


@pytest.mark.parametrize(("args", "says"), [
    (["run", "--t-stop", "0"],
     "argument --t-stop: must be a time above 0 s (got 0) (see 'mamr-cosim run --help')"),
    (["run", "--t-stop", "-1"], "argument --t-stop: must be a time above 0 s (got -1)"),
    (["run", "--step", "0"], "argument --step: must be a time above 0 s (got 0)"),
    (["run", "--substep", "nan"], "argument --substep: must be a time above 0 s (got nan)"),
    (["sweep", "x.toml", "--step", "x"], None),
    (["run", "--coupling", "jacoby"], "argument --coupling: invalid choice: 'jacoby'"),
    (["run", "--strat", "0,0,0"], "--strat"),
    (["calibrate", "runs/x"],
     "the following arguments are required: --fit (see 'mamr-cosim calibrate --help')"),
    (["run", "exp11"],
     "unknown scenario 'exp11' (did you mean 'exp1'?); known: exp1, exp2, exp3, exp4, exp5, identify"),
])
def test_bad_input_is_one_line_and_exit_2(args, says, tmp_path):
    out = _cli(*args, cwd=tmp_path)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "usage:" not in out.stderr and "warning" not in out.stderr, out.stderr
    assert lines[0].startswith("mamr-cosim: error: ")
    if says is not None:
        assert says in lines[0]
    assert "--help" in lines[0] or "unknown scenario" in lines[0]
    assert list(tmp_path.iterdir()) == []


def test_the_scenario_list_names_identify():
    out = _cli("scenarios")
    assert out.returncode == 0
    assert [line.split()[0] for line in out.stdout.splitlines() if not line.startswith(" ")] == [
        "exp1", "exp2", "exp3", "exp4", "exp5", "identify"]


def test_an_os_error_is_its_path_and_what_went_wrong():
    assert error_text(PermissionError(13, "Permission denied", "runs/x/exp1")) == \
        "runs/x/exp1: cannot be read or written (permission denied)"
    assert error_text(FileNotFoundError(2, "No such file or directory", "runs/y")) == \
        "runs/y: No such file or directory"


def test_a_scenario_keeps_its_name_with_a_new_start_and_an_ssp_names_its_run(fmu_dir, tmp_path):
    out = _cli("run", "exp1", "--start", "0,1,20", "--t-stop", "0.5", "--json", "--fmu-dir", str(fmu_dir),
               "--out", str(tmp_path / "a"))
    assert out.returncode == 1, out.stderr
    summary = json.loads(out.stdout)
    assert summary["run"] == "exp1" and summary["start"] == [0.0, 1.0, 20.0]
    assert sorted(p.name for p in (tmp_path / "a").iterdir()) == ["exp1"]
    ssp = tmp_path / "exp1.ssp"
    assert _cli("export-ssp", "exp1", "--fmu-dir", str(fmu_dir), "--out", str(ssp)).returncode == 0
    bad = _cli("run", "exp2", "--system", str(ssp), "--out", str(tmp_path / "b"))
    assert bad.returncode == 2
    assert bad.stderr.strip() == (f"mamr-cosim: error: {ssp} holds the run 'exp1', not scenario 'exp2': "
                                  "--system runs its package's run; leave the scenario name out")
    assert not (tmp_path / "b").exists()
