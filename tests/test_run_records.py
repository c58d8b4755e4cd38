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
