"""The command line does what it says: poses with negative numbers, fwd/back waypoints, exit
statuses, a run folder one run at a time, Ctrl-C at any moment, warnings, replay mismatches."""

import json
import signal
import subprocess
import sys
import time

import pytest

from mamr_cosim.cli import _summary_line
from mamr_cosim.runner import RunFolderLock
from mamr_cosim.scenarios import ScenarioRun

CLI = [sys.executable, "-m", "mamr_cosim.cli"]


def _cli(*args, timeout=300):
    return subprocess.run(CLI + list(args), capture_output=True, text=True, timeout=timeout)


def _one_line_error(out):
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in out.stderr, out.stderr
    return lines[0]


def test_negative_numbers_in_poses_and_direction_words(fmu_dir, tmp_path):
    out = _cli("run", "--start", "0,0,0", "--target", "-1,0.5,0", "--json", "--fmu-dir", str(fmu_dir),
               "--out", str(tmp_path / "a"))
    assert out.returncode == 0, out.stderr
    s = json.loads(out.stdout)
    assert s["target"] == [-1.0, 0.5, 0.0] and s["parked"] and s["position_error"] < 0.02
    out = _cli("run", "--start", "0,1,30", "--via", "2,0,0,fwd", "--target", "0,0,0,back", "--json",
               "--fmu-dir", str(fmu_dir), "--out", str(tmp_path / "b"))
    assert out.returncode == 0, out.stderr
    s = json.loads(out.stdout)
    assert s["parked"] and s["position_error"] < 0.02
    system = json.loads((tmp_path / "b" / "custom" / "system.json").read_text())
    assert system["run"]["waypoints"] == [[2.0, 0.0, 0.0, 1], [0.0, 0.0, 0.0, -1]]
    bad = _cli("run", "--via", "2,0,0,sideways", "--fmu-dir", str(fmu_dir), "--out", str(tmp_path / "c"))
    assert bad.returncode == 2 and "fwd or back" in _one_line_error(bad)


def test_run_exits_1_when_a_run_does_not_park(fmu_dir, tmp_path):
    out = _cli("run", "--t-stop", "2", "--fmu-dir", str(fmu_dir), "--out", str(tmp_path))
    assert out.returncode == 1
    assert "NOT parked within 2.0 s" in out.stdout


def test_a_run_folder_being_written_is_refused(fmu_dir, tmp_path):
    with RunFolderLock(tmp_path / "exp1"):
        out = _cli("run", "--fmu-dir", str(fmu_dir), "--out", str(tmp_path))
    assert out.returncode == 2
    assert "is being written by another run" in _one_line_error(out)
    assert not (tmp_path / "exp1" / "trajectory.csv").exists()
    free = _cli("run", "--fmu-dir", str(fmu_dir), "--out", str(tmp_path))   # the lock went with its holder
    assert free.returncode == 0, free.stderr


def test_a_missing_fmu_the_user_named_is_reported_missing(fmu_dir, tmp_path):
    out = _cli("run", "--controller", str(tmp_path / "Mine.fmu"), "--fmu-dir", str(fmu_dir),
               "--out", str(tmp_path))
    assert out.returncode == 2
    assert _one_line_error(out) == f"mamr-cosim: error: FMU not found: {tmp_path / 'Mine.fmu'}"


def test_a_step_the_controller_is_not_tuned_for_gets_a_warning(tmp_path):
    out = _cli("run", "--plant", "model", "--controller", "model", "--step", "0.1", "--t-stop", "1",
               "--out", str(tmp_path))
    assert "mamr-cosim: warning: communication step 0.1 s is outside 0.005-0.05 s" in out.stderr
    quiet = _cli("run", "--plant", "model", "--controller", "model", "--out", str(tmp_path / "q"))
    assert "warning" not in quiet.stderr


def _default_ctrl_c():
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _interrupt_after(args, wait_for, tmp_path, delay=0.0):
    # Ctrl-C as in a terminal: the command starts with SIGINT at its default even when this test
    # runs where it is ignored (a CI script's background job), which Python and the CLI keep
    proc = subprocess.Popen(CLI + args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=_default_ctrl_c)
    deadline = time.monotonic() + 120
    while wait_for is not None and not wait_for() and time.monotonic() < deadline:
        time.sleep(0.02)
    time.sleep(delay)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    return proc.returncode, err


def test_ctrl_c_mid_run_ends_with_130_one_line_and_the_record(fmu_dir, tmp_path):
    # a tolerance it never meets, and no limit on the corrections (else after max_attempts it
    # stops with "no progress" and the run ends), keeps the run going for 3000 s of simulated time
    args = ["run", "--fmu-dir", str(fmu_dir), "--out", str(tmp_path), "--t-stop", "3000",
            "--set", "controller.position_tol=1e-9", "--set", "controller.max_attempts=1e9"]
    csv = tmp_path / "exp1" / "trajectory.csv"
    rc, err = _interrupt_after(args, lambda: csv.exists() and csv.stat().st_size > 20000, tmp_path)
    assert rc == 130, err
    where = tmp_path / "exp1"
    assert err.strip().splitlines() == [f"mamr-cosim: interrupted; what was computed is in {where}"]
    rows = csv.read_text().splitlines()
    times = [float(r.split(",")[0]) for r in rows[1:]]
    assert len(times) > 100 and times == sorted(times)
    summary = json.loads((tmp_path / "exp1" / "summary.json").read_text())
    assert summary["error"] == "error: KeyboardInterrupt" and not summary["parked"]


