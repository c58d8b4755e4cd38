"""The rig on one machine: virtual robot with --natnet (Motive emulator) + run --pose natnet://...

Real-time end-to-end runs with generous bounds and the link settings of test_hil: this
shared machine stalls processes for 80-110 ms at times under load, so the runs hold a pose
for up to 0.4 s (0.2 s where the stream is stopped on purpose) instead of the default
0.1 s, whose logic is tested on an injected clock in test_natnet.py.
"""

import json
import math
import socket
import subprocess

import pytest
from test_hil import CLI, TOLERANT, read_events, virtual_robot

from mamr_cosim.hil import protocol as P
from mamr_cosim.hil.virtual import ModelHardware
from mamr_cosim.model import Plant, PlantParams

SETS = [a for k, v in TOLERANT.items() for a in ("--set", f"plant.{k}={v:g}")]


def free_udp_port():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def run_cli(args, timeout=120):
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=timeout)


def test_the_robot_reports_no_pose_when_motion_capture_gives_it():
    plant = Plant(PlantParams(), 1.0, 2.0, 0.5)
    hw = ModelHardware(plant, lambda: 0.0, report_pose=False)
    assert not hw.capabilities & P.CAP_POSE and hw.capabilities & P.CAP_WHEEL_SPEEDS
    assert hw.sense()[:3] == (0.0, 0.0, 0.0)
    assert hw.pose_now() == pytest.approx((1.0, 2.0, 0.5))
    assert ModelHardware(plant, lambda: 0.0).sense()[:3] == pytest.approx((1.0, 2.0, 0.5))


@pytest.mark.slow
def test_exp1_parks_with_the_pose_from_natnet(tmp_path, fmus):
    port = free_udp_port()
    with virtual_robot(tmp_path, "--natnet", f"127.0.0.1:{port}", "--mocap-latency", "0.005") as vr:
        r = run_cli(["run", "exp1", "--plant", vr["port"], "--pose",
                     f"natnet://127.0.0.1:{port}?body=MAMR&timeout=0.4",
                     "--controller", str(fmus["controller"]), "--out", str(tmp_path / "run"), "--json",
                     *SETS])
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout.splitlines()[-1])
    assert s["parked"] and s["position_error"] < 0.05 and abs(s["heading_error_deg"]) < 5.0
    ps = s["link"]["pose_source"]
    assert ps["natnet_version"] == "4.1" and ps["rejected_packets"] == 0 and ps["bad_packets"] == 0
    assert 100.0 < ps["rate_hz"] < 140.0                        # the emulator streams 120 Hz
    assert ps["frames"] > 100 * s["wall_time"] * 0.8
    assert ps["latency_p50_ms"] == pytest.approx(5.0, abs=2.0)  # mid-exposure to transmit, from the stamps
    assert ps["lost_frames"] <= 0.01 * ps["frames"]
    assert ps["pose_age_p50_ms"] >= ps["latency_p50_ms"]
    # the device's telemetry carried no pose: its HELLO_ACK announces wheel speeds only (no CAP_POSE)
    log = (tmp_path / "run" / "exp1" / "frames.log").read_text().splitlines()
    acks = [ln for ln in log if " HELLO_ACK " in ln]
    assert acks and all(f"capabilities={P.CAP_WHEEL_SPEEDS} " in ln for ln in acks), acks


@pytest.mark.slow
def test_a_stream_that_stops_mid_run_ends_the_run_within_half_a_second(tmp_path, fmus):
    port = free_udp_port()
    with virtual_robot(tmp_path, "--natnet", f"127.0.0.1:{port}", "--mocap-stop-after", "3") as vr:
        r = run_cli(["run", "exp1", "--plant", vr["port"], "--pose",
                     f"natnet://127.0.0.1:{port}?body=MAMR&timeout=0.2",
                     "--controller", str(fmus["controller"]), "--out", str(tmp_path / "run"), "--json",
                     *SETS])
    assert r.returncode == 2
    err = r.stderr.strip().splitlines()
    assert len(err) == 1 and "no frame of data for" in err[0] and "limit 200 ms" in err[0], r.stderr
    events = read_events(vr["events"])
    stopped = [e for e in events if e["event"] == "mocap-stopped"]
    safe = [e for e in events if e["event"] == "safe"]
    assert len(stopped) == 1 and safe, events[-3:]
    assert safe[0]["reason"] == "commanded"                     # the host commanded the safe state
    assert 0.0 < safe[0]["wall"] - stopped[0]["wall"] < 0.5
    last = [e for e in events if e["event"] == "actuate"][-1]
    assert (last["F"], last["brake_1"], last["brake_2"]) == (0.0, True, True)


def test_wrong_body_name_is_one_line_naming_the_bodies(tmp_path, fmus):
    port = free_udp_port()
    with virtual_robot(tmp_path, "--natnet", f"127.0.0.1:{port}") as vr:
        r = run_cli(["run", "exp1", "--plant", vr["port"], "--pose", f"natnet://127.0.0.1:{port}?body=Robot",
                     "--controller", str(fmus["controller"]), "--out", str(tmp_path / "run"), *SETS])
    assert r.returncode == 2
    err = r.stderr.strip().splitlines()
    assert len(err) == 1 and "no rigid body 'Robot'" in err[0] and "'MAMR' (ID 1)" in err[0], r.stderr


def test_pose_needs_a_robot_plant():
    r = run_cli(["run", "exp1", "--plant", "model", "--pose", "natnet://127.0.0.1?body=MAMR"], timeout=60)
    assert r.returncode == 2 and "--pose needs a robot" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_mocap_check_reports_bodies_rate_latency_and_the_plane_pose(tmp_path):
    port = free_udp_port()
    with virtual_robot(tmp_path, "--natnet", f"127.0.0.1:{port}", "--mocap-rate", "100",
                       "--mocap-dropout", "0.1"):
        r = run_cli(["mocap-check", f"natnet://127.0.0.1:{port}?body=MAMR&heading=90", "--seconds", "1",
                     "--json"], timeout=60)
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["bodies"] == [{"name": "MAMR", "id": 1, "seen": True}]
    assert 80.0 < d["rate_hz"] < 120.0 and d["frames"] + d["lost_frames"] >= 70
    assert d["lost_frames"] > 0                           # 10 % of the frames are not sent
    assert (d["x"], d["y"]) == pytest.approx((0.0, 0.0), abs=1e-6)   # the virtual robot sits at the origin
    assert d["theta_deg"] == pytest.approx(90.0, abs=1e-4)
    assert math.isfinite(d["latency_p50_ms"])
