"""Numbers as a person reads them: grid times rounded in the summary, no pose printed as none,
no "(None Hz)", one worker is "1 worker"."""

import json

from mamr_cosim.cli import main
from mamr_cosim.cli.run import pose_errors
from mamr_cosim.parking.outcome import Outcome


def _outcome(**changes):
    fields = dict(run="exp1", start=[0.0, 1.0, 30.0], target=[2.0, 0.0, 0.0], final_pose=[2.0, 0.0, 0.5],
                  position_error=0.0049, heading_error_deg=0.52, parked=True,
                  time_to_park=0.02 * 502, sim_time=0.02 * 502, wall_time=0.4, phases=["ALIGN"],
                  brake_switches=150, stopped_by="condition", fault="brake_2_off", fault_time=0.1 * 58,
                  csv=None, units={}, model_hash="")
    fields.update(changes)
    return Outcome(**fields)


def test_summary_times_are_rounded_and_sweep_rows_keep_them():
    outcome = _outcome()
    assert outcome.time_to_park == 10.040000000000001 and outcome.fault_time == 5.800000000000001
    summary = outcome.as_summary()
    assert (summary["time_to_park"], summary["sim_time"], summary["fault_time"]) == (10.04, 10.04, 5.8)
    text = json.dumps(summary)
    assert '"time_to_park": 10.04,' in text and '"fault_time": 5.8,' in text
    assert outcome.as_row()["time_to_park"] == 10.040000000000001       # the sweep's table: as computed
    unparked = _outcome(parked=False, time_to_park=None, fault="none", fault_time=None).as_summary()
    assert unparked["time_to_park"] is None and unparked["fault_time"] is None


def test_a_run_without_a_pose_prints_no_position_error():
    assert pose_errors({"position_error": 0.0049, "heading_error_deg": 0.52}) == \
        "position error 4.9 mm, heading error +0.52 deg"
    for placeholder in (999999999.9273, float("nan"), float("inf"), None):
        assert pose_errors({"position_error": placeholder, "heading_error_deg": 0.0}) == \
            "no pose of the robot (position and heading error unknown)"


def test_mocap_check_with_no_rate_says_so(monkeypatch, capsys):
    report = {"server": "Motive 3.0", "natnet_version": "4.1",
              "bodies": [{"name": "MAMR", "id": 1, "seen": True}], "frames": 1, "seconds": 1.0,
              "rate_hz": None, "latency_p50_ms": None, "latency_p99_ms": None,
              "lost_frames": 0, "rejected_packets": 0, "bad_packets": 0}
    monkeypatch.setattr("mamr_cosim.hil.mocap_check.mocap_check", lambda url, seconds: report)
    assert main(["mocap-check", "natnet://127.0.0.1", "--seconds", "1"]) == 0
    out = capsys.readouterr().out
    assert "None" not in out
    assert "1 frame in 1 s (no rate: fewer than 2 frames)" in out
    monkeypatch.setitem(report, "rate_hz", 99.5)
    monkeypatch.setitem(report, "frames", 100)
    assert main(["mocap-check", "natnet://127.0.0.1", "--seconds", "1"]) == 0
    assert "100 frames in 1 s (99.5 Hz)" in capsys.readouterr().out


def test_a_sweep_on_one_worker_says_1_worker(tmp_path):
    import subprocess
    import sys

    toml = tmp_path / "one.toml"
    toml.write_text("[sweep]\nseed = 1\nstop_time = 0.2\n\n[start]\nx = 0.0\ny = 1.0\ndeg = 30.0\n")
    out = subprocess.run([sys.executable, "-m", "mamr_cosim.cli", "sweep", str(toml),
                          "--out", str(tmp_path / "s"), "--units", "model", "--workers", "1", "--no-plots"],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert "manoeuvres/s on 1 worker):" in out.stdout and "1 of 1 manoeuvres done" in out.stdout