@pytest.mark.parametrize("delay", [0.0, 0.15, 0.4])
def test_ctrl_c_at_start_up_says_interrupted_and_no_record(tmp_path, delay):
    rc, err = _interrupt_after(["run", "--plant", "model", "--controller", "model", "--out", str(tmp_path),
                                "--t-stop", "100000", "--set", "controller.position_tol=1e-9",
                                "--set", "controller.max_attempts=1e9"],
                               None, tmp_path, delay)
    if rc == 130:
        assert "Traceback" not in err and err.strip().startswith("mamr-cosim: interrupted")
        if not (tmp_path / "exp1" / "trajectory.csv").exists():
            assert err.strip() == "mamr-cosim: interrupted"
    else:                                   # the signal came before Python could take it
        assert rc == -signal.SIGINT


def test_the_printed_line_carries_the_replay_mismatches():
    run = ScenarioRun("exp1", (0.0, 1.0, 30.0), ((2.0, 0.0, 0.0, 0),))
    summary = {"parked": True, "time_to_park": 13.02, "position_error": 0.0067, "heading_error_deg": 0.76,
               "brake_switches": 485, "wall_time": 0.2, "sim_time": 13.02, "replay_mismatches": 301}
    line = _summary_line(run, summary, "runs/x")
    assert line.startswith("exp1: parked after 13.02 s") and "301 command mismatches with the log" in line


def test_a_ctrl_c_the_command_was_started_to_ignore_stays_ignored():
    """``nohup mamr-cosim sweep ... &`` from a script: SIGINT ignored, as Python itself leaves it."""
    import os

    from mamr_cosim.cosim import interrupt

    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with interrupt.deferred():
            assert signal.getsignal(signal.SIGINT) == signal.SIG_IGN
            os.kill(os.getpid(), signal.SIGINT)
            interrupt.check()                  # nothing was noted
        assert signal.getsignal(signal.SIGINT) == signal.SIG_IGN
        signal.signal(signal.SIGINT, signal.default_int_handler)
        with interrupt.deferred():             # at Python's default, the first Ctrl-C is noted, not raised
            assert signal.getsignal(signal.SIGINT) is not signal.default_int_handler
            os.kill(os.getpid(), signal.SIGINT)
            with pytest.raises(KeyboardInterrupt):
                interrupt.check()
    finally:
        signal.signal(signal.SIGINT, previous)


def test_identify_is_a_command_and_ends_when_the_schedule_has_played(tmp_path):
    where = ("--plant", "model", "--start", "0.5,-0.2,10", "--json")
    out = _cli("identify", *where, "--out", str(tmp_path / "a"))
    assert out.returncode == 0, out.stderr
    s = json.loads(out.stdout)
    assert s["stopped_by"] == "schedule played" and not s["parked"] and s["phases"] == []
    assert 29.0 < s["sim_time"] < 30.0 and s["start"] == [0.5, -0.2, 10.0]
    csv = (tmp_path / "a" / "identify" / "trajectory.csv").read_text()
    header = csv.splitlines()[0].split(",")
    assert "controller.done" in header and "controller.parked" not in header
    # 'run identify' is the same command
    alias = _cli("run", "identify", *where, "--out", str(tmp_path / "b"))
    assert alias.returncode == 0, alias.stderr
    assert (tmp_path / "b" / "identify" / "trajectory.csv").read_text() == csv
    wrong = _cli("run", "identify", "--plant", "model", "--target", "1,0,0", "--out", str(tmp_path / "c"))
    assert wrong.returncode == 2 and "open loop" in _one_line_error(wrong)


def test_the_printed_line_says_why_the_run_ended_and_names_the_fault(fmu_dir, tmp_path):
    def line(*settings):
        sets = [a for s in settings for a in ("--set", s)]
        out = _cli("run", "exp1", "--fmu-dir", str(fmu_dir), "--out", str(tmp_path / settings[0]), *sets)
        return out.returncode, out.stdout.strip().splitlines()[-1]

    rc, text = line("plant.fault=drive_off", "plant.fault_time=5")
    assert rc == 1
    assert text.startswith("exp1: NOT parked: stopped by drive fault at 5.49 s, "
                           "fault drive_off detected at 5.42 s;")
    rc, text = line("plant.fault=brake_2_off", "plant.fault_time=5")
    assert rc == 0
    assert text.startswith("exp1: parked after 23.04 s, fault brake_2_off detected at 5.80 s;")
    run = ScenarioRun("exp1", (0.0, 1.0, 30.0), ((2.0, 0.0, 0.0, 0),))
    summary = {"parked": False, "time_to_park": None, "position_error": 0.5, "heading_error_deg": 3.0,
               "brake_switches": 4, "wall_time": 0.2, "sim_time": 2.0, "stopped_by": "time limit",
               "fault": "none", "fault_time": None}
    assert _summary_line(run, summary, "runs/x").startswith("exp1: NOT parked within 2.0 s (time limit);")
