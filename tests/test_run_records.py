"""Run folders that never lie: a setup failure leaves the earlier record whole, a rerun
replaces the whole record (no stale figures), a failed first run leaves no empty folder."""

import hashlib
import json
import subprocess
import sys

CLI = [sys.executable, "-m", "mamr_cosim.cli"]


def _cli(*args, timeout=300):
    return subprocess.run(CLI + list(args), capture_output=True, text=True, timeout=timeout)


def _digests(folder):
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir())}


def test_a_run_failing_in_setup_leaves_the_earlier_record_whole(fmu_dir, tmp_path):
    first = _cli("run", "exp1", "--t-stop", "1", "--fmu-dir", str(fmu_dir), "--out", str(tmp_path))
    assert first.returncode == 1, first.stderr
    run_dir = tmp_path / "exp1"
    (run_dir / "pose.png").write_bytes(b"a figure of the first run")
    before = _digests(run_dir)
    assert set(before) == {"pose.png", "summary.json", "system.json", "trajectory.csv"}
    for setting in ("plant.mu_kk=2", "plant.m=-1"):
        bad = _cli("run", "exp1", "--t-stop", "1", "--fmu-dir", str(fmu_dir), "--out", str(tmp_path),
                   "--set", setting)
        assert bad.returncode == 2
        assert _digests(run_dir) == before, setting
    # a rerun that starts replaces the whole record: the first run's figure goes with it
    again = _cli("run", "exp1", "--t-stop", "0.5", "--fmu-dir", str(fmu_dir), "--out", str(tmp_path))
    assert again.returncode == 1, again.stderr
    assert sorted(p.name for p in run_dir.iterdir()) == ["summary.json", "system.json", "trajectory.csv"]
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["sim_time"] == 0.5
    assert summary["csv"] == str(run_dir / "trajectory.csv")


def test_a_first_run_failing_in_setup_leaves_no_folder(fmu_dir, tmp_path):
    bad = _cli("run", "exp1", "--fmu-dir", str(fmu_dir), "--out", str(tmp_path / "new"), "--set",
               "plant.mu_kk=2")
    assert bad.returncode == 2
    assert "mu_kk" in bad.stderr
    assert not (tmp_path / "new" / "exp1").exists()


def test_a_replay_into_the_folder_of_its_log_is_refused(tmp_path):
    import pytest

    from mamr_cosim.errors import ConfigError
    from mamr_cosim.parking.run import execute
    from mamr_cosim.parking.scenarios import get_scenario
    from mamr_cosim.parking.system import SystemDescription

    log = tmp_path / "exp1" / "frames.log"
    log.parent.mkdir()
    log.write_text("a frame log of an earlier run\n")
    system = SystemDescription(plant=f"replay:{log}", controller="model")
    with pytest.raises(ConfigError, match="would replace; give another --out"):
        execute(get_scenario("exp1").runs[0], system, tmp_path / "exp1")
    assert log.read_text() == "a frame log of an earlier run\n"


def test_claim_numbered_takes_the_next_number_and_release_gives_an_empty_one_back(tmp_path):
    from mamr_cosim.parking.run_folder import claim_numbered, release_if_empty

    (tmp_path / "custom-2").mkdir()
    (tmp_path / "custom-x").mkdir()          # not a number: ignored
    (tmp_path / "other-7").mkdir()           # another run's: ignored
    first = claim_numbered(tmp_path, "custom")
    assert first == tmp_path / "custom-3" and first.is_dir()
    assert claim_numbered(tmp_path, "custom") == tmp_path / "custom-4"
    assert claim_numbered(tmp_path / "new", "exp1") == tmp_path / "new" / "exp1-1"
    release_if_empty(first)
    assert not first.exists()
    (tmp_path / "custom-4" / "summary.json").write_text("{}")
    release_if_empty(tmp_path / "custom-4")
    assert (tmp_path / "custom-4" / "summary.json").is_file()


def test_free_runs_without_out_get_new_numbered_folders_and_a_rerun_drops_the_old_figures(tmp_path):
    model = ("--plant", "model", "--controller", "model", "--t-stop", "0.5", "--json")

    def run(*args):
        return subprocess.run(CLI + ["run", *args, *model], capture_output=True, text=True, timeout=300,
                              cwd=tmp_path)

    free = ("--start", "0,0,0", "--target", "1,0,0")
    for n in (1, 2):
        proc = run(*free)
        assert proc.returncode == 1, proc.stderr            # 0.5 s: not parked yet
        assert json.loads(proc.stdout)["csv"] == f"runs/custom/custom-{n}/trajectory.csv"
    bad = run(*free, "--set", "plant.m=-1")
    assert bad.returncode == 2
    assert sorted(p.name for p in (tmp_path / "runs" / "custom").iterdir()) == ["custom-1", "custom-2"]
    named = run("exp1", "--start", "0,0.5,0")                 # a named scenario's free run: numbered too
    assert json.loads(named.stdout)["csv"] == "runs/exp1/exp1-1/trajectory.csv"
    # a named scenario without a changed task keeps its one folder; its rerun replaces the record
    folder = tmp_path / "runs" / "exp1" / "exp1"
    assert json.loads(run("exp1").stdout)["csv"] == "runs/exp1/exp1/trajectory.csv"
    plot = subprocess.run(CLI + ["plot", str(folder)], capture_output=True, text=True, timeout=300)
    assert plot.returncode == 0, plot.stderr
    assert {"pose.png", "effort.png", "path.png"} <= {p.name for p in folder.iterdir()}
    assert json.loads(run("exp1").stdout)["csv"] == "runs/exp1/exp1/trajectory.csv"
    assert sorted(p.name for p in folder.iterdir()) == ["summary.json", "system.json", "trajectory.csv"]
