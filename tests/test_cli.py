"""The command line: a real run, and one-line errors for bad input."""

import json
import subprocess
import sys

import pytest

CLI = [sys.executable, "-m", "mamr_cosim.cli"]


def _cli(*args, cwd=None):
    return subprocess.run(CLI + list(args), capture_output=True, text=True, timeout=300, cwd=cwd)


def test_run_json_prints_the_summary(fmu_dir, tmp_path):
    out = _cli("run", "--json", "--fmu-dir", str(fmu_dir), "--out", str(tmp_path))
    assert out.returncode == 0, out.stderr
    lines = out.stdout.strip().splitlines()
    assert len(lines) == 1
    s = json.loads(lines[0])
    for key in ("final_pose", "position_error", "heading_error_deg", "parked", "time_to_park",
                "sim_time", "wall_time", "phases", "brake_switches"):
        assert key in s
    assert s["parked"] and s["position_error"] <= 0.02 and len(s["final_pose"]) == 3
    assert (tmp_path / "exp1" / "trajectory.csv").is_file()


def test_multi_run_scenario_prints_one_object_per_line(fmu_dir, tmp_path):
    out = _cli("run", "exp2", "--json", "--fmu-dir", str(fmu_dir), "--out", str(tmp_path))
    assert out.returncode == 0, out.stderr
    runs = [json.loads(line) for line in out.stdout.strip().splitlines()]
    assert [r["start"][2] for r in runs] == [30.0, 0.0, -60.0]
    assert all(r["parked"] for r in runs)


def test_free_start_target_and_via_points(fmu_dir, tmp_path):
    out = _cli("run", "--start", "0,0,0", "--via", "1,0.5,0", "--target", "2,0,0", "--json",
               "--fmu-dir", str(fmu_dir), "--out", str(tmp_path))
    assert out.returncode == 0, out.stderr
    s = json.loads(out.stdout)
    assert s["run"] == "custom" and s["parked"] and s["position_error"] <= 0.02


def test_plot_writes_the_figures(fmu_dir, tmp_path):
    assert _cli("run", "--fmu-dir", str(fmu_dir), "--out", str(tmp_path)).returncode == 0
    out = _cli("plot", str(tmp_path))
    assert out.returncode == 0, out.stderr
    for name in ("pose.png", "effort.png", "path.png"):
        png = tmp_path / "exp1" / name
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20000


def test_scenarios_lists_the_paper_experiments():
    out = _cli("scenarios")
    assert out.returncode == 0
    for name in ("exp1", "exp2", "exp3", "exp4", "exp5"):
        assert name in out.stdout


@pytest.mark.parametrize("args,fragment", [
    (["run", "exp9"], "unknown scenario 'exp9'"),
    (["run", "--start", "0,1"], "--start '0,1' must be x,y,deg"),
    (["run", "--target", "a,b,c"], "--target 'a,b,c' must be x,y,deg"),
    (["run", "--plant", "/does/not/exist.fmu"], "FMU not found: /does/not/exist.fmu"),
    (["run", "--set", "plant.m=-3"], "parameter m must be positive (got -3.0)"),
    (["run", "--set", "plant.mass=3"], "has no parameter named 'mass'"),
    (["plot", "/does/not/exist"], "run folder not found"),
])
def test_bad_input_gives_one_line_error(fmu_dir, tmp_path, args, fragment):
    if args[0] == "run":
        args = args + ["--fmu-dir", str(fmu_dir), "--out", str(tmp_path)]
    out = _cli(*args)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1, out.stderr
    assert fragment in lines[0] and lines[0].startswith("mamr-cosim: error:")
    assert "Traceback" not in out.stderr


def test_unknown_variable_in_a_connection_gives_one_line_error(fmu_dir, tmp_path):
    # a controller FMU in the plant slot: its variables do not match the connections
    out = _cli("run", "--plant", str(fmu_dir / "SmcController.fmu"), "--fmu-dir", str(fmu_dir),
               "--out", str(tmp_path))
    assert out.returncode == 2
    assert out.stderr.strip() == ("mamr-cosim: error: connection plant.x -> controller.x: "
                                  "unit 'plant' has no output named 'x'")


def _broken_copy(src, dst, drop):
    import zipfile

    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            name = item.filename
            if drop(name):
                continue
            data = zin.read(name)
            if name.startswith("resources/mamr_plant_") and name.endswith(".py"):
                data = b"raise ImportError('this plant cannot be loaded')\n"
            zout.writestr(item, data)
    return dst


@pytest.mark.parametrize("case,fragment", [
    ("slave", "fmi2Instantiate failed for Broken.fmu"),
    ("binary", "cannot load Broken.fmu"),
])
def test_an_fmu_that_cannot_load_gives_one_line_error(fmu_dir, tmp_path, case, fragment):
    if case == "slave":          # the Python slave raises on import: fmi2Instantiate returns NULL
        drop = lambda name: False  # noqa: E731
    else:                        # no binary for this platform
        drop = lambda name: name.startswith("binaries/")  # noqa: E731
    broken = _broken_copy(fmu_dir / "MamrPlant.fmu", tmp_path / "Broken.fmu", drop)
    out = _cli("run", "--plant", str(broken), "--fmu-dir", str(fmu_dir), "--out", str(tmp_path / "run"))
    assert out.returncode == 2, (out.returncode, out.stderr[-2000:])
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and fragment in lines[0], out.stderr
